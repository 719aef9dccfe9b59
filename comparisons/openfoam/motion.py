"""Tank motion as an OpenFOAM ``solidBody`` mesh motion (``constant/dynamicMeshDict``).

The case's motion (:mod:`slosh.motion`) is ``X = p + d(t) + R(t) (x - p)`` with
``R = Rz(roll) Rx(pitch)``.  Conventions of the shipped v1912 functions, measured
with ``moveDynamicMesh`` on this machine (and re-checked by
``tests/test_openfoam_motion.py``):

- ``oscillatingLinearMotion``: displacement ``amplitude sin(omega t)`` in metres;
- ``oscillatingRotatingMotion``: rotation about ``origin`` by the Euler angles
  ``amplitude sin(omega t)`` in **degrees**, counter-clockwise positive;
- ``multiMotion``: the listed functions compose as ``T1 T2 ...``, i.e. the *last*
  one acts first on the points, so translations are listed before rotations, and
  roll before pitch;
- ``tabulated6DoFMotion``: rows ``(t ((dx dy dz) (ax ay az)))`` with the angles in
  degrees and ``R = Rx(ax) Ry(ay) Rz(az)`` about ``CofG``; times outside the table
  are a fatal error, so the table covers ``[0, end + margin]``.

Harmonic motions with zero phase and no ramp use the analytic functions; a phase,
a ramp or a tabulated case motion is sampled from :class:`slosh.motion.TankMotion`
into ``constant/motion.dat`` (angles converted to the XYZ Euler angles of the
same rotation matrix), so OpenFOAM moves the tank exactly as every other method.
"""
from __future__ import annotations

import math

import numpy as np

from slosh.motion import TankMotion

from .foamdict import Raw, number

AXIS = {"surge": 0, "heave": 1, "sway": 2}
ROTATION_AXIS = {"roll": 2, "pitch": 0}
TABLE_FILE = "motion.dat"


def components(case) -> list[tuple[str, float, float, float]]:
    """``(dof, amplitude, omega, phase)`` of the case's harmonic motion ([] if none)."""
    m = case.motion
    if m.kind in ("surge", "heave", "sway", "roll", "pitch"):
        return [(m.kind, m.amplitude, 2 * math.pi / m.period, m.phase)]
    if m.kind == "combined":
        return [(c.kind, c.amplitude, 2 * math.pi / c.period, c.phase) for c in m.components]
    return []


def representation(case) -> str:
    """``static``, ``analytic`` or ``table``: how OpenFOAM is told about the motion."""
    m = case.motion
    if m.kind == "none":
        return "static"
    if m.kind == "table" or m.ramp > 0 or any(abs(p) > 0 for *_, p in components(case)):
        return "table"
    return "analytic"


def origin(case, mesh) -> tuple[float, float, float]:
    """The case's pivot as an OpenFOAM point (2D: at mid-thickness of the 1-cell mesh)."""
    p = case.pivot
    if case.dimension == 2:
        return (p[0], p[1], 0.5 * (mesh.z.breaks[0] + mesh.z.breaks[-1]))
    return tuple(p)


def _function(dof: str, amp: float, omega: float, pivot) -> dict:
    if dof in AXIS:
        vec = [0.0, 0.0, 0.0]
        vec[AXIS[dof]] = amp
        return {"solidBodyMotionFunction": "oscillatingLinearMotion", "amplitude": tuple(vec), "omega": omega}
    vec = [0.0, 0.0, 0.0]
    vec[ROTATION_AXIS[dof]] = math.degrees(amp)
    return {"solidBodyMotionFunction": "oscillatingRotatingMotion", "origin": tuple(pivot),
            "amplitude": tuple(vec), "omega": omega}


def dynamic_mesh_dict(case, mesh) -> dict:
    """``constant/dynamicMeshDict``: a static mesh for a tank at rest, otherwise a
    ``dynamicMotionSolverFvMesh`` moved rigidly by the ``solidBody`` motion solver
    with one of the functions above (all points move: the whole mesh is the tank)."""
    kind = representation(case)
    if kind == "static":
        return {"dynamicFvMesh": "staticFvMesh"}
    head = {"dynamicFvMesh": "dynamicMotionSolverFvMesh", "motionSolver": "solidBody"}
    pivot = origin(case, mesh)
    if kind == "table":
        return {**head, "solidBodyMotionFunction": "tabulated6DoFMotion", "CofG": pivot,
                "timeDataFileName": Raw(f'"$FOAM_CASE/constant/{TABLE_FILE}"')}
    comps = components(case)
    if len(comps) == 1:
        dof, amp, omega, _ = comps[0]
        return {**head, **_function(dof, amp, omega, pivot)}
    order = {"surge": 0, "heave": 0, "sway": 0, "roll": 1, "pitch": 2}
    funcs = {f"dof{k}_{dof}": _function(dof, amp, omega, pivot)
             for k, (dof, amp, omega, _) in sorted(enumerate(comps), key=lambda kc: order[kc[1][0]])}
    return {**head, "solidBodyMotionFunction": "multiMotion", "multiMotionCoeffs": funcs}


def euler_xyz(R: np.ndarray) -> tuple[float, float, float]:
    """Angles ``(a, b, c)`` in radians with ``Rx(a) Ry(b) Rz(c) = R`` (OpenFOAM's XYZ order)."""
    b = math.asin(max(-1.0, min(1.0, R[0, 2])))
    a = math.atan2(-R[1, 2], R[2, 2])
    c = math.atan2(-R[0, 1], R[0, 0])
    return a, b, c


def table_interval(case) -> float:
    """Sampling interval of the motion table: 1/400 of the shortest period (spline error
    far below 1e-6 of the amplitude), at most 2.5 ms."""
    periods = [2 * math.pi / w for _, _, w, _ in components(case)]
    dt = min(periods) / 400 if periods else 2.5e-3
    if case.motion.kind == "table":
        from slosh.motion import read_motion_table  # noqa: PLC0415
        t = read_motion_table(case.motion.file)["t"]
        dt = min(dt, float(np.min(np.diff(t))) / 2)
    return max(min(dt, 2.5e-3), 1e-5)


def motion_table(case, t_end: float) -> str:
    """The ``tabulated6DoFMotion`` data file sampled from :class:`TankMotion` over
    ``[0, t_end]`` (translation in m, XYZ Euler angles in degrees)."""
    motion = TankMotion(case)
    dt = table_interval(case)
    n = int(math.ceil(t_end / dt)) + 1
    rows = []
    for t in np.linspace(0.0, (n - 1) * dt, n):
        R, d, _, _ = motion.frame(float(t))
        if case.dimension == 2:
            R3 = np.eye(3)
            R3[:2, :2] = R
            d3 = (d[0], d[1], 0.0)
        else:
            R3, d3 = R, tuple(d)
        angles = [math.degrees(a) for a in euler_xyz(R3)]
        rows.append(f"({number(float(t))} (({' '.join(number(float(v)) for v in d3)}) "
                    f"({' '.join(number(a) for a in angles)})))")
    return f"{len(rows)}\n(\n" + "\n".join(rows) + "\n)\n"
