"""Free-surface snapshots for the report: MPS particles and the VOF interface side by side.

Rendered with pyvista off screen when it works on this machine (checked once in a
child process, so that a broken OpenGL stack cannot crash the report), else with a
matplotlib scatter of the particles read with meshio; :func:`snapshot_figure` says
which in its returned note.  Everything is drawn in the inertial frame with the
tank outline where the case's motion puts it at that instant.
"""
from __future__ import annotations

import functools
import logging
import subprocess
import sys

import numpy as np

from slosh.motion import TankMotion

from .figures import png, tank_outline
from .frames import FLUID, Frame

log = logging.getLogger(__name__)

_PROBE = ("import pyvista as pv\npv.OFF_SCREEN = True\np = pv.Plotter(off_screen=True, window_size=(64, 48))\n"
          "p.add_mesh(pv.PolyData([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]]))\nimg = p.screenshot(return_img=True)\n"
          "assert img.std() > 0\n")


@functools.lru_cache(maxsize=1)
def pyvista_status() -> tuple[bool, str]:
    """Whether pyvista can render off screen here, and why not."""
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"pyvista off-screen test did not finish ({exc})"
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no message"])[-1]
        return False, f"pyvista cannot render off screen here ({last})"
    return True, "rendered with pyvista (off screen)"


def choose_instants(duration: float, impact_times: list[float], frame_times: np.ndarray, n: int = 4) -> list[float]:
    """Up to ``n`` instants: the reference's first impacts that lie in the record, then
    evenly spaced times, each moved to the nearest stored frame."""
    wanted = [t for t in impact_times if t <= duration][:n]
    spare = n - len(wanted)
    wanted += [duration * (k + 1) / (spare + 1) for k in range(spare)]
    if len(frame_times) == 0:
        return sorted(wanted)
    snapped = {float(frame_times[np.argmin(np.abs(frame_times - t))]) for t in wanted}
    return sorted(snapped)


def _outline_at(case, motion: TankMotion, t: float) -> np.ndarray:
    corners = tank_outline(case.tank)
    if case.dimension == 3:
        corners = np.column_stack([corners, np.full(len(corners), case.tank.width / 2)])
    moved = motion.to_inertial(corners, t)[:, :2]
    return np.vstack([moved, moved[:1]])


def _split(frame: Frame | None, slab: tuple[float, float] | None = None):
    """``(fluid points, fluid pressure or None, wall points)`` of a snapshot; with
    ``slab = (z, half)`` only the points within ``half`` of the plane ``z`` (a 3D run's
    slice, its x-y section)."""
    if frame is None:
        return np.zeros((0, 2)), None, np.zeros((0, 2))
    keep = np.ones(len(frame.points), dtype=bool)
    if slab is not None and frame.z is not None:
        keep = np.abs(frame.z - slab[0]) <= slab[1]
    if frame.is_particles:
        kind = np.asarray(frame.point_data["kind"]).ravel()
        fluid = (kind == FLUID) & keep
        pressure = frame.point_data.get("pressure")
        pressure = np.asarray(pressure).ravel()[fluid] if pressure is not None else None
        return frame.points[fluid], pressure, frame.points[(kind != FLUID) & keep]
    return frame.points[keep], None, np.zeros((0, 2))


def _pyvista_image(outline, fluid, pressure, walls, clim, interface_colour, width: int = 720) -> np.ndarray:
    import pyvista as pv  # noqa: PLC0415  (optional: the render extra)
    pv.OFF_SCREEN = True
    try:  # VTK reports the missing X display on stderr although rendering works
        from vtkmodules.vtkCommonCore import vtkLogger  # noqa: PLC0415
        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    except ImportError:
        pass

    def lift(xy):
        return np.column_stack([xy, np.zeros(len(xy))])
    x0, x1, y0, y1 = _bounds(outline)
    size = (width, int(np.clip(width * (y1 - y0) / (x1 - x0), 120, 2 * width)))
    plotter = pv.Plotter(off_screen=True, window_size=size)
    plotter.set_background("white")
    plotter.add_mesh(pv.lines_from_points(lift(outline)), color="black", line_width=3)
    if len(walls):
        plotter.add_mesh(pv.PolyData(lift(walls)), color="gray", point_size=2)
    if len(fluid):
        cloud = pv.PolyData(lift(fluid))
        if pressure is not None:
            cloud["pressure"] = pressure
            plotter.add_mesh(cloud, scalars="pressure", cmap="viridis", clim=clim, point_size=3,
                             show_scalar_bar=False)
        else:
            plotter.add_mesh(cloud, color=interface_colour, point_size=4)
    centre = ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)
    plotter.camera.focal_point = centre
    plotter.camera.position = (centre[0], centre[1], 10.0)
    plotter.camera.up = (0.0, 1.0, 0.0)
    plotter.enable_parallel_projection()
    # parallel scale: half the visible height; fit the wider of the two directions
    plotter.camera.parallel_scale = max((y1 - y0) / 2, (x1 - x0) / 2 * size[1] / size[0])
    image = plotter.screenshot(return_img=True)
    plotter.close()
    return image


def _bounds(outline):
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    pad = 0.03 * (hi - lo).max()
    return lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad


def snapshot_figure(case, instants: list[float], columns: dict[str, list[Frame | None]],
                    prefer_pyvista: bool = True, slabs: dict[str, float] | None = None) -> tuple[bytes, str]:
    """A grid: one row per instant, one column per run (``columns``: label -> frames at
    those instants).  Returns the PNG and a note naming the renderer.  In 3D each run is
    drawn as its slice at mid-width, the points within ``slabs[label]`` (m; default
    0.6 of the MPS spacing) of ``z = width / 2``."""
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.cm import ScalarMappable  # noqa: PLC0415
    from matplotlib.colors import Normalize  # noqa: PLC0415
    ok, note = pyvista_status() if prefer_pyvista else (False, "pyvista not requested")
    if not ok:
        note = f"{note}; drawn instead as a matplotlib scatter of the particles read with meshio"
    motion = TankMotion(case)
    mid = case.tank.width / 2

    def slab(label):
        if case.dimension != 3:
            return None
        return mid, (slabs or {}).get(label, 0.6 * case.mps.spacing)
    pressures = [_split(f, slab(label))[1] for label, frames in columns.items() for f in frames]
    pressures = [p for p in pressures if p is not None and p.size]
    clim = (0.0, float(np.percentile(np.concatenate(pressures), 99.5))) if pressures else (0.0, 1.0)
    clim = clim if clim[1] > clim[0] else (0.0, 1.0)
    ncols = len(columns)
    fig, axes = plt.subplots(len(instants), ncols, figsize=(5.2 * ncols, 2.9 * len(instants) + 0.4), squeeze=False)
    for row, t in enumerate(instants):
        outline = _outline_at(case, motion, t)
        for col, (label, frames) in enumerate(columns.items()):
            ax, frame = axes[row, col], frames[row]
            fluid, pressure, walls = _split(frame, slab(label))
            colour = "tab:orange" if "vof" in label else "tab:blue"
            if ok and frame is not None:
                try:
                    ax.imshow(_pyvista_image(outline, fluid, pressure, walls, clim, colour))
                    ax.set_axis_off()
                except Exception as exc:  # noqa: BLE001  (fall back for this panel, say so)
                    log.warning("pyvista rendering failed: %s", exc)
                    note += f"; a panel fell back to matplotlib ({type(exc).__name__})"
                    _scatter(ax, outline, fluid, pressure, walls, clim, colour)
            else:
                _scatter(ax, outline, fluid, pressure, walls, clim, colour)
                if frame is None:
                    ax.text(0.5, 0.5, "no snapshot stored", transform=ax.transAxes, ha="center", color="0.4")
            ax.set_title(f"{label}, t = {t:.3f} s", fontsize=9)
    if pressures:
        fig.colorbar(ScalarMappable(Normalize(*clim), "viridis"), ax=axes, shrink=0.6, label="particle pressure (Pa)")
    return png(fig), note


def _scatter(ax, outline, fluid, pressure, walls, clim, colour) -> None:
    ax.plot(*outline.T, color="k", lw=1.5)
    if len(walls):
        ax.scatter(*walls.T, s=0.5, color="0.6", lw=0)
    if len(fluid):
        if pressure is not None:
            ax.scatter(*fluid.T, s=1.5, c=pressure, cmap="viridis", vmin=clim[0], vmax=clim[1], lw=0)
        else:
            ax.scatter(*fluid.T, s=2.5, color=colour, lw=0)
    x0, x1, y0, y1 = _bounds(outline)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
