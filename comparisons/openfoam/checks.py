"""Checks of the generated OpenFOAM cases that need no flow solution.

- :func:`check_mesh`: generate a case, mesh it (blockMesh, baffles), run
  ``checkMesh`` and parse every generated dictionary with ``foamDictionary``;
- :func:`move_mesh`: move the mesh with ``moveDynamicMesh`` (the same
  ``dynamicMeshDict`` interFoam uses, no flow) and return the points at given times;
- :func:`wall_motion_error`: the largest distance between OpenFOAM's moved mesh
  points and :meth:`slosh.motion.TankMotion.to_inertial` of the initial points.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from slosh.motion import TankMotion

from . import tools
from .foamdict import number, read_mesh_counts, read_points, write_dict
from .runner import build_mesh
from .writer import write_case

DICTIONARIES = ("system/blockMeshDict", "system/controlDict", "system/fvSchemes", "system/fvSolution",
                "system/setFieldsDict", "system/topoSetDict", "system/createBafflesDict",
                "system/decomposeParDict", "constant/g", "constant/transportProperties",
                "constant/turbulenceProperties", "constant/dynamicMeshDict")


def check_mesh(case, foam_dir: Path, n_processes: int = 1) -> dict:
    """Mesh ``case`` in ``foam_dir`` and report ``checkMesh`` and dictionary parsing.

    Returns ``{"ok": bool, "cells": int, "failed_checks": int, "unparsed": [files],
    "patches": {...}}``.
    """
    foam_dir = Path(foam_dir)
    layout = write_case(case, foam_dir, n_processes=n_processes)
    build_mesh(layout)
    logfile = tools.run_tool("checkMesh", foam_dir)
    text = logfile.read_text(errors="replace")
    failed = re.search(r"Failed (\d+) mesh checks", text)
    unparsed = []
    for rel in DICTIONARIES:
        path = foam_dir / rel
        if path.exists():
            try:
                tools.run_tool("foamDictionary", foam_dir, [str(path.resolve()), "-expand"],
                               log_name="foamDictionary." + path.name)
            except Exception:  # noqa: BLE001  (reported, not raised)
                unparsed.append(rel)
    patches = dict(re.findall(r"^\s+(\S+)\s+(\d+)\s+\d+\s+ok", text, flags=re.M))
    counts = read_mesh_counts(foam_dir / "constant" / "polyMesh")
    return {"ok": "Mesh OK." in text and not unparsed, "cells": counts.get("nCells"),
            "planned_cells": layout.mesh.n_cells, "failed_checks": int(failed.group(1)) if failed else 0,
            "unparsed": unparsed, "patches": patches, "log": str(logfile)}


def move_mesh(case, foam_dir: Path, steps: list[int], dt: float = 0.0037) -> dict[float, np.ndarray]:
    """Move the generated mesh with ``moveDynamicMesh`` in fixed steps ``dt``; the points
    after each of the given step counts, keyed by time (``steps * dt``).

    The control dictionary is replaced by one for ``moveDynamicMesh`` (fixed step, no
    function objects).  The default step is deliberately not a divisor of the motion
    table's interval, so tabulated motions are checked between table rows.
    """
    foam_dir = Path(foam_dir)
    layout = write_case(case, foam_dir)
    build_mesh(layout)
    write_dict(foam_dir / "system" / "controlDict", {
        "application": "moveDynamicMesh", "startFrom": "startTime", "startTime": 0, "stopAt": "endTime",
        "endTime": max(steps) * dt, "deltaT": dt, "writeControl": "timeStep", "writeInterval": 1,
        "writeFormat": "ascii", "writePrecision": 15, "timeFormat": "general", "timePrecision": 12,
        "runTimeModifiable": False}, location="system")
    tools.run_tool("moveDynamicMesh", foam_dir)
    written = {}
    for d in foam_dir.iterdir():
        try:
            written[float(d.name)] = d
        except ValueError:
            continue
    out = {}
    for s in steps:
        t = s * dt
        key = min(written, key=lambda w: abs(w - t))
        if abs(key - t) > 1e-9:
            raise RuntimeError(f"moveDynamicMesh wrote no time {t}")
        moved = written[key] / "polyMesh" / "points"      # a static mesh writes no points
        out[key] = read_points(moved if moved.exists() else foam_dir / "constant" / "polyMesh" / "points")
    return out


def points0(foam_dir: Path) -> np.ndarray:
    return read_points(Path(foam_dir) / "constant" / "polyMesh" / "points")


def expected_points(case, p0: np.ndarray, t: float) -> np.ndarray:
    """Where :class:`TankMotion` puts the initial mesh points at ``t`` (3 coordinates)."""
    motion = TankMotion(case)
    if case.dimension == 2:
        xy = motion.to_inertial(p0[:, :2], t)
        return np.column_stack([xy, p0[:, 2]])
    return motion.to_inertial(p0, t)


def wall_motion_error(case, foam_dir: Path, moved: dict[float, np.ndarray] | None = None) -> dict[str, float]:
    """Largest point-position error per time; by default over the time directories
    interFoam wrote (``<t>/polyMesh/points``)."""
    foam_dir = Path(foam_dir)
    p0 = points0(foam_dir)
    if moved is None:
        moved = {}
        for d in foam_dir.iterdir():
            pts = d / "polyMesh" / "points"
            try:
                t = float(d.name)
            except ValueError:
                continue
            if pts.exists():
                moved[t] = read_points(pts)
    return {number(t): float(np.abs(p - expected_points(case, p0, t)).max()) for t, p in sorted(moved.items())}
