"""Where OpenFOAM samples, and turning what it wrote into ``probes.csv`` / ``gauges.csv``
/ ``forces.csv``.

- A case probe lies on a wall or baffle face.  It is sampled at the centre of the
  fluid cell adjacent to that face (a cell value: OpenFOAM's ``probes`` return the
  value of the cell containing the point), found by stepping a hair from the face
  into the fluid and snapping to the cell centre; a point on a cell face in the
  tangential direction goes to the cell on the tank-centre side.
- A gauge is the liquid column ``sum(alpha.water dy)`` over the cells of the
  vertical line at the gauge's ``x`` (and ``z``) in the tank frame: one probe per
  cell, all moving with the mesh (``fixedLocations false``).
- The gas (ullage) pressure is ``p`` in the most-air of three cells under the roof
  (left, centre, right); probe pressures are reported relative to it, so a probe at
  the free surface reads about 0 as in MPS (the air's own hydrostatic head across
  the ullage, ``rho_air g H`` of a few pascals, is left in).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slosh.motion import TankMotion
from slosh.results import force_columns

log = logging.getLogger("slosh.vof")

PRESSURE = "pressure"      # function-object names (directories under postProcessing/)
GAUGES = "gauges"
FORCES = "forces"


@dataclass
class SamplePlan:
    probe_names: list[str]
    probe_points: list[tuple[float, float, float]]     # adjacent-cell centres
    gas_points: list[tuple[float, float, float]]
    gauge_names: list[str]
    gauge_points: list[list[tuple[float, float, float]]]
    gauge_weights: list[np.ndarray]                     # cell heights dy

    @property
    def pressure_points(self) -> list[tuple[float, float, float]]:
        return self.probe_points + self.gas_points

    @property
    def gauge_point_list(self) -> list[tuple[float, float, float]]:
        return [p for col in self.gauge_points for p in col]

    def describe(self) -> dict:
        return {"probes": dict(zip(self.probe_names, self.probe_points)),
                "gas_reference": self.gas_points,
                "gauges": {n: {"x": col[0][0], "z": col[0][2], "cells": len(col)}
                           for n, col in zip(self.gauge_names, self.gauge_points)}}


def _snap(axis, c: float, tie_up: bool) -> float:
    """Centre of the cell containing ``c``; on a face, the cell above (``tie_up``) or below."""
    k = axis.cell_index(c)
    if not tie_up and k > 0 and abs(axis.nodes[k] - c) <= 1e-12 * max(1.0, abs(c)):
        k -= 1
    return float(0.5 * (axis.nodes[k] + axis.nodes[k + 1]))


def _faces(case, mesh):
    """``(axis, plane, low, high, side)``: every wall, baffle and obstacle face, ``low``
    and ``high`` its extent along the three axes (the plane's own axis included, where
    it is ignored), ``side`` = +1 when the fluid lies on the positive side of the plane
    (for thin plates: both, 0)."""
    L, H = case.tank.length, case.tank.height
    inf = math.inf
    faces = [(0, 0.0, (0, 0, -inf), (0, H, inf), 1), (0, L, (0, 0, -inf), (0, H, inf), -1),
             (1, 0.0, (0, 0, -inf), (L, 0, inf), 1), (1, H, (0, 0, -inf), (L, 0, inf), -1)]
    for x0, x1, y0, y1 in mesh.baffles.solid:
        low, high = (x0, y0, -inf), (x1, y1, inf)
        faces += [(0, x0, low, high, -1), (0, x1, low, high, 1), (1, y0, low, high, -1), (1, y1, low, high, 1)]
    for normal, plane, a, b in mesh.baffles.thin:
        if normal == "x":
            faces.append((0, plane, (plane, a, -inf), (plane, b, inf), 0))
        else:
            faces.append((1, plane, (a, plane, -inf), (b, plane, inf), 0))
    for low, high in mesh.obstacles:
        for axis in range(3 if case.dimension == 3 else 2):
            faces += [(axis, low[axis], low, high, -1), (axis, high[axis], low, high, 1)]
    return faces


def probe_cell(case, mesh, point) -> tuple[float, float, float]:
    """Centre of the fluid cell adjacent to the wall face nearest to ``point``."""
    x, y = float(point[0]), float(point[1])
    if case.dimension == 3:
        z = float(point[2]) if len(point) > 2 and point[2] is not None else case.tank.width / 2
        zw = [(0.0, 1), (case.tank.width, -1)]
    else:
        z, zw = 0.5 * (mesh.z.breaks[0] + mesh.z.breaks[-1]), []
    coords = [x, y, z]
    best = None
    for axis, plane, low, high, side in _faces(case, mesh):
        off = [max(low[k] - coords[k], 0.0, coords[k] - high[k]) for k in range(3) if k != axis]
        d = math.sqrt((coords[axis] - plane) ** 2 + sum(o * o for o in off))
        if best is None or d < best[0]:
            best = (d, axis, plane, side)
    for plane, side in zw:
        d = abs(z - plane)
        if d < best[0]:
            best = (d, 2, plane, side)
    _, axis, plane, side = best
    if side == 0:                 # zero-thickness plate: the side the point is on, else left / upper
        side = np.sign(coords[axis] - plane) or (-1 if axis == 0 else 1)
    eps = 1e-6 * max(case.tank.length, case.tank.height)
    coords[axis] = plane + side * eps
    centre = (case.tank.length / 2, case.tank.height / 2, (mesh.z.breaks[0] + mesh.z.breaks[-1]) / 2)
    axes = (mesh.x, mesh.y, mesh.z)
    out = []
    for k in range(3):
        tie_up = side > 0 if k == axis else coords[k] < centre[k]
        out.append(_snap(axes[k], coords[k], tie_up))
    if mesh.in_solid(*out):
        raise ValueError(f"probe at {point} maps into a solid baffle or obstacle")
    return tuple(out)


def plan_sampling(case, mesh) -> SamplePlan:
    probes = [probe_cell(case, mesh, (p.x, p.y, p.z)) for p in case.probes]
    zc = (mesh.z.breaks[0] + mesh.z.breaks[-1]) / 2
    top = float(mesh.y.centres()[-1])
    xs = mesh.x.centres()
    gas = [(float(xs[0]), top, _snap(mesh.z, zc, True)), (_snap(mesh.x, case.tank.length / 2, True), top,
           _snap(mesh.z, zc, True)), (float(xs[-1]), top, _snap(mesh.z, zc, True))]
    gas = [g for g in gas if not mesh.in_solid(*g)] or [gas[1]]
    names, cols, weights = [], [], []
    for g in case.gauges:
        gx = _snap(mesh.x, g.x, g.x < case.tank.length / 2)
        if case.dimension == 3:
            w = case.tank.width
            gz = _snap(mesh.z, g.z if g.z is not None else w / 2, (g.z if g.z is not None else w / 2) < w / 2)
        else:
            gz = zc
        ys, dys = mesh.y.centres(), mesh.y.sizes()
        keep = [k for k in range(len(ys)) if not mesh.in_solid(gx, ys[k], gz)]
        names.append(g.name)
        cols.append([(gx, float(ys[k]), gz) for k in keep])
        weights.append(np.array([dys[k] for k in keep]))
    return SamplePlan([p.name for p in case.probes], probes, gas, names, cols, weights)


# --------------------------------------------------------------------------- reading
def _start_dirs(directory: Path) -> list[tuple[float, Path]]:
    """The ``<start>`` subdirectories of ``postProcessing/<fo>``, by start time."""
    starts = []
    if directory.is_dir():
        for d in directory.iterdir():
            try:
                starts.append((float(d.name), d))
            except ValueError:
                continue
    return sorted(starts, key=lambda s: s[0])


def _merge(starts: list[tuple[float, Path]], pick) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``pick(start_dir)`` (a file or None) over restarts; rows of an earlier
    start at or after the first row of the next one are dropped (they were recomputed).
    A restart's first row comes a step after its start time, so the earlier run's row
    at the restart time itself is kept."""
    segments = []
    for _, d in starts:
        path = pick(d)
        if path is None or not path.exists():
            continue
        t, v = _read_probe_file(path)
        if len(t):
            segments.append((t, v))
    ts, vals = [], []
    for k, (t, v) in enumerate(segments):
        if k + 1 < len(segments):
            keep = t < segments[k + 1][0][0] - 1e-12
            t, v = t[keep], v[keep]
        if len(t):
            ts.append(t)
            vals.append(v)
    if not ts:
        return np.zeros(0), np.zeros((0, 0))
    return np.concatenate(ts), np.concatenate(vals, axis=0)


def read_probe_series(directory: Path, field: str) -> tuple[np.ndarray, np.ndarray]:
    """Merge ``postProcessing/<fo>/<start>/<field>`` over restarts: ``(t, values[n_t, n_points])``.

    A restarted run writes a new ``<start>`` directory; rows of an earlier one from the
    next one's first row on are dropped (they were recomputed, :func:`_merge`).
    """
    return _merge(_start_dirs(Path(directory)), lambda d: d / field)


def _latest_dat(d: Path, stem: str) -> Path | None:
    """``<stem>.dat`` in ``d``, or the newest ``<stem>_<time>.dat``: OpenFOAM's
    ``writeFile`` adds the time to the name instead of overwriting when a run restarts
    from the same time twice, and the newer file holds the recomputed rows."""
    files = [f for f in d.glob(f"{stem}*.dat") if f.name == f"{stem}.dat" or f.name.startswith(f"{stem}_")]
    if not files:
        return None
    return max(files, key=lambda f: (f.stat().st_mtime_ns, f.name))


def _read_probe_file(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = []
    with open(path, errors="replace") as fh:
        for line in fh:
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            try:                                 # vectors are written "(x y z)"
                rows.append([float(v) for v in line.replace("(", " ").replace(")", " ").split()])
            except ValueError:
                break                            # a torn last line of a killed run
    if not rows:
        return np.zeros(0), np.zeros((0, 0))
    width = len(rows[0])
    rows = [r for r in rows if len(r) == width]
    data = np.array(rows)
    return data[:, 0], data[:, 1:]


def probe_table(foam_dir: Path, plan: SamplePlan) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Gauge pressures: ``p`` at each probe minus ``p`` in the most-air gas cell."""
    base = Path(foam_dir) / "postProcessing" / PRESSURE
    t, p = read_probe_series(base, "p")
    t2, alpha = read_probe_series(base, "alpha.water")
    n = len(plan.probe_points)
    if len(t) == 0 or p.shape[1] != n + len(plan.gas_points):
        return np.zeros(0), {name: np.zeros(0) for name in plan.probe_names}
    m = min(len(t), len(t2))
    t, p, alpha = t[:m], p[:m], alpha[:m]
    gas_alpha = alpha[:, n:]
    pick = np.argmin(gas_alpha, axis=1)
    gas = p[np.arange(m), n + pick]
    return t, {name: p[:, k] - gas for k, name in enumerate(plan.probe_names)}


def gauge_table(foam_dir: Path, plan: SamplePlan) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Liquid column heights ``sum(alpha dy)`` of every gauge."""
    t, alpha = read_probe_series(Path(foam_dir) / "postProcessing" / GAUGES, "alpha.water")
    total = sum(len(c) for c in plan.gauge_points)
    if len(t) == 0 or alpha.shape[1] != total:
        return np.zeros(0), {name: np.zeros(0) for name in plan.gauge_names}
    out, start = {}, 0
    for name, w in zip(plan.gauge_names, plan.gauge_weights):
        out[name] = alpha[:, start:start + len(w)] @ w
        start += len(w)
    return t, out


def read_forces(foam_dir: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, F[n, 3], M[n, 3])`` of the ``forces`` function object over restarts: the
    *total* (pressure + viscous) force and its moment about the function object's
    ``CofR``, in OpenFOAM's (inertial) axes, for the mesh as it is (one cell thick in 2D).

    OpenFOAM v1912 writes ``postProcessing/forces/<start>/force.dat`` and
    ``moment.dat``, each a ``#`` header then rows ``t (total_x total_y total_z)
    (pressure_x ...) (viscous_x ...)``.
    """
    starts = _start_dirs(Path(foam_dir) / "postProcessing" / FORCES)
    tf, f = _merge(starts, lambda d: _latest_dat(d, "force"))
    tm, m = _merge(starts, lambda d: _latest_dat(d, "moment"))
    n = min(len(tf), len(tm))
    if n == 0 or f.shape[1] < 3 or m.shape[1] < 3:
        return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    if not np.allclose(tf[:n], tm[:n], rtol=0, atol=1e-9 * max(1.0, float(np.abs(tf[:n]).max()))):
        log.warning("%s: force.dat and moment.dat have different times; no forces read", foam_dir)
        return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    return tf[:n], f[:n, :3], m[:n, :3]


def force_scale(case) -> float:
    """The factor from the mesh's forces to the tank's: a 2D mesh is one cell of
    ``vof.empty_thickness`` across, the tank ``tank.width``; 1 in 3D."""
    return case.tank.width / case.vof.empty_thickness if case.dimension == 2 else 1.0


def force_table(foam_dir: Path, case, cofr) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The columns of ``forces.csv`` (:func:`slosh.results.force_columns`).

    The moment about the fixed ``cofr`` becomes the moment about the pivot where it is at
    ``t``, ``r_p = pivot + d(t)``: ``M_p = M_CofR - (r_p - CofR) x F``.  A 2D mesh is
    ``vof.empty_thickness`` thick; its force and moment are scaled to the tank's
    ``tank.width`` (only ``Fx, Fy, Mz`` are reported).
    """
    names = force_columns(case.dimension)
    t, F, M = read_forces(foam_dir)
    if len(t) == 0:
        return np.zeros(0), {name: np.zeros(0) for name in names}
    motion = TankMotion(case)
    cofr = np.asarray(cofr, dtype=float)
    pivot = np.zeros(3)
    pivot[:case.dimension] = case.pivot
    if case.dimension == 2:
        pivot[2] = cofr[2]                       # mid-thickness: the moment's z component does not depend on it
    r = np.empty((len(t), 3))
    for k, tk in enumerate(t):
        d = motion.frame(float(tk))[1]
        r[k] = pivot
        r[k, :len(d)] += d
    M = M - np.cross(r - cofr, F)
    if case.dimension == 2:
        scale = force_scale(case)
        return t, {"Fx": scale * F[:, 0], "Fy": scale * F[:, 1], "Mz": scale * M[:, 2]}
    return t, dict(zip(names, [*F.T, *M.T]))
