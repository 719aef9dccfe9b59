"""Initial particle layout on a square (2D) or cubic (3D) lattice of spacing ``l0``.

The lattice is cell-centred: every particle stands for the square (cube) of side
``l0`` around it, and the fluid particles' cells tile the liquid exactly (the first
fluid row at ``y = l0/2``, a layer of ``n`` rows fills ``0 <= y <= n l0``).  Tank
walls and baffles are solid lattice sites, the first of them half a spacing behind
the wall surface, so the fluid has the tank's real length, depth and volume (with
particles on the wall surface instead, the liquid is one spacing shorter, which
alone shortens the sloshing period by 1.4 % at 50 particles across the tank).  A
solid site within ``1.5 l0`` of a site inside the tank (fluid or empty) is a
*wall* particle (an unknown of the pressure equation); a remaining solid site
within the number-density radius of a wall particle is a *dummy* particle (it only
fills the number density and takes the pressure of its nearest wall particle).

The tank's length, height and width are snapped to whole spacings and baffles and
obstacles (solid boxes) to the lattice; the snapped geometry is recorded
(``Layout.snapped``).  Thin baffles
are their thickness in whole spacings and at least six lattice layers thick (a wall
layer and two dummy layers for each face), so that no pair interaction reaches
through the plate at the Laplacian radius ``4.01 l0``; a thinner plate is thickened
with a warning (potential flow models the case's thickness, VOF where it is at least a
cell).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from slosh.case import MIN_BAFFLE_LAYERS  # noqa: F401  (re-exported: the plates' fewest layers)

log = logging.getLogger(__name__)

FLUID, WALL, DUMMY = 0, 1, 2


@dataclass
class Layout:
    positions: np.ndarray        # (N, D), tank frame; fluid first, then wall, then dummy
    kind: np.ndarray             # (N,) int8: FLUID, WALL, DUMMY
    dummy_parent: np.ndarray     # (n_dummy,) index of the nearest wall particle of each dummy
    snapped: dict = field(default_factory=dict)

    @property
    def counts(self) -> dict[str, int]:
        return {"fluid": int((self.kind == FLUID).sum()), "wall": int((self.kind == WALL).sum()),
                "dummy": int((self.kind == DUMMY).sum()), "total": int(self.kind.size)}


def _cells(length: float, spacing: float) -> int:
    return max(1, int(round(length / spacing)))


def baffle_layers(thickness: float, spacing: float) -> int:
    """Lattice layers of a baffle's solid block: its thickness in whole spacings (each
    solid site stands for a cell of side ``l0``, as the fluid's do), at least
    :data:`MIN_BAFFLE_LAYERS`."""
    return max(MIN_BAFFLE_LAYERS, int(round(thickness / spacing)))


def _baffle_box(baffle, nx: int, ny: int, spacing: float):
    """Lattice index ranges (inclusive) of a baffle's solid block."""
    layers = baffle_layers(baffle.thickness, spacing)
    # site k is centred at (k - 1/2) l0; rows 0 and ny + 1 are the bottom and roof walls
    k0 = int(round(baffle.position / spacing + 0.5 - (layers - 1) / 2))
    if baffle.orientation in ("bottom", "roof"):
        extent = _cells(baffle.size, spacing)
        ys = (0, extent) if baffle.orientation == "bottom" else (ny + 1 - extent, ny + 1)
        return (k0, k0 + layers - 1), ys
    x0 = int(round(baffle.start / spacing))
    return (x0 + 1, x0 + _cells(baffle.size, spacing)), (k0, k0 + layers - 1)


def initial_surface(case, x: np.ndarray) -> np.ndarray:
    """Initial free-surface elevation eta(x) above the still depth (tank frame)."""
    amp, length = case.initial.amplitude, case.tank.length
    if case.initial.surface == "cosine":
        return amp * np.cos(np.pi * x / length)
    if case.initial.surface == "tilt":
        return amp * (1 - 2 * x / length)
    return np.zeros_like(x)


def build_layout(case) -> Layout:
    """Generate fluid, wall and dummy particles for a case (tank frame)."""
    l0 = case.mps.spacing
    tank, dim = case.tank, case.dimension
    nx, ny = _cells(tank.length, l0), _cells(tank.height, l0)
    nz = _cells(tank.width, l0) if dim == 3 else 0
    pad = 3
    ranges = [np.arange(-pad, nx + pad + 2), np.arange(-pad, ny + pad + 2)]
    if dim == 3:
        ranges.append(np.arange(-pad, nz + pad + 2))
    idx = np.stack(np.meshgrid(*ranges, indexing="ij"), axis=-1).reshape(-1, dim)
    inside = (idx[:, 0] >= 1) & (idx[:, 0] <= nx) & (idx[:, 1] >= 1) & (idx[:, 1] <= ny)
    if dim == 3:
        inside &= (idx[:, 2] >= 1) & (idx[:, 2] <= nz)
    solid = ~inside
    snapped_baffles = []
    for k, baffle in enumerate(tank.baffles):
        layers = baffle_layers(baffle.thickness, l0)
        if layers * l0 > baffle.thickness + 0.5 * l0:
            log.warning("tank.baffles[%d]: thickness %g m modelled as %g m, the least a plate can be at spacing %g m "
                        "(%d particle layers: a wall and two dummy layers for each face); potential flow models "
                        "%g m, VOF too where it is at least a cell", k, baffle.thickness, layers * l0, l0, layers, baffle.thickness)
        (xa, xb), (ya, yb) = _baffle_box(baffle, nx, ny, l0)
        block = (idx[:, 0] >= xa) & (idx[:, 0] <= xb) & (idx[:, 1] >= ya) & (idx[:, 1] <= yb)
        solid |= block
        # the plate's faces (half a spacing outside its outermost sites), clipped to the tank
        snapped_baffles.append({"x": [max(0.0, (xa - 1) * l0), min(nx * l0, xb * l0)],
                                "y": [max(0.0, (ya - 1) * l0), min(ny * l0, yb * l0)]})
    snapped_obstacles = []
    for obstacle in tank.obstacles:
        block = np.ones(len(idx), dtype=bool)
        faces = []
        for axis, (low, high) in enumerate(obstacle.bounds(tank)):
            # the sites whose centres, (k - 1/2) l0, lie inside [low, high] snapped to the lattice
            k0, k1 = int(round(low / l0)) + 1, int(round(high / l0))
            block &= (idx[:, axis] >= k0) & (idx[:, axis] <= k1)
            faces.append([(k0 - 1) * l0, k1 * l0])
        solid |= block
        snapped_obstacles.append(dict(zip("xyz", faces)))
    interior = ~solid & inside
    # wall: solid within 1.5 l0 of the tank interior; dummy: solid within re of a wall particle
    tree_interior = cKDTree(idx[interior])
    near_interior = tree_interior.query(idx[solid], distance_upper_bound=1.5)[0] < 1.5
    solid_idx = idx[solid]
    wall_idx = solid_idx[near_interior]
    rest = solid_idx[~near_interior]
    reach = case.mps.re_number_density
    d_wall, parent = cKDTree(wall_idx).query(rest, distance_upper_bound=reach)
    keep = d_wall < reach
    dummy_idx, dummy_parent = rest[keep], parent[keep]
    fluid_idx = idx[interior & _liquid_mask(case, idx, l0)]
    positions = (np.concatenate([fluid_idx, wall_idx, dummy_idx]).astype(float) - 0.5) * l0
    kind = np.concatenate([np.full(len(fluid_idx), FLUID), np.full(len(wall_idx), WALL),
                           np.full(len(dummy_idx), DUMMY)]).astype(np.int8)
    dummy_parent = dummy_parent + len(fluid_idx)   # global index of the parent wall particle
    snapped = {"length": nx * l0, "height": ny * l0, "width": (nz * l0 if dim == 3 else tank.width),
               "baffles": snapped_baffles, "obstacles": snapped_obstacles,
               "max_relative_change": max(abs(nx * l0 - tank.length) / tank.length,
                                          abs(ny * l0 - tank.height) / tank.height,
                                          abs(nz * l0 - tank.width) / tank.width if dim == 3 else 0.0)}
    return Layout(positions, kind, dummy_parent.astype(np.int64), snapped)


def _liquid_mask(case, idx: np.ndarray, l0: float) -> np.ndarray:
    """Lattice sites filled with liquid: a layer of ``round(h / l0)`` rows (with the
    initial surface shape), or a dam-break column against the left wall."""
    x, y = (idx[:, 0] - 0.5) * l0, (idx[:, 1] - 0.5) * l0   # cell centres
    if case.liquid.column is not None:
        col = case.liquid.column
        return (x < _cells(col.width, l0) * l0) & (y < _cells(col.height, l0) * l0)
    rows = _cells(case.depth, l0)
    return y < rows * l0 + initial_surface(case, x)     # cells whose centre is under the surface


def wall_speed_bound(case, motion) -> float:
    """Largest speed of any wall point, for the Courant limit (m/s); ``motion`` is the
    case's :class:`slosh.motion.TankMotion` (a table's rates come from its splines)."""
    m = case.motion
    lever = math.hypot(case.tank.length, case.tank.height)
    total = 0.0
    comps = m.components if m.kind == "combined" else ([m] if m.kind in ("surge", "sway", "heave", "roll", "pitch") else [])
    for c in comps:
        omega = 2 * math.pi / c.period
        total += abs(c.amplitude) * omega * (lever if c.kind in ("roll", "pitch") else 1.0)
    total += sum(rate * (lever if dof in ("roll", "pitch") else 1.0) for dof, rate in motion.table_rate_bounds().items())
    return total
