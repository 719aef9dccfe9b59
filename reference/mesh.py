"""Finite-element meshes of the still liquid region of a tank section.

The liquid region of a section is

    Omega = {0 < x < L, 0 < y < h}  minus the chamfer triangles  minus the baffles,

in the tank frame (``x`` from the left wall, ``y`` up from the bottom, ``h`` the
still-water depth).  A baffle of zero thickness is a thin plate: a *slit* in the
mesh.  The nodes on a slit are duplicated (one copy per side), so the two faces of
the plate are separate boundaries carrying ``d phi / dn = 0`` and the potential may
jump across the plate.  A horizontal plate of zero thickness lying exactly on the
still-water level is a *lid*: the surface under it is a wall, not free surface.  A
baffle with a thickness is a *block*: its rectangle (:func:`slosh.geometry.baffle_rectangle`)
is cut out of the liquid, so the potential-flow section is the plate the MPS and VOF
methods model (an MPS plate is at least six particle layers thick, ``mps.particles``).

Construction (all boundaries are straight, so refinement never moves them):

1. breakpoints in ``x`` and ``y``: walls, still-water level, baffle ends and block
   faces, chamfer ends; closed under the chamfer lines (a breakpoint in ``x`` inside a chamfer's
   range adds the ``y`` where the chamfer line crosses it and vice versa), so that
   every chamfer line runs along cell diagonals of the tensor grid;
2. every interval subdivided uniformly to the target size (intervals tied by a
   chamfer line share one count, so the diagonals survive), each cell split into
   two right triangles mirrored about the tank centre (a symmetric tank gets a
   symmetric mesh, so the parity of a mode is exact); cells cut by a chamfer keep
   the triangle on the liquid side, cells inside a block are left out;
3. slits: around each node on a slit the triangles are grouped into sectors that
   touch through non-slit edges; each sector gets its own copy of the node;
4. grading: red-green-blue refinement (scikit-fem ``refined(marked)``) of the
   elements near every singular point, ``levels`` times, halving the size each time.
   A baffle tip is a re-entrant corner of angle ``2 pi`` where the potential behaves
   like ``r^(1/2)`` and the eigenvalue error of a uniform mesh is only ``O(h)``; a
   block's corner in the liquid, of angle ``3 pi / 2``, gives ``r^(2/3)``; a
   chamfer corner of angle ``3 pi / 4`` gives ``r^(4/3)`` (Grisvard, *Elliptic
   problems in nonsmooth domains*, 1985).  The geometric grading restores the
   smooth-problem rate down to the finest ring.

3D boxes are the 2D section extruded across the width: each prism split into three
tetrahedra by the sorted-vertex rule, which keeps neighbouring prisms conforming.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np

from slosh.errors import CaseError
from slosh.geometry import baffle_rectangle

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Cut:
    """A chamfer: the triangle ``w(x, y) < 0`` is not liquid;
    ``w = sx (x - cx) / a + sy (y - cy) / b - 1`` with the corner ``(cx, cy)``."""

    index: int
    cx: float
    cy: float
    a: float
    b: float
    sx: int
    sy: int
    segment: tuple[tuple[float, float], tuple[float, float]]  # the cut line inside the liquid

    def w(self, x, y):
        return self.sx * (np.asarray(x) - self.cx) / self.a + self.sy * (np.asarray(y) - self.cy) / self.b - 1.0

    def y_of(self, x: float) -> float:
        return self.cy + self.sy * self.b * (1.0 - self.sx * (x - self.cx) / self.a)

    def x_of(self, y: float) -> float:
        return self.cx + self.sx * self.a * (1.0 - self.sy * (y - self.cy) / self.b)


@dataclass(frozen=True)
class Section:
    """The liquid region of a section, as the mesher sees it."""

    length: float
    depth: float
    cuts: tuple[Cut, ...] = ()
    slits: tuple[tuple[int, tuple[float, float, float, float]], ...] = ()  # (baffle, (x0, y0, x1, y1))
    lids: tuple[tuple[float, float], ...] = ()
    ignored: tuple[int, ...] = ()  # baffles wholly above the liquid
    blocks: tuple[tuple[int, tuple[float, float, float, float]], ...] = ()  # (baffle, (x0, x1, y0, y1)) cut out

    @property
    def rectangular(self) -> bool:
        return not (self.cuts or self.slits or self.lids or self.blocks)

    def in_block(self, x, y, tol: float = 0.0):
        """Whether points lie inside a block (by more than ``tol``)."""
        x, y = np.asarray(x), np.asarray(y)
        out = np.zeros(np.broadcast(x, y).shape, dtype=bool)
        for _, (x0, x1, y0, y1) in self.blocks:
            out |= (x > x0 + tol) & (x < x1 - tol) & (y > y0 + tol) & (y < y1 - tol)
        return out

    def inside(self, x: float, y: float, tol: float) -> bool:
        """Strictly inside the liquid (not on a wall, the surface, a chamfer or a block's face)."""
        return (tol < x < self.length - tol and tol < y < self.depth - tol
                and all(c.w(x, y) * min(c.a, c.b) > tol for c in self.cuts)
                and not any(x0 - tol <= x <= x1 + tol and y0 - tol <= y <= y1 + tol for _, (x0, x1, y0, y1) in self.blocks))

    def singular_points(self, tol: float) -> list[tuple[float, float, float]]:
        """``(x, y, mu)``: baffle tips inside the liquid (interior angle ``2 pi``,
        ``mu = 1/2``) and chamfer corners (``mu = pi / alpha``, alpha the interior
        angle), where the potential behaves like ``r^mu``."""
        pts = []
        for _, (x0, y0, x1, y1) in self.slits:
            pts += [(*p, 0.5) for p in ((x0, y0), (x1, y1)) if self.inside(*p, tol)]
        for k, (x0, x1, y0, y1) in self.blocks:
            others = dataclasses.replace(self, blocks=tuple(b for b in self.blocks if b[0] != k))
            # a corner inside the liquid is re-entrant, 3 pi / 2; one on a wall or the surface is not
            pts += [(x, y, 2.0 / 3.0) for x in (x0, x1) for y in (y0, y1) if others.inside(x, y, tol)]
        for c in self.cuts:
            slope = math.atan2(c.b, c.a)  # angle between the cut line and the horizontal
            for x, y in c.segment:
                on_vertical_wall = abs(x - c.cx) < tol
                alpha = math.pi / 2 + slope if on_vertical_wall else math.pi - slope
                if abs(y - self.depth) < tol:  # the cut line meets the free surface
                    alpha = slope if c.sy > 0 else math.pi - slope
                pts.append((x, y, math.pi / alpha))
        return pts


# --------------------------------------------------------------------------- geometry
def liquid_section(tank, depth: float) -> Section:
    """The liquid region of ``tank`` filled to ``depth``; refuses baffles and chamfers
    that lie outside the tank or overlap, with :class:`CaseError`."""
    from slosh.case import CHAMFER_CORNERS, _validate_baffle  # noqa: PLC0415
    L, H = float(tank.length), float(tank.height)
    if not 0 < depth < H:
        raise CaseError("liquid.depth", depth, f"the still-water depth must lie in (0, tank.height = {H:g}) m "
                        "(a fill ratio strictly between 0 and 1)")
    if getattr(tank, "obstacles", ()):
        raise CaseError("tank.obstacles", len(tank.obstacles), "the potential-flow reference meshes tank sections "
                        "with baffles and chamfers, not obstacles: remove them for the modes")
    h, tol = float(depth), 1e-9 * max(L, H)
    cuts = []
    for k, c in enumerate(tank.chamfers):
        if c.corner not in CHAMFER_CORNERS:
            raise CaseError(f"tank.chamfers[{k}].corner", c.corner, f"allowed: {', '.join(CHAMFER_CORNERS)}")
        if not (0 < c.horizontal < L / 2 + tol and 0 < c.vertical < H):
            raise CaseError(f"tank.chamfers[{k}]", dataclasses.asdict(c), "legs must be > 0 and inside the tank "
                            f"(horizontal <= L/2 = {L / 2:g} m, vertical < H = {H:g} m)")
        bottom, left = c.corner.startswith("bottom"), c.corner.endswith("left")
        cx, cy, sx, sy = (0.0 if left else L), (0.0 if bottom else H), (1 if left else -1), (1 if bottom else -1)
        a, b = c.horizontal, c.vertical
        cut = Cut(k, cx, cy, a, b, sx, sy, ((0, 0), (0, 0)))
        if bottom:
            top_y = min(b, h)
            seg = ((cx + sx * a, 0.0), (cut.x_of(top_y), top_y))
        elif H - b < h - tol:
            seg = ((cx, H - b), (cut.x_of(h), h))
        else:
            continue  # wholly above the liquid
        cuts.append(dataclasses.replace(cut, segment=seg))
    for i, ci in enumerate(cuts):
        for cj in cuts[i + 1:]:
            if ci.sx == cj.sx and ci.sy != cj.sy:
                lo, hi = (ci, cj) if ci.sy > 0 else (cj, ci)
                if lo.b + hi.b > H - tol:
                    raise CaseError("tank.chamfers", [tank.chamfers[c.index].corner for c in (ci, cj)], "chamfers on the same wall "
                                    "overlap inside the liquid: their vertical legs must sum to less than the tank height")
    slits, lids, ignored, blocks = [], [], [], []
    for k, b in enumerate(tank.baffles):
        _validate_baffle(f"tank.baffles[{k}]", b, tank)
        if b.thickness > 0:
            x0, x1, y0, y1 = baffle_rectangle(b, tank)
            if y0 >= h - tol:
                ignored.append(k)
            else:
                blocks.append((k, (max(x0, 0.0), min(x1, L), max(y0, 0.0), min(y1, h))))
            continue
        if b.orientation == "bottom":
            slits.append((k, (b.position, 0.0, b.position, min(b.size, h))))
        elif b.orientation == "roof":
            if H - b.size < h - tol:
                slits.append((k, (b.position, H - b.size, b.position, h)))
            else:
                ignored.append(k)
        elif b.position > h + tol:
            ignored.append(k)
        elif b.position > h - tol:
            lids.append((b.start, b.start + b.size))
        else:
            slits.append((k, (b.start, b.position, b.start + b.size, b.position)))
    for i, (ki, bi) in enumerate(blocks):
        for kj, bj in blocks[i + 1:] + [(k, _slit_box(s)) for k, s in slits]:
            if bi[0] < bj[1] - tol and bj[0] < bi[1] - tol and bi[2] < bj[3] - tol and bj[2] < bi[3] - tol:
                raise CaseError("tank.baffles", [ki, kj], "baffles overlap inside the liquid: the potential-flow "
                                "mesher needs them apart")
    return Section(L, h, tuple(cuts), tuple(slits), tuple(lids), tuple(ignored), tuple(blocks))


def _slit_box(slit) -> tuple[float, float, float, float]:
    x0, y0, x1, y1 = slit
    return (x0, x1, y0, y1)


# --------------------------------------------------------------------------- 2D mesh
def _merge(values, tol):
    out = []
    for v in sorted(values):
        if not out or v - out[-1] > tol:
            out.append(v)
    return out


def _breakpoints(sec: Section, tol: float):
    X = {0.0, sec.length} | {v for _, s in sec.slits for v in (s[0], s[2])} | {v for lid in sec.lids for v in lid}
    Y = {0.0, sec.depth} | {v for _, s in sec.slits for v in (s[1], s[3])}
    X |= {v for _, b in sec.blocks for v in b[:2]}
    Y |= {v for _, b in sec.blocks for v in b[2:]}
    for c in sec.cuts:
        X |= {p[0] for p in c.segment}
        Y |= {p[1] for p in c.segment}
    X, Y = _merge(X, tol), _merge(Y, tol)
    for _ in range(12):  # closure under the chamfer lines
        nx, ny = len(X), len(Y)
        for c in sec.cuts:
            (xa, ya), (xb, yb) = c.segment
            X += [c.x_of(y) for y in Y if min(ya, yb) + tol < y < max(ya, yb) - tol]
            Y += [c.y_of(x) for x in X if min(xa, xb) + tol < x < max(xa, xb) - tol]
        X, Y = _merge(X, tol), _merge(Y, tol)
        if (len(X), len(Y)) == (nx, ny):
            return np.array(X), np.array(Y)
    raise CaseError("tank.chamfers", [c.index for c in sec.cuts], "this combination of chamfers cannot be meshed "
                    "by the tensor-grid mesher (their lines generate endless breakpoints); make them symmetric")


def _subdivide(sec: Section, X, Y, hx: float, hy: float, tol: float):
    """Uniform subdivision; intervals tied by a chamfer line share one count."""
    parent = {}

    def find(k):
        while parent.get(k, k) != k:
            k = parent[k]
        return k
    for c in sec.cuts:
        (xa, _), (xb, _) = c.segment
        for i in range(len(X) - 1):
            if min(xa, xb) - tol <= X[i] and X[i + 1] <= max(xa, xb) + tol:
                y0, y1 = sorted((c.y_of(X[i]), c.y_of(X[i + 1])))
                j = int(np.argmin(abs(Y - y0)))
                if abs(Y[j] - y0) > 1e3 * tol or j + 1 >= len(Y) or abs(Y[j + 1] - y1) > 1e3 * tol:
                    raise RuntimeError("chamfer closure failed")  # a bug, not a user error
                parent[find(("y", j))] = find(("x", i))
    count = {}
    for axis, B, hh in (("x", X, hx), ("y", Y, hy)):
        for i in range(len(B) - 1):
            r = find((axis, i))
            count[r] = max(count.get(r, 1), math.ceil((B[i + 1] - B[i]) / hh - 1e-6))
    out = []
    for axis, B in (("x", X), ("y", Y)):
        pts = [np.linspace(B[i], B[i + 1], count[find((axis, i))] + 1)[:-1] for i in range(len(B) - 1)]
        out.append(np.concatenate(pts + [B[-1:]]))
    return out


def _triangles(sec: Section, xs, ys, tol: float) -> np.ndarray:
    nx = len(xs) - 1
    vid = lambda i, j: i + j * (nx + 1)  # noqa: E731
    I, J = np.meshgrid(np.arange(nx), np.arange(len(ys) - 1), indexing="ij")
    I, J = I.ravel(), J.ravel()
    v00, v10, v01, v11 = vid(I, J), vid(I + 1, J), vid(I, J + 1), vid(I + 1, J + 1)
    status = np.zeros(I.size, int)  # 0 full, 1 removed, 2 keep (00,10,11), 3 (00,11,01), 4 (00,10,01), 5 (10,11,01)
    for c in sec.cuts:
        s = min(c.a, c.b)
        w00, w10, w01, w11 = (c.w(xs[a], ys[b]) * s for a, b in ((I, J), (I + 1, J), (I, J + 1), (I + 1, J + 1)))
        ws = np.stack([w00, w10, w01, w11])
        removed = np.all(ws <= tol, axis=0)
        cut = ~removed & ~np.all(ws >= -tol, axis=0)
        status[removed] = 1
        on = np.abs(ws) < 1e3 * tol
        slash, back = cut & on[0] & on[3], cut & on[1] & on[2]
        if np.any(cut & ~slash & ~back):
            raise RuntimeError("a chamfer line crosses a cell off its diagonal")  # a bug, not a user error
        status[slash] = np.where(w10[slash] > 0, 2, 3)
        status[back] = np.where(w00[back] > 0, 4, 5)
    if sec.blocks:
        status[sec.in_block((xs[I] + xs[I + 1]) / 2, (ys[J] + ys[J + 1]) / 2)] = 1
    left = (xs[I] + xs[I + 1]) / 2 < sec.length / 2
    full = status == 0
    tris = [np.stack([v00, v10, v11], 1)[(full & left) | (status == 2)],
            np.stack([v00, v11, v01], 1)[(full & left) | (status == 3)],
            np.stack([v00, v10, v01], 1)[(full & ~left) | (status == 4)],
            np.stack([v10, v11, v01], 1)[(full & ~left) | (status == 5)]]
    return np.concatenate(tris)


def _slit_edges(sec: Section, xs, ys, tol: float) -> set[tuple[int, int]]:
    nx = len(xs) - 1
    vid = lambda i, j: i + j * (nx + 1)  # noqa: E731
    edges = set()
    for _, (x0, y0, x1, y1) in sec.slits:
        if x0 == x1:
            i = int(np.argmin(abs(xs - x0)))
            js = np.nonzero((ys[:-1] >= y0 - tol) & (ys[1:] <= y1 + tol))[0]
            edges |= {(vid(i, j), vid(i, j + 1)) for j in js}
        else:
            j = int(np.argmin(abs(ys - y0)))
            iis = np.nonzero((xs[:-1] >= x0 - tol) & (xs[1:] <= x1 + tol))[0]
            edges |= {(vid(i, j), vid(i + 1, j)) for i in iis}
    return edges


def _split_slits(p: np.ndarray, t: np.ndarray, slit_edges: set) -> tuple[np.ndarray, np.ndarray]:
    """Duplicate every node on a slit once per sector of triangles around it."""
    t = t.copy()
    verts = np.array(sorted({v for e in slit_edges for v in e}), dtype=int)
    if verts.size == 0:
        return p, t
    new_points = []
    rows, cols = np.nonzero(np.isin(t, verts))
    incident: dict[int, list[int]] = {}
    for r, c in zip(rows, cols):
        incident.setdefault(int(t[r, c]), []).append(int(r))
    next_id = p.shape[1]
    for v, tris in incident.items():
        parent = {r: r for r in tris}

        def find(r):
            while parent[r] != r:
                r = parent[r]
            return r
        through: dict[int, int] = {}
        for r in tris:
            for w in t[r]:
                if w == v or (min(v, w), max(v, w)) in slit_edges:
                    continue
                if w in through:
                    parent[find(r)] = find(through[w])
                else:
                    through[w] = r
        roots = sorted({find(r) for r in tris})
        for root in roots[1:]:
            for r in tris:
                if find(r) == root:
                    t[r][t[r] == v] = next_id
            new_points.append(p[:, v])
            next_id += 1
    if new_points:
        p = np.hstack([p, np.array(new_points).T])
    return p, t


def n_components(mesh) -> int:
    """Connected parts of a mesh, through shared facets (slits separate)."""
    from scipy.sparse import coo_matrix  # noqa: PLC0415
    from scipy.sparse.csgraph import connected_components  # noqa: PLC0415
    f2t = mesh.f2t[:, mesh.f2t[1] >= 0]
    n = mesh.t.shape[1]
    graph = coo_matrix((np.ones(f2t.shape[1]), (f2t[0], f2t[1])), shape=(n, n))
    return connected_components(graph, directed=False)[0]


def _grade(mesh, pts: np.ndarray, h: float, order: int, levels: int, radius: float):
    """Refine until the element size is below ``h (r / R)^gamma`` near every singular
    point, ``gamma = 1 - mu / p`` (the radial grading that restores the smooth rate
    for ``r^mu`` with elements of degree ``p``; Babuska, Kellogg & Pitkaranta 1979,
    Numer. Math. 33), and never below ``h 2^-levels``."""
    gamma = np.clip(1.0 - 0.9 * pts[:, 2] / order, 0.0, 1.0)
    for _ in range(levels):
        x = mesh.p[:, mesh.t]
        centre = x.mean(axis=1)
        area = 0.5 * np.abs((x[0, 1] - x[0, 0]) * (x[1, 2] - x[1, 0]) - (x[0, 2] - x[0, 0]) * (x[1, 1] - x[1, 0]))
        size = np.sqrt(2 * area)
        r = np.linalg.norm(centre[:, :, None] - pts[:, :2].T[:, None, :], axis=0)
        target = np.min(h * np.minimum(np.maximum(r, 1e-300) / radius, 1.0) ** gamma[None, :], axis=1)
        marked = np.nonzero((size > 1.4 * np.maximum(target, h * 1e-9)) & (r.min(axis=1) < radius))[0]
        if marked.size == 0:
            break
        mesh = mesh.refined(marked)
    return mesh


def build_2d(sec: Section, resolution: int = 64, levels: int = 10, min_layers: int = 8, order: int = 2):
    """Triangle mesh (scikit-fem ``MeshTri``) of a section: ``resolution`` cells along
    the length before grading, at least ``min_layers`` over the depth, graded for
    elements of degree ``order``."""
    from skfem import MeshTri  # noqa: PLC0415
    tol = 1e-9 * max(sec.length, sec.depth)
    X, Y = _breakpoints(sec, tol)
    hx = sec.length / resolution
    xs, ys = _subdivide(sec, X, Y, hx, min(hx, sec.depth / min_layers), tol)
    t = _triangles(sec, xs, ys, tol)
    P = np.stack(np.meshgrid(xs, ys, indexing="xy")).reshape(2, -1)
    p, t = _split_slits(P, t, _slit_edges(sec, xs, ys, tol))
    used, t = np.unique(t, return_inverse=True)
    mesh = MeshTri(np.ascontiguousarray(p[:, used]), np.ascontiguousarray(t.reshape(-1, 3).T, dtype=np.int32))
    pts = [p for p in sec.singular_points(tol) if p[2] < order]
    if pts and levels > 0:
        mesh = _grade(mesh, np.array(pts), hx, order, levels, radius=0.5 * min(sec.length, sec.depth))
    return mesh


def free_surface_facets(mesh, sec: Section) -> np.ndarray:
    """Boundary facets on the still-water level ``y = h`` and not under a lid."""
    bf = mesh.boundary_facets()
    ys = mesh.p[1, mesh.facets[:, bf]]
    on = np.all(np.abs(ys - sec.depth) < 1e-9 * max(sec.length, sec.depth), axis=0)
    xm = mesh.p[0, mesh.facets[:, bf]].mean(axis=0)
    for x0, x1 in sec.lids:
        on &= ~((xm > x0) & (xm < x1))
    return bf[on]


def check_connected(tank, depth: float) -> Section:
    """The section, after refusing baffles that split the liquid into separate parts."""
    sec = liquid_section(tank, depth)
    coarse = dict(resolution=1, levels=0, min_layers=1)
    if (sec.slits or sec.blocks) and n_components(build_2d(sec, **coarse)) > 1:
        culprits = [k for k in range(len(tank.baffles)) if n_components(build_2d(liquid_section(
            dataclasses.replace(tank, baffles=tank.baffles[:k] + tank.baffles[k + 1:]), depth), **coarse)) == 1]
        key, value = "tank.baffles", [dataclasses.asdict(b) for b in tank.baffles]
        if culprits:
            key, value = f"tank.baffles[{culprits[0]}]", dataclasses.asdict(tank.baffles[culprits[0]])
        also = f" (removing any of baffles {culprits} reconnects it)" if len(culprits) > 1 else ""
        raise CaseError(key, value, f"the baffles cut the liquid (depth {depth:g} m) into disconnected parts{also}; "
                        "allowed: baffles that leave the liquid connected (a bottom baffle shorter than the depth, "
                        "a horizontal plate that does not close off a pocket)")
    if sec.lids:
        total = sum(x1 - x0 for x0, x1 in sec.lids)
        if total >= sec.length - 1e-9:
            raise CaseError("tank.baffles", [dataclasses.asdict(b) for b in tank.baffles],
                            "horizontal plates at the still-water level cover the whole free surface")
    return sec


# --------------------------------------------------------------------------- 3D
def extrude(mesh2d, width: float, layers: int):
    """Tetrahedra (``MeshTet``) of the section extruded over ``0 <= z <= width``;
    coordinates ``(x, y, z)`` with ``y`` up."""
    from skfem import MeshTet  # noqa: PLC0415
    p2, t2 = mesh2d.p, np.sort(mesh2d.t, axis=0)
    n = p2.shape[1]
    z = np.linspace(0.0, width, layers + 1)
    p = np.vstack([np.tile(p2, layers + 1), np.repeat(z, n)])
    tets = []
    for k in range(layers):
        a0, b0, c0 = t2 + k * n
        a1, b1, c1 = t2 + (k + 1) * n
        tets += [np.stack([a0, b0, c0, a1]), np.stack([b0, c0, a1, b1]), np.stack([c0, a1, b1, c1])]
    return MeshTet(np.ascontiguousarray(p), np.ascontiguousarray(np.hstack(tets), dtype=np.int32))
