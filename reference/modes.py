"""Natural sloshing modes of the liquid in a tank, from linear potential flow.

The liquid at rest fills ``Omega`` (the section of :mod:`reference.mesh`: a rectangle
with baffles as thin plates and chamfered corners; in 3D the section extruded over
the width).  A natural mode ``Phi = phi(x) cos(omega t)`` satisfies (Faltinsen &
Timokha, *Sloshing*, 2009, sec. 4.1; ``../shared/docs/method.md`` sec. 4)

    lap phi = 0 in Omega,   d phi / dn = 0 on walls and baffles,
    d phi / dy = (omega^2 / g) phi  on the mean free surface Sigma_0 (y = h),

whose weak form with P1 or P2 Lagrange elements (scikit-fem) is the generalized
eigenproblem

    K phi = lambda M_fs phi,   lambda = omega^2 / g,
    K = int_Omega grad u . grad v,   M_fs = int_Sigma0 u v.

``M_fs`` is singular (interior degrees of freedom), so it is solved by shift-invert
Lanczos (``eigsh(K, M=M_fs, sigma < 0)``); the first eigenvalue, ``lambda = 0``
(the constant), is dropped.  The free-surface elevation of a mode is
``eta_n(x) = (omega_n / g) phi_n(x, h)`` up to its phase; it is returned normalised
to ``max |eta_n| = 1``.

For a rectangle the closed form is (Faltinsen 1978, J. Ship Res. 22; thesis 2-26..28)

    omega_mn^2 = g k_mn tanh(k_mn h),   k_mn = pi sqrt((m / L)^2 + (n / W)^2),

``m = 1, 2, ...`` in 2D.  Surge excites a mode in proportion to ``int_Sigma0 x phi_n``,
roll to that and to ``int_Sigma0 Psi phi_n`` with ``Psi`` the Stokes-Joukowski
potential of the rotation (see :mod:`reference.linear`); in a tank symmetric about
its centre both vanish for the symmetric modes.  Heave excites no mode linearly
(only parametrically).
"""
from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from slosh.errors import CaseError

from . import mesh as meshing

log = logging.getLogger(__name__)
if logging.getLogger("skfem").level == logging.NOTSET:
    logging.getLogger("skfem").setLevel(logging.WARNING)  # one INFO line per assembly is noise here

#: default mesh: base cells along the length (2D: plain rectangle / graded section; 3D),
#: the most grading refinements near a singular point
DEFAULT_RESOLUTION = {2: 96, "graded": 64, 3: 16}
DEFAULT_LEVELS = 40
ARPACK_SEED = 20261225   # the eigensolver's start vector (modal_basis)
PARITY_TOL = 1e-3       # a mode is (anti)symmetric when the other part holds < 0.1 % of its norm
COUPLING_TOL = 1e-4     # a normalised coupling below this excites nothing (mesh asymmetry is ~1e-10)


@dataclass
class Mode:
    n: int
    omega: float
    period: float
    symmetry: str                       # about x = L/2: antisymmetric | symmetric | mixed
    odd_fraction: float                 # share of ||eta||^2 antisymmetric about x = L/2
    eta_x: np.ndarray                   # free-surface points: x (2D) or (x, z) rows (3D)
    eta: np.ndarray                     # eta_n at those points, max |eta| = 1
    coupling: dict = field(default_factory=dict)  # int_Sigma0 f phi_n, f = x, z or Psi; int phi_n^2 = 1
    excited: bool | None = None
    closed_form_omega: float | None = None
    symmetry_across: str | None = None  # 3D: about z = W/2

    def summary(self) -> dict:
        return {"n": self.n, "omega": self.omega, "period": self.period, "symmetry": self.symmetry,
                "excited": self.excited, "closed_form_omega": self.closed_form_omega}


@dataclass
class ModeSet:
    modes: list[Mode]
    mesh: dict
    elapsed_s: float
    field_norms: dict = field(default_factory=dict)  # ||f - mean f|| on the surface, per coupling

    def first_antisymmetric(self) -> Mode:
        for m in self.modes:
            if m.odd_fraction > 0.5:
                return m
        raise CaseError("tank", "section", f"none of the first {len(self.modes)} modes is mainly antisymmetric")


# --------------------------------------------------------------------------- closed form
def closed_form_omegas(length: float, depth: float, gravity: float, n: int, width: float | None = None):
    """The ``n`` lowest ``omega_mn`` of a rectangular tank (3D when ``width`` is given),
    as a list of ``(omega, (m, n))`` sorted by frequency."""
    if width is None:
        pairs = [(m, 0) for m in range(1, n + 1)]
    else:
        r = n + 2
        pairs = [(m, k) for m in range(r) for k in range(r) if (m, k) != (0, 0)]
    out = []
    for m, k in pairs:
        kk = math.pi * math.hypot(m / length, k / width if width else 0.0)
        out.append((math.sqrt(gravity * kk * math.tanh(kk * depth)), (m, k)))
    return sorted(out)[:n]


# --------------------------------------------------------------------------- FE solve
def _element(dim: int, order: int):
    import skfem  # noqa: PLC0415
    table = {(2, 1): skfem.ElementTriP1, (2, 2): skfem.ElementTriP2,
             (3, 1): skfem.ElementTetP1, (3, 2): skfem.ElementTetP2}
    if (dim, order) not in table:
        raise CaseError("order", order, "allowed: 1 (P1), 2 (P2)")
    return table[(dim, order)]()


def _spd_lu(A):
    """Sparse LU of a symmetric positive definite matrix: minimum degree on A + A^T
    without pivoting (3x faster than the default COLAMD on these meshes, measured)."""
    from scipy.sparse.linalg import splu  # noqa: PLC0415
    return splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def _rotation_potential(basis, mesh, axis: str, pivot, K) -> np.ndarray:
    """Stokes-Joukowski potential: lap Psi = 0, d Psi / dn = (e_axis x (r - pivot)) . n
    on the whole boundary (walls, both faces of every baffle, mean free surface)."""
    from skfem import FacetBasis, LinearForm, asm  # noqa: PLC0415
    p = np.asarray(pivot, float)

    @LinearForm
    def flux(v, w):
        x = w.x
        if axis == "roll":      # about z: (-(y - yp), x - xp, 0)
            vn = -(x[1] - p[1]) * w.n[0] + (x[0] - p[0]) * w.n[1]
        else:                   # pitch, about x: (0, -(z - zp), y - yp)
            vn = -(x[2] - p[2]) * w.n[1] + (x[1] - p[1]) * w.n[2]
        return vn * v
    fb = FacetBasis(mesh, basis.elem, facets=mesh.boundary_facets())
    b = asm(flux, fb)
    psi = np.zeros(len(b))  # pure Neumann: fix psi[0] = 0 (the data integrate to zero: div of a rotation is 0)
    psi[1:] = _spd_lu(K[1:, 1:]).solve(b[1:])
    return psi


def _mirrored(values: np.ndarray, rep: np.ndarray, axis: int, centre: float) -> np.ndarray:
    """``values`` (modes x surface points) at the points mirrored about ``centre``:
    the matching point where the mesh is symmetric there (nearest neighbour much
    closer than the second nearest), linear interpolation elsewhere."""
    from scipy.interpolate import LinearNDInterpolator  # noqa: PLC0415
    from scipy.spatial import cKDTree  # noqa: PLC0415
    target = rep.copy()
    target[:, axis] = 2 * centre - target[:, axis]
    dist, idx = cKDTree(rep).query(target, k=2)
    out = values[:, idx[:, 0]]
    loose = dist[:, 0] > 0.1 * dist[:, 1]
    if np.any(loose):
        if rep.shape[1] == 2 or np.ptp(rep[:, 2]) == 0:   # 2D: along x
            order = np.argsort(rep[:, 0])
            out[:, loose] = np.array([np.interp(target[loose, 0], rep[order, 0], v[order]) for v in values])
        else:
            pts = rep[:, [0, 2]]
            for k, v in enumerate(values):
                f = LinearNDInterpolator(pts, v)(target[loose][:, [0, 2]])
                out[k, loose] = np.where(np.isnan(f), v[idx[loose, 0]], f)
    return out


def _parity(v: np.ndarray, w: np.ndarray, Mss) -> float:
    """Antisymmetric share ``||v - w||^2 / (||v - w||^2 + ||v + w||^2)`` (surface mass
    matrix), ``w`` the mirror image of ``v``: exactly ``||v_odd||^2 / ||v||^2`` when the
    surface is symmetric, and still within [0, 1] when it is not."""
    odd, even = v - w, v + w
    a, b = float(odd @ (Mss @ odd)), float(even @ (Mss @ even))
    return a / (a + b) if a + b > 0 else 0.0


def _label(odd: float) -> str:
    return "antisymmetric" if odd > 1 - PARITY_TOL else "symmetric" if odd < PARITY_TOL else "mixed"


@dataclass
class ModalBasis:
    """The finite-element eigenproblem of a section, solved: what :func:`natural_modes`
    reports from, and what the linear response of any section (:mod:`reference.section`)
    superposes.  ``vec[:, k]`` is the potential of mode ``k + 1`` at every unknown of
    ``basis``, normalised to ``int_Sigma0 phi^2 = 1``; ``lam`` its ``omega^2 / g``; ``M``
    the free-surface mass matrix; ``dofs`` the unknowns on the free surface ``fs``."""

    section: object
    mesh: object
    basis: object
    K: object
    M: object
    fs: np.ndarray
    dofs: np.ndarray
    lam: np.ndarray
    vec: np.ndarray
    dimension: int
    resolution: int
    graded: bool
    layers: int | None = None


def modal_basis(tank, depth: float, n: int, order: int = 2, resolution: int | None = None,
                levels: int | None = None, layers: int | None = None, dimension: int | None = None) -> ModalBasis:
    """Mesh the liquid of ``tank`` at ``depth`` and solve for its ``n`` lowest sloshing
    modes (the zero mode dropped); the arguments as for :func:`natural_modes`."""
    from scipy.sparse.linalg import LinearOperator, eigsh  # noqa: PLC0415
    from threadpoolctl import threadpool_limits  # noqa: PLC0415
    from skfem import Basis, FacetBasis, asm  # noqa: PLC0415
    from skfem.models.poisson import laplace, mass  # noqa: PLC0415
    if not isinstance(n, int) or n < 1:
        raise CaseError("n", n, "the number of modes must be an integer >= 1")
    dim = dimension or tank.dimension
    sec = meshing.check_connected(tank, depth)
    graded = bool(sec.singular_points(1e-9 * tank.length))
    res = resolution or DEFAULT_RESOLUTION["graded" if dim == 2 and graded else dim]
    lev = DEFAULT_LEVELS if levels is None else levels
    m2 = meshing.build_2d(sec, resolution=res, levels=lev, order=order)
    nz = None
    if dim == 3:
        nz = layers or max(4, math.ceil(tank.width / (tank.length / res)))
        mesh = meshing.extrude(m2, tank.width, nz)
    else:
        mesh = m2
    fs = meshing.free_surface_facets(mesh, sec)
    elem = _element(dim, order)
    basis = Basis(mesh, elem)
    K = asm(laplace, basis)
    M = asm(mass, FacetBasis(mesh, elem, facets=fs))
    dofs = basis.get_dofs(facets=fs).flatten()
    if dofs.size < n + 3:
        raise CaseError("n", n, f"the mesh has only {dofs.size} free-surface unknowns; ask for fewer modes")
    sigma = -0.1 * math.pi / tank.length   # below the zero mode: K - sigma M is positive definite
    lu = _spd_lu(K - sigma * M)
    # a seeded start vector: without one, SciPy's eigsh draws ARPACK's from the
    # operating system's entropy (SciPy >= 1.15), and the eigenvalues then differ in their
    # last digits from call to call.  Measured 2026-12-25 (SciPy 1.17.1): the first
    # period of forced-surge-baffle's section, 1.3194891357582780 or ...788 from one
    # process to the next, moved its walls' speed in the last bits, and its MPS runs grew
    # that into realisations whose probes differed from the 7th digit at 0.15 s
    # (tests/test_reproducible.py)
    start = np.random.default_rng(ARPACK_SEED).uniform(-1.0, 1.0, K.shape[0])
    with threadpool_limits(1):  # measured faster for these sparse solves on a 2-core machine
        # the Krylov space lives in the range of M_fs: at most one vector per surface unknown
        lam, vec = eigsh(K.tocsc(), k=n + 1, M=M.tocsc(), sigma=sigma, which="LM",
                         ncv=min(max(2 * n + 3, 20), dofs.size - 1), v0=start,
                         OPinv=LinearOperator(K.shape, matvec=lu.solve, dtype=float))
    order_ = np.argsort(lam)
    lam, vec = lam[order_], vec[:, order_]
    if abs(lam[0]) > 1e-6 * lam[1]:
        log.warning("the lowest eigenvalue %.3g is not the expected zero mode", lam[0])
    lam, vec = lam[1:], vec[:, 1:]
    vec = vec / np.sqrt(np.einsum("ij,ij->j", vec, M @ vec))
    return ModalBasis(sec, mesh, basis, K, M, fs, dofs, lam, vec, dim, res, graded, nz)


def natural_modes(tank, depth: float, gravity: float = 9.81, n: int = 5, order: int = 2,
                  resolution: int | None = None, levels: int | None = None, layers: int | None = None,
                  dimension: int | None = None, couplings: dict | None = None) -> ModeSet:
    """The ``n`` lowest natural modes of ``tank`` at ``depth``.

    ``resolution``: base cells along the length (default 96 for a plain 2D rectangle,
    64 for a graded 2D section, 16 in 3D);
    ``levels``: grading refinements at baffle tips and chamfer corners; ``layers``:
    cells across the width (3D); ``dimension``: 2 (the section) or 3 (the box, default
    ``tank.dimension``); ``couplings``: ``{dof: pivot}`` for the excitation
    coefficients to compute (``surge``, ``sway``, ``roll``, ``pitch``).
    """
    start = time.perf_counter()
    fem = modal_basis(tank, depth, n, order=order, resolution=resolution, levels=levels, layers=layers,
                      dimension=dimension)
    sec, mesh, basis, K, M, dofs, lam, vec = (fem.section, fem.mesh, fem.basis, fem.K, fem.M, fem.dofs,
                                             fem.lam, fem.vec)
    dim, res, graded = fem.dimension, fem.resolution, fem.graded

    # free-surface sample points, nudged toward the centroid of an element they belong to,
    # so that the two copies on the faces of a surface-piercing baffle stay apart when mirrored
    locs = basis.doflocs[:, dofs].T
    ed = basis.element_dofs
    first = np.unique(ed.ravel(), return_index=True)
    owner = np.empty(basis.N, dtype=int)
    owner[first[0]] = first[1] % ed.shape[1]
    centroid = mesh.p[:, mesh.t].mean(axis=1).T
    rep = locs + 1e-3 * (centroid[owner[dofs]] - locs)
    Mss = M[dofs][:, dofs]
    surface = vec[dofs, :n].T
    mirror_x = _mirrored(surface, rep, 0, tank.length / 2)
    mirror_z = _mirrored(surface, rep, 2, tank.width / 2) if dim == 3 else None

    fields, norms = {}, {}
    for dof, pivot in (couplings or {}).items():
        if dof in ("surge", "sway"):
            comp = basis.doflocs[0 if dof == "surge" else 2]
        elif dof in ("roll", "pitch"):
            comp = _rotation_potential(basis, mesh, dof, pivot, K)
        else:
            continue
        ones = np.ones(len(comp))
        fields[dof] = comp
        centred = comp - float(ones @ (M @ comp)) / float(ones @ (M @ ones))
        norms[dof] = math.sqrt(max(float(centred @ (M @ centred)), 1e-300))

    closed = None
    if sec.rectangular:
        closed = closed_form_omegas(tank.length, depth, gravity, n, tank.width if dim == 3 else None)
    modes = []
    for k in range(n):
        v = vec[:, k]
        omega = math.sqrt(gravity * max(lam[k], 0.0))
        eta = v[dofs]
        srt = np.lexsort(rep.T[[2, 0]]) if dim == 3 else np.argsort(rep[:, 0])
        peak = eta[srt][np.argmax(np.abs(eta[srt]) > 0.5 * np.max(np.abs(eta)))]
        eta = eta / (np.max(np.abs(eta)) * np.sign(peak))
        odd = _parity(v[dofs], mirror_x[k], Mss)
        modes.append(Mode(
            n=k + 1, omega=omega, period=2 * math.pi / omega if omega > 0 else math.inf,
            symmetry=_label(odd), odd_fraction=odd,
            eta_x=locs[srt][:, [0, 2]] if dim == 3 else locs[srt, 0], eta=eta[srt],
            coupling={d: float(f @ (M @ v)) for d, f in fields.items()},
            closed_form_omega=closed[k][0] if closed else None,
            symmetry_across=_label(_parity(v[dofs], mirror_z[k], Mss)) if dim == 3 else None))
    h_all = np.linalg.norm(mesh.p[:, mesh.facets[0]] - mesh.p[:, mesh.facets[1]], axis=0)
    info = {"dimension": dim, "element": f"P{order} {'triangles' if dim == 2 else 'tetrahedra'}",
            "order": order, "resolution": res, "graded": graded,
            "singular_points": len(sec.singular_points(1e-9 * tank.length)),
            "n_elements": int(mesh.t.shape[1]), "n_vertices": int(mesh.p.shape[1]),
            "n_dofs": int(basis.N), "n_free_surface_dofs": int(dofs.size),
            "h_min": float(h_all.min()), "h_max": float(h_all.max()),
            "baffles_modelled": sorted({k for k, _ in sec.slits} | {k for k, _ in sec.blocks}), "baffles_above_liquid": list(sec.ignored),
            "chamfers_modelled": [c.index for c in sec.cuts], "rectangular": sec.rectangular}
    if dim == 3:
        info["layers"] = fem.layers
    elapsed = time.perf_counter() - start
    log.info("%d modes, %s, %d dofs in %.2f s", n, info["element"], basis.N, elapsed)
    return ModeSet(modes, info, elapsed, norms)


# --------------------------------------------------------------------------- cases
def excited_dofs(motion) -> set[str]:
    """The degrees of freedom a case's motion drives (``table``: its columns)."""
    if motion.kind in ("surge", "sway", "heave", "roll", "pitch"):
        return {motion.kind}
    if motion.kind == "combined":
        return {c.kind for c in motion.components}
    if motion.kind == "table":
        from slosh.motion import DOFS, read_motion_table  # noqa: PLC0415
        table = read_motion_table(motion.file)
        return {d for d in DOFS if d in table and np.any(table[d] != 0)}
    return set()


def case_modes(case, n: int = 5, **options) -> ModeSet:
    """Modes of a case's liquid, with ``excited`` set from its motion: a mode is
    excited when a driven dof's normalised coupling exceeds ``COUPLING_TOL``
    (roll: the surge-like gravity term or the Stokes-Joukowski term)."""
    if case.liquid.column is not None:
        raise CaseError("liquid.column", "dam break", "natural modes need a still-water level (fill_ratio or depth)")
    dofs = excited_dofs(case.motion) - {"heave"}
    need = {"surge": None} if dofs & {"surge", "roll"} else {}
    if dofs & {"sway", "pitch"}:
        need["sway"] = None
    for rot in dofs & {"roll", "pitch"}:
        need[rot] = case.pivot
    ms = natural_modes(case.tank, case.depth, case.liquid.gravity, n=n, couplings=need, **options)
    drives = {"surge": ("surge",), "roll": ("surge", "roll"), "sway": ("sway",), "pitch": ("sway", "pitch")}
    for m in ms.modes:
        m.excited = any(abs(m.coupling.get(c, 0.0)) > COUPLING_TOL * ms.field_norms.get(c, 1.0)
                        for d in dofs for c in drives[d])
    return ms


@functools.lru_cache(maxsize=128)
def first_period(tank, depth: float, gravity: float) -> float:
    """Period (s) of the first mode antisymmetric about the tank centre (for an
    asymmetric section: the first mode that is mostly antisymmetric), computed on the
    2D section with the default P2 mesh.  ``slosh.case`` resolves ``period_ratio``
    through this for baffled and chamfered tanks."""
    return natural_modes(tank, depth, gravity, n=4, dimension=2).first_antisymmetric().period
