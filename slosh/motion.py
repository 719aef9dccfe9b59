"""Rigid tank motion, the same for every method.

The tank frame moves relative to the inertial frame as

    X(t) = pivot + d(t) + R(t) (x - pivot)

with ``d = (surge, heave[, sway])`` and ``R`` a rotation: ``roll`` about the axis
parallel to the width (z, counter-clockwise seen from the front) and, in 3D,
``pitch`` about the length axis (x), ``R = Rz(roll) Rx(pitch)``.  Each degree of
freedom is ``A sin(omega t + phase)`` (thesis section 3.2: ``x = A sin(omega t)``,
``theta = theta0 sin(omega t)``), optionally multiplied by a smooth ramp
``(1 - cos(pi t / T_r)) / 2`` over ``ramp`` periods, or a cubic spline through a
tabulated file (columns ``t,surge,heave,sway,roll,pitch``, any subset).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mps.operators import add_to_rows

from .errors import CaseError

DOFS = ("surge", "heave", "sway", "roll", "pitch")


def read_motion_table(path: str | Path) -> dict[str, np.ndarray]:
    """Read a tabulated motion; refuse unknown columns and unsorted times.

    CSV with a header row ``t,<dof>,...`` (``dof`` one of :data:`DOFS`: metres for
    surge, heave and sway, radians for roll and pitch); a column ``roll_deg`` or
    ``pitch_deg`` is in degrees and converted.  Lines starting with ``#`` before the
    header (a data file's source notes) are skipped."""
    path = Path(path)
    skip = 0
    with open(path) as fh:
        line = fh.readline()
        while line.startswith("#"):
            skip += 1
            line = fh.readline()
    header = [h.strip() for h in line.split(",")]
    if not header or header[0] != "t":
        raise CaseError("motion.file", str(path), "the first header column must be 't'")
    names = [h[:-4] if h in DEGREE_COLUMNS else h for h in header]
    unknown = [h for h, n in zip(header[1:], names[1:]) if n not in DOFS]
    if unknown:
        raise CaseError("motion.file", str(path), f"unknown columns {unknown}; allowed: {', '.join(DOFS)}, "
                        f"{', '.join(sorted(DEGREE_COLUMNS))}")
    values = np.loadtxt(path, delimiter=",", skiprows=skip + 1, ndmin=2)
    if values.shape[0] < 4 or values.shape[1] != len(header):
        raise CaseError("motion.file", str(path), f"need >= 4 rows of {len(header)} numbers")
    if np.any(np.diff(values[:, 0]) <= 0):
        raise CaseError("motion.file", str(path), "times in column 't' must be strictly increasing (the table is unsorted)")
    return {name: np.radians(values[:, k]) if h in DEGREE_COLUMNS else values[:, k]
            for k, (h, name) in enumerate(zip(header, names))}


DEGREE_COLUMNS = {"roll_deg", "pitch_deg"}


def table_period(path: str | Path) -> float | None:
    """The forcing period of a tabulated motion: the mean spacing of the upward zero
    crossings of its largest degree of freedom (the mean over the record removed), or
    None when it crosses fewer than twice.  The start-up of a table is in the record,
    so this is the period of a motion that is periodic after it."""
    table = read_motion_table(path)
    dofs = [k for k in table if k != "t"]
    if not dofs:
        return None
    t = table["t"]
    x = max((table[k] for k in dofs), key=lambda v: np.ptp(v))
    x = x - x.mean()
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    if up.size < 2:
        return None
    # linear interpolation of each crossing time
    tc = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    return float((tc[-1] - tc[0]) / (tc.size - 1))


class TankMotion:
    """Position and velocity of the tank frame at any time ``t`` (vectorised over points)."""

    def __init__(self, case):
        self.dimension = case.dimension
        self.pivot = np.asarray(case.pivot, dtype=float)
        m = case.motion
        self._harmonics: list[tuple[str, float, float, float]] = []  # (dof, A, omega, phase)
        self._splines = {}
        longest = 0.0
        if m.kind in ("surge", "heave", "sway", "roll", "pitch"):
            self._harmonics.append((m.kind, m.amplitude, 2 * math.pi / m.period, m.phase))
            longest = m.period
        elif m.kind == "combined":
            for c in m.components:
                self._harmonics.append((c.kind, c.amplitude, 2 * math.pi / c.period, c.phase))
                longest = max(longest, c.period)
        elif m.kind == "table":
            from scipy.interpolate import CubicSpline  # noqa: PLC0415
            table = read_motion_table(m.file)
            for dof in DOFS:
                if dof in table:
                    self._splines[dof] = CubicSpline(table["t"], table[dof])
            self._t_range = (table["t"][0], table["t"][-1])
        self.ramp_time = m.ramp * longest

    def table_rate_bounds(self) -> dict[str, float]:
        """Largest absolute rate of each tabulated degree of freedom (m/s or rad/s), from
        the splines the tank moves with, sampled at four points per table interval
        (empty for a motion that is not a table)."""
        out = {}
        for dof, spline in self._splines.items():
            fine = np.linspace(spline.x[0], spline.x[-1], 4 * spline.x.size)
            out[dof] = float(np.abs(spline(fine, 1)).max())
        return out

    # ------------------------------------------------------------------ degrees of freedom
    def _ramp(self, t: float) -> tuple[float, float]:
        if self.ramp_time <= 0 or t >= self.ramp_time:
            return 1.0, 0.0
        a = math.pi / self.ramp_time
        return 0.5 * (1 - math.cos(a * t)), 0.5 * a * math.sin(a * t)

    def dof(self, t: float) -> tuple[dict[str, float], dict[str, float]]:
        """Values and time derivatives of every degree of freedom at ``t``."""
        pos = dict.fromkeys(DOFS, 0.0)
        vel = dict.fromkeys(DOFS, 0.0)
        f, df = self._ramp(t)
        for dof, amp, omega, phase in self._harmonics:
            s, c = math.sin(omega * t + phase), math.cos(omega * t + phase)
            pos[dof] += f * amp * s
            vel[dof] += df * amp * s + f * amp * omega * c
        for dof, spline in self._splines.items():
            tc = min(max(t, self._t_range[0]), self._t_range[1])
            pos[dof] = float(spline(tc))
            vel[dof] = float(spline(tc, 1)) if tc == t else 0.0
        return pos, vel

    # ------------------------------------------------------------------ frame
    def rotation(self, t: float) -> np.ndarray:
        pos, _ = self.dof(t)
        return self._rotation(pos)

    def _rotation(self, pos) -> np.ndarray:
        ca, sa = math.cos(pos["roll"]), math.sin(pos["roll"])
        if self.dimension == 2:
            return np.array([[ca, -sa], [sa, ca]])
        cb, sb = math.cos(pos["pitch"]), math.sin(pos["pitch"])
        rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1.0]])
        rx = np.array([[1.0, 0, 0], [0, cb, -sb], [0, sb, cb]])
        return rz @ rx

    def frame(self, t: float):
        """``(R, d, v, omega)``: rotation, translation, its velocity and the angular velocity
        (a scalar in 2D, a vector in 3D)."""
        pos, vel = self.dof(t)
        R = self._rotation(pos)
        if self.dimension == 2:
            d = np.array([pos["surge"], pos["heave"]])
            v = np.array([vel["surge"], vel["heave"]])
            return R, d, v, vel["roll"]
        d = np.array([pos["surge"], pos["heave"], pos["sway"]])
        v = np.array([vel["surge"], vel["heave"], vel["sway"]])
        ca, sa = math.cos(pos["roll"]), math.sin(pos["roll"])
        omega = vel["roll"] * np.array([0, 0, 1.0]) + vel["pitch"] * np.array([ca, sa, 0.0])
        return R, d, v, omega

    # The maps below are ``pivot + d + (p - pivot) R^T`` and ``pivot + (p - pivot - d) R``
    # written a coordinate column at a time (mps.operators.add_to_rows: the same operations
    # in the same order, so the same results; additions commute exactly): NumPy broadcasts a (D,) vector over
    # the rows of an (N, D) array with a loop per row of D elements (measured on 20,000
    # x 2, one process: 145 against 6 us for a scalar; the whole map 858 us).  An
    # untilted tank (R exactly the identity: no roll or pitch at t) skips the product,
    # which returns its input exactly.
    def to_inertial(self, points: np.ndarray, t: float) -> np.ndarray:
        R, d, _, _ = self.frame(t)
        rel = add_to_rows(np.array(points, dtype=float), -self.pivot)
        if not _is_identity(R):
            rel = rel @ R.T
        return add_to_rows(rel, self.pivot + d)

    def to_tank(self, points: np.ndarray, t: float) -> np.ndarray:
        R, d, _, _ = self.frame(t)
        rel = add_to_rows(add_to_rows(np.array(points, dtype=float), -self.pivot), -d)
        if not _is_identity(R):
            rel = rel @ R
        return add_to_rows(rel, self.pivot)

    def velocity(self, points_inertial: np.ndarray, t: float) -> np.ndarray:
        """Velocity of the rigid tank at inertial points."""
        _, d, v, omega = self.frame(t)
        rel = add_to_rows(add_to_rows(np.array(points_inertial, dtype=float), -self.pivot), -d)
        if self.dimension == 2:
            out = np.empty_like(rel)
            np.multiply(omega, -rel[:, 1], out=out[:, 0])
            np.multiply(omega, rel[:, 0], out=out[:, 1])
            return add_to_rows(out, v)
        return v + np.cross(omega, rel)

    def acceleration_scale(self) -> float:
        """A bound on the largest wall speed, for the time-step limit (m/s per m of lever)."""
        return sum(abs(a) * w for _, a, w, _ in self._harmonics)


def _is_identity(R: np.ndarray) -> bool:
    return bool(np.array_equal(R, np.eye(len(R))))
