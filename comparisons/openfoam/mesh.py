"""The tank mesh: a structured multi-block ``blockMesh`` in the tank frame.

Each axis is cut at *breakpoints*: the tank walls, every baffle and obstacle face and end,
and (when that leaves no sliver of a cell) the still-water level and the
dam-break column's edges, so that the initial fill and every baffle lie exactly
on cell faces.  The blocks of this lattice become ``blockMesh`` blocks; the
blocks inside a thick baffle or an obstacle (a box) are simply left out, so its faces
become walls.
A baffle thinner than a cell becomes a zero-thickness wall made by ``topoSet``
(the faces on the plate) and ``createBaffles`` (which splits them into two wall
patches), so every baffle kind of the case format is meshed without cutting
cells.

2D cases are one cell thick in ``z`` with ``empty`` front and back patches, and
that cell is :attr:`VofConfig.empty_thickness` (1 m by default) thick: interFoam
v1912 develops a checkerboard of spurious vertical velocity that scales as 1/dz
and collapses the time step when the 2D mesh is millimetres thick (measured on
this machine, see issue 4).  Pressures do not depend on it; forces per unit
width would.

``cell_size`` is the largest cell; ``grading > 1`` shrinks the cells of the
segments that touch the tank walls geometrically to ``cell_size / grading`` at
the wall.  :class:`Axis` holds every mesh-node coordinate, computed with
``blockMesh``'s own grading rule, so probe and gauge points can be put at cell
centres exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import product

import numpy as np

from slosh.errors import CaseError
from slosh.geometry import baffle_rectangle

from .foamdict import Raw, number

#: Two breakpoints closer than this fraction of the tank size are one.
MERGE = 1e-9


@dataclass
class Axis:
    """The mesh along one axis: block breakpoints, cells per block, grading per block."""

    breaks: list[float]
    counts: list[int]
    gradings: list[float]
    nodes: np.ndarray = field(init=False)

    def __post_init__(self):
        parts = [np.array([self.breaks[0]])]
        for k, (n, g) in enumerate(zip(self.counts, self.gradings)):
            a, b = self.breaks[k], self.breaks[k + 1]
            parts.append(a + (b - a) * _graded_fractions(n, g)[1:])
        self.nodes = np.concatenate(parts)

    @property
    def n_cells(self) -> int:
        return int(sum(self.counts))

    def cell_index(self, c: float) -> int:
        """Index of the cell containing ``c`` (a point on a face goes to the cell above it)."""
        k = int(np.searchsorted(self.nodes, c, side="right")) - 1
        return min(max(k, 0), len(self.nodes) - 2)

    def centre(self, c: float) -> float:
        k = self.cell_index(c)
        return 0.5 * (self.nodes[k] + self.nodes[k + 1])

    def size(self, c: float) -> float:
        k = self.cell_index(c)
        return float(self.nodes[k + 1] - self.nodes[k])

    def centres(self) -> np.ndarray:
        return 0.5 * (self.nodes[1:] + self.nodes[:-1])

    def sizes(self) -> np.ndarray:
        return np.diff(self.nodes)


def _graded_fractions(n: int, ratio: float) -> np.ndarray:
    """Node fractions of ``n`` cells with blockMesh's expansion ratio (last / first cell)."""
    if n == 1 or abs(ratio - 1.0) < 1e-12:
        return np.linspace(0.0, 1.0, n + 1)
    q = ratio ** (1.0 / (n - 1))
    return (1.0 - q ** np.arange(n + 1)) / (1.0 - q ** n)


def axis_breaks(length: float, hard: list[float], soft: list[float], cell: float, grading: float) -> list[float]:
    """The breakpoints that cut ``[0, length]`` into segments (hard: walls, baffles and
    obstacles; soft: the fill level and a dam-break column's face)."""
    tol = MERGE * length
    breaks = sorted({0.0, length, *[min(max(b, 0.0), length) for b in hard]})
    breaks = _dedupe(breaks, tol)
    for s in soft:
        # a soft breakpoint (fill level) is kept only when it leaves at least half a cell either side
        if all(abs(s - b) >= 0.5 * cell for b in breaks):
            breaks = sorted(breaks + [s])
    if grading > 1.0 and len(breaks) == 2:
        breaks = [0.0, length / 2, length]          # one segment touching both walls: grade each half
    return breaks


def build_axis(breaks: list[float], cell: float, grading: float, step: float) -> Axis:
    """The cells of each segment between ``breaks`` (:func:`axis_breaks`): ``step`` long,
    or, with ``grading > 1``, the wall segments graded from ``cell`` towards the walls."""
    segments = np.diff(breaks)
    counts, gradings = [], []
    last = len(breaks) - 2
    for k, seg in enumerate(segments):
        to_wall = grading > 1.0 and k in (0, last)
        if to_wall:
            mean = cell * (1 - 1 / grading) / math.log(grading)
            n = max(1, round(seg / mean))
            g = grading if k == 0 else 1.0 / grading      # small cells at the wall
        else:
            n, g = max(1, round(seg / step)), 1.0
        counts.append(int(n))
        gradings.append(g if n > 1 else 1.0)
    return Axis(breaks, counts, gradings)


# common_cell: the sizes it may choose, as factors of the requested cell size (from 1 / 1.2
# to 1.02), and the departure of a segment's cells from it that it accepts (log ratio)
COMMON_CELL_RANGE = (1 / 1.2, 1.02)
COMMON_CELL_JUMP = 0.01


def common_cell(segments, cell: float) -> float:
    """The cell size, near ``cell``, that splits every segment (of every axis, in
    :func:`plan_mesh`) into cells of nearly one size: square cells in 2D, cubes in 3D.

    Rounding each segment's cell count on its own left cells of other sizes and shapes:
    thesis-roll-2d at 25 mm cells had 2.0 m / 80 = 25 mm across and 0.12 m / 5 = 24 mm
    up the liquid.  On cells that are not square interFoam's wall force in a rolling
    tank departs from its contents' momentum, whose balance does not move with the mesh:
    in thesis-roll-2d (0.174 rad) the vertical force, over 50 ms windows, read 0.70 % of
    the weight heavier at 25 x 24 mm cells and 1.46 % at 12.5 x 12 mm, 1.3-1.9 % lighter
    where the cells were taller than wide by 3-20 %, growing as the square of the roll
    amplitude; at 25, 20 and 10 mm square cells within 0.02 % (after the first 50 ms);
    in surge it agrees on any cell shape (docs/findings.md, 2026-12-25).

    The candidates are each segment's length over a whole number of cells within
    ``COMMON_CELL_RANGE`` of ``cell``.  Of those whose largest departure (a segment's
    cells against the candidate, as a log ratio) is within ``COMMON_CELL_JUMP``, the
    nearest to ``cell`` is chosen; where none is (many short segments: baffles, a box),
    ``cell`` itself, each segment's count rounded to it.  Segments shorter than a cell
    (one cell whatever the size) are not counted."""
    lo, hi = cell * COMMON_CELL_RANGE[0], cell * COMMON_CELL_RANGE[1]
    long = [s for s in segments if s >= cell]
    if not long:
        return cell
    candidates = set()
    for s in long:
        candidates.update(s / n for n in range(max(1, math.floor(s / hi)), math.ceil(s / lo) + 1) if lo <= s / n <= hi)

    def jump(h):
        return max(abs(math.log(s / max(1, round(s / h)) / h)) for s in long)
    near = [h for h in candidates if jump(h) <= COMMON_CELL_JUMP]
    return min(near, key=lambda h: abs(math.log(h / cell))) if near else cell


def _dedupe(values: list[float], tol: float) -> list[float]:
    out: list[float] = []
    for v in values:
        if not out or v - out[-1] > tol:
            out.append(v)
    return out


@dataclass
class Baffles:
    """The case's baffles split by how they are meshed."""

    solid: list[tuple[float, float, float, float]]     # rectangles left out of the mesh
    thin: list[tuple[str, float, float, float]]         # ("x" or "y", plane, start, end) zero-thickness walls


@dataclass
class TankMesh:
    """Everything the generator and the sampling need to know about the mesh."""

    x: Axis
    y: Axis
    z: Axis
    dimension: int
    baffles: Baffles
    blocks: list[tuple[int, int, int]]
    # the obstacles' boxes (left out of the mesh), ((x0, y0, z0), (x1, y1, z1)); in 2D z
    # spans the mesh's one cell
    obstacles: list[tuple[tuple[float, float, float], tuple[float, float, float]]] = field(default_factory=list)

    @property
    def n_cells(self) -> int:
        return sum(self.x.counts[i] * self.y.counts[j] * self.z.counts[k] for i, j, k in self.blocks)

    def in_solid(self, x: float, y: float, z: float | None = None) -> bool:
        """Whether the point lies inside a thick baffle or an obstacle (``z`` None: at
        any ``z`` the obstacles cover, as for a 2D section)."""
        if any(x0 < x < x1 and y0 < y < y1 for x0, x1, y0, y1 in self.baffles.solid):
            return True
        return any(lo[0] < x < hi[0] and lo[1] < y < hi[1] and (z is None or lo[2] < z < hi[2])
                   for lo, hi in self.obstacles)

    def cell_centre(self, point) -> tuple[float, float, float]:
        """Centre of the mesh cell containing ``point`` (tank frame, 3 coordinates)."""
        return self.x.centre(point[0]), self.y.centre(point[1]), self.z.centre(point[2])


def cell_size(case) -> float:
    return case.vof.cell_size if case.vof.cell_size is not None else case.mps.spacing


def plan_mesh(case) -> TankMesh:
    """Lay out the block lattice for a case (no files written)."""
    tank, vof = case.tank, case.vof
    if tank.chamfers:
        raise CaseError("tank.chamfers", [c.corner for c in tank.chamfers],
                        "the VOF generator meshes rectangular sections only (chamfers are for the potential-flow "
                        "reference); remove them or use another method")
    cell = cell_size(case)
    hx, hy, solid, thin = [], [], [], []
    for b in tank.baffles:
        x0, x1, y0, y1 = baffle_rectangle(b, tank)
        if b.thickness >= cell:
            solid.append((x0, x1, y0, y1))
            hx += [x0, x1]
            hy += [y0, y1]
        elif b.orientation in ("bottom", "roof"):
            thin.append(("x", b.position, y0, y1))
            hx.append(b.position)
            hy += [y0, y1]
        else:
            thin.append(("y", b.position, x0, x1))
            hy.append(b.position)
            hx += [x0, x1]
    hz, boxes = [], []
    for o in tank.obstacles:
        bounds = o.bounds(tank)
        hx += list(bounds[0])
        hy += list(bounds[1])
        if case.dimension == 3:
            hz += list(bounds[2])
        boxes.append(bounds)
    soft_x, soft_y = [], [case.depth]
    if case.liquid.column is not None:
        soft_x.append(case.liquid.column.width)
    # one cell size for every axis: square (cubic) cells wherever the mesh is not graded
    specs = [(tank.length, hx, soft_x), (tank.height, hy, soft_y)]
    if case.dimension == 3:
        specs.append((tank.width, hz, []))
    breaks = [axis_breaks(*spec, cell, vof.grading) for spec in specs]
    step = cell if vof.grading > 1.0 else common_cell(np.concatenate([np.diff(b) for b in breaks]), cell)
    x, y, *rest = [build_axis(b, cell, vof.grading, step) for b in breaks]
    z = rest[0] if rest else Axis([0.0, vof.empty_thickness], [1], [1.0])
    z_span = (z.breaks[0], z.breaks[-1])
    obstacles = [tuple(zip(*(b if len(b) == 3 else b + (z_span,)))) for b in boxes]
    mesh = TankMesh(x, y, z, case.dimension, Baffles(solid, thin), [], obstacles)
    for i, j, k in product(range(len(x.counts)), range(len(y.counts)), range(len(z.counts))):
        centre = [0.5 * (axis.breaks[n] + axis.breaks[n + 1]) for axis, n in ((x, i), (y, j), (z, k))]
        if not mesh.in_solid(*centre):
            mesh.blocks.append((i, j, k))
    return mesh


def block_mesh_dict(mesh: TankMesh) -> dict:
    """``system/blockMeshDict``: the block lattice in metres; the blocks inside thick
    baffles are omitted, every boundary face not listed is a wall (``walls``), and in
    2D the front and back faces form the ``empty`` patch ``frontAndBack``."""
    nx, ny, nz = len(mesh.x.breaks), len(mesh.y.breaks), len(mesh.z.breaks)

    def vid(i, j, k):
        return (k * ny + j) * nx + i

    vertices = [(mesh.x.breaks[i], mesh.y.breaks[j], mesh.z.breaks[k])
                for k in range(nz) for j in range(ny) for i in range(nx)]
    blocks, front, back = [], [], []
    for i, j, k in mesh.blocks:
        v = [vid(i, j, k), vid(i + 1, j, k), vid(i + 1, j + 1, k), vid(i, j + 1, k),
             vid(i, j, k + 1), vid(i + 1, j, k + 1), vid(i + 1, j + 1, k + 1), vid(i, j + 1, k + 1)]
        cells = (mesh.x.counts[i], mesh.y.counts[j], mesh.z.counts[k])
        grading = (mesh.x.gradings[i], mesh.y.gradings[j], mesh.z.gradings[k])
        blocks.append(Raw("hex (" + " ".join(map(str, v)) + ") (" + " ".join(map(str, cells)) + ") simpleGrading ("
                          + " ".join(_num(g) for g in grading) + ")"))
        back.append(tuple(v[n] for n in (0, 3, 2, 1)))
        front.append(tuple(v[n] for n in (4, 5, 6, 7)))
    boundary = []
    if mesh.dimension == 2:
        boundary = [Raw("frontAndBack\n    {\n        type empty;\n        faces\n        (\n"
                        + "".join("            (" + " ".join(map(str, f)) + ")\n" for f in front + back)
                        + "        );\n    }")]
    return {
        "scale": 1,
        "vertices": [tuple(v) for v in vertices],
        "blocks": blocks,
        "edges": Raw("()"),
        "boundary": Raw("(\n    " + "\n    ".join(boundary) + "\n)") if boundary else Raw("()"),
        "defaultPatch": {"name": "walls", "type": "wall"},
        "mergePatchPairs": Raw("()"),
    }


def _num(v: float) -> str:
    return number(v)


def thin_baffle_dicts(mesh: TankMesh) -> tuple[dict, dict] | None:
    """``system/topoSetDict`` and ``system/createBafflesDict`` for zero-thickness baffles.

    topoSet collects, for each plate, the internal faces whose centres lie on the
    plate (a box one micro-metre thick around its plane) into a face zone;
    createBaffles duplicates those faces into two ``wall`` patches
    ``baffle<k>_master`` / ``baffle<k>_slave`` so the plate separates the fluid.
    """
    if not mesh.baffles.thin:
        return None
    eps = 1e-6 * max(mesh.x.breaks[-1], mesh.y.breaks[-1])
    zlo, zhi = mesh.z.breaks[0] - 1.0, mesh.z.breaks[-1] + 1.0
    actions, baffles = [], {}
    for k, (normal, plane, a, b) in enumerate(mesh.baffles.thin):
        if normal == "x":
            box = ((plane - eps, a + eps, zlo), (plane + eps, b - eps, zhi))
        else:
            box = ((a + eps, plane - eps, zlo), (b - eps, plane + eps, zhi))
        name = f"baffle{k}"
        actions.append({"name": f"{name}Faces", "type": "faceSet", "action": "new", "source": "boxToFace",
                        "box": Raw(f"({_num(box[0][0])} {_num(box[0][1])} {_num(box[0][2])}) "
                                   f"({_num(box[1][0])} {_num(box[1][1])} {_num(box[1][2])})")})
        actions.append({"name": f"{name}Zone", "type": "faceZoneSet", "action": "new", "source": "setToFaceZone",
                        "faceSet": f"{name}Faces"})
        baffles[name] = {"type": "faceZone", "zoneName": f"{name}Zone",
                         "patches": {"master": {"name": f"{name}_master", "type": "wall"},
                                     "slave": {"name": f"{name}_slave", "type": "wall"}}}
    return {"actions": actions}, {"internalFacesOnly": True, "baffles": baffles}
