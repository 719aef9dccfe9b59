"""Snapshots stored by a run (``frames.pvd`` + ``frames/*.vtu``), and what is measured on them.

MPS frames hold particles in the inertial frame with point data ``pressure``,
``velocity``, ``kind`` (0 fluid, 1 wall, 2 dummy), ``free_surface`` and ``id`` (the
particle's index in the initial layout: the solver re-sorts the fluid).  VOF frames
hold the ``alpha = 0.5`` interface (points, optionally lines or polygons) or cells
with ``alpha.water``.  This module only reads; :mod:`comparisons.compare` scores and
:mod:`comparisons.figures` draws.
"""
from __future__ import annotations

import copy
import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

FLUID = 0


@dataclass
class Frame:
    time: float
    points: np.ndarray  # (n, 2) x-y in m (the z column of 2D data is dropped)
    point_data: dict
    cells: list  # [(cell type, connectivity array), ...]
    cell_data: dict
    z: np.ndarray | None = None  # the dropped third coordinate, for slicing 3D data

    @property
    def is_particles(self) -> bool:
        return "kind" in self.point_data

    def fluid_points(self) -> np.ndarray:
        if self.is_particles:
            return self.points[np.asarray(self.point_data["kind"]).ravel() == FLUID]
        return self.points


def frame_index(run_dir: str | Path) -> list[tuple[float, Path]]:
    """``(time s, file)`` of every frame listed in ``run_dir/frames.pvd``, sorted by time
    (empty when the run stored none)."""
    pvd = Path(run_dir) / "frames.pvd"
    if not pvd.exists():
        return []
    try:
        root = ET.parse(pvd).getroot()
    except ET.ParseError as exc:
        log.warning("%s: unreadable (%s); no frames", pvd, exc)
        return []
    out = [(float(ds.get("timestep", "nan")), pvd.parent / ds.get("file", ""))
           for ds in root.iter("DataSet") if ds.get("file")]
    return sorted((t, p) for t, p in out if p.exists())


def read_frame(time: float, path: Path) -> Frame:
    """One snapshot: ``.vtu``/``.vtk`` through meshio, VTK XML poly data (``.vtp``, what
    OpenFOAM's ``surfaces`` function object writes) through pyvista."""
    if Path(path).suffix == ".vtp":
        return _read_with_pyvista(time, path)
    import meshio  # noqa: PLC0415  (only needed with frames)
    mesh = meshio.read(path)
    cell_data = {k: np.concatenate([np.asarray(v).ravel() for v in vals]) for k, vals in mesh.cell_data.items()}
    points = np.asarray(mesh.points)
    return Frame(time, points[:, :2], {k: np.asarray(v) for k, v in mesh.point_data.items()},
                 [(c.type, np.asarray(c.data)) for c in mesh.cells], cell_data, _third(points))


def _third(points: np.ndarray) -> np.ndarray | None:
    return points[:, 2].copy() if points.ndim == 2 and points.shape[1] > 2 else None


def _read_with_pyvista(time: float, path: Path) -> Frame:
    import pyvista  # noqa: PLC0415  (the render extra)
    mesh = pyvista.read(path)
    points = np.asarray(mesh.points)
    return Frame(time, points[:, :2], {k: np.asarray(mesh.point_data[k]) for k in mesh.point_data},
                 [], {k: np.asarray(mesh.cell_data[k]) for k in mesh.cell_data}, _third(points))


def frame_times(run_dir) -> np.ndarray:
    return np.array([t for t, _ in frame_index(run_dir)])


# --------------------------------------------------------------------------- measurements
def surge_front(frame: Frame, spacing: float, floor: float = 0.0, neighbours: int = 2) -> float:
    """Leading edge of a dam-break surge, m: the largest ``x`` of fluid within
    ``4 spacing`` of the floor that has at least ``neighbours`` other fluid points within
    ``2 spacing`` (isolated splashes ahead of the front do not count)."""
    from scipy.spatial import cKDTree  # noqa: PLC0415
    pts = frame.fluid_points()
    low = pts[pts[:, 1] < floor + 4 * spacing]
    if len(low) == 0:
        return float("nan")
    counts = np.array([len(n) for n in cKDTree(low).query_ball_point(low, 2 * spacing)]) - 1
    kept = low[counts >= neighbours] if (counts >= neighbours).any() else low
    return float(kept[:, 0].max())


def surge_front_history(run_dir, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """``(t s, Z m)`` of the surge front over every stored snapshot: particle frames, or
    a VOF run's ``alpha = 0.5`` interfaces (:func:`surface_index`), whose points on
    the floor end at the front.  ``spacing`` is the run's own resolution (particle
    spacing or cell size): it sets the floor band and the splash filter."""
    times, fronts = [], []
    for t, path in surface_index(run_dir):
        frame = read_frame(t, path)
        times.append(t)
        fronts.append(surge_front(frame, spacing))
    return np.array(times), np.array(fronts)


def column_heights(frame: Frame, stations: np.ndarray, spacing: float) -> np.ndarray:
    """Liquid column height ``eta(x)`` (m) at ``stations`` (2D particles): fluid particles
    in a strip of width ``2 spacing`` around each station, times the area ``spacing^2``
    each stands for, divided by the strip width (``method.md`` section 3).  NaN where the
    strip holds no fluid."""
    pts = frame.fluid_points()
    width = 2 * spacing
    heights = np.full(len(stations), np.nan)
    for k, x in enumerate(stations):
        n = np.count_nonzero(np.abs(pts[:, 0] - x) < width / 2)
        if n:
            heights[k] = n * spacing ** 2 / width
    return heights


def to_tank_frame(frame: Frame, motion) -> Frame:
    """A copy of ``frame`` with its points moved into the tank frame by ``motion`` (a
    :class:`slosh.motion.TankMotion`), for profiles measured along the tank."""
    out = copy.copy(frame)
    out.points = motion.to_tank(frame.points, frame.time)
    return out


def surface_index(run_dir) -> list[tuple[float, Path]]:
    """Free-surface snapshots of a run: ``frames.pvd`` when present, else the VOF
    ``alpha = 0.5`` iso-surfaces that OpenFOAM wrote under
    ``openfoam/postProcessing/freeSurface/<time>/*.vtk``."""
    index = frame_index(run_dir)
    if index:
        return index
    root = Path(run_dir) / "openfoam" / "postProcessing" / "freeSurface"
    out = []
    for folder in root.glob("*") if root.is_dir() else []:
        try:
            t = float(folder.name)
        except ValueError:
            continue
        files = sorted(folder.glob("*.vtk")) + sorted(folder.glob("*.vtp"))
        if files:
            out.append((t, files[0]))
    return sorted(out)


def nearest_surfaces(run_dir, instants, tolerance: float | None = None) -> list[Frame | None]:
    """The snapshot (particles or interface) nearest each instant; None where there is
    none within ``tolerance`` s (default: half the median snapshot interval)."""
    index = surface_index(run_dir)
    if not index:
        return [None] * len(instants)
    times = np.array([t for t, _ in index])
    if tolerance is None:
        tolerance = 0.5 * float(np.median(np.diff(times))) if len(times) > 1 else np.inf
    out = []
    for instant in instants:
        k = int(np.argmin(np.abs(times - instant)))
        frame = None
        if abs(times[k] - instant) <= tolerance + 1e-9:
            try:
                frame = read_frame(*index[k])
            except Exception as exc:  # noqa: BLE001  (a damaged file must not stop a report)
                log.warning("%s: unreadable snapshot (%s)", index[k][1], exc)
        out.append(frame)
    return out
