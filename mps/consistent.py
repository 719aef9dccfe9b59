"""Pressure equations, registry ``pressure_equation``.

- ``koshizuka-1996`` (the thesis's, every published MPS scheme's): the Laplacian model
  (2-15) over the pairs the wall model (``wall_pressure``) gives, a symmetric matrix
  (:meth:`mps.step.MpsSolver._pressure_standard`).
- ``first-order-consistent`` (this module): a pressure equation whose solution, in a
  tank at rest on the initial lattice, is the hydrostatic line ``rho g (top - y)``
  exactly, so that the projection returns ``u = 0`` to round-off and a still tank
  stays still.

Why the standard equation cannot: in a tank at rest ``u* = g dt`` and the pressure
gradient must give back ``rho g`` at every fluid particle.  The corrected gradient
(Khayyer & Gotoh 2011) does, for any pressure linear in space; but the linear
pressure does not solve the standard equation, for two reasons, measured on the
still tank at 5 mm (the ``stabilised`` scheme, first step): (1) the Laplacian model
sums ``w (P_j - P_i)`` over a kernel that the free surface truncates, and for a
linear field that sum is not zero in the four rows under the surface (the 4.01 l0
radius), so the solution there overshoots the line by up to 49 %, and the surface
row is thrown up at 1.04 g; (2) the walls enter through the velocity divergence of
the fluid against the resting wall, a discrete Neumann condition whose strength
does not match the Laplacian's (the pressure 5-10 % off the line), and the state
rings from step to step.  The standard schemes then reach rest only through the
density-error term and stay noisy: the still tank's fastest particle at 0.17-0.32
``sqrt(g h)`` within 1 s.

This equation changes four things, each to make the hydrostatic line its solution:

1. **Rigid pressures are the fluid's, extrapolated** (Adami, Hu & Adams 2012, eq.
   27), inside the equation: ``P_r = sum_f w_rf (P_f + rho (g - a_r).(r_r - r_f)) /
   sum_f w_rf`` for a rigid particle with fluid neighbours in the small radius, its
   parent wall particle's value continued the same way for a dummy without, an affine
   map of the fluid unknowns that is exact for hydrostatic fields.  Rigid particles
   with neither (dry walls) have no pressure: they are left out of the fluid's
   Laplacian, like air.
2. **The Laplacian is exact for linear fields** wherever the kernel is truncated:
   ``<lap P>_i = 2D/(lambda n0) sum_j w_ij (P_j - P_i - r_ij . <grad P>_i)`` with the
   corrected gradient ``<grad P>_i`` (the first-moment correction that the consistent
   SPH Laplacians use, cf. Schwaiger 2008 and Fatehi & Manzari 2011).  On a complete
   lattice ``sum_j w_ij r_ij = 0`` and it is the standard model; under the surface and
   by the walls it is not.  The matrix is not symmetric: ``amg-bicgstab`` or
   ``direct`` solve it.
3. **The walls in the velocity divergence move at** ``u_w + dt (g - a_w)``, the
   velocity the fluid at rest on them has after the prediction, so that the
   divergence measures the fluid's motion relative to the wall (the part of the
   projection's Neumann condition ``rho/dt (u* - u_w).n`` that the extrapolation in 1
   does not already hold: ``rho (g - a_w).n``) and is zero in a tank at rest.
4. **The density-error term acts on compression only where the free surface may cut
   the kernel**, ``n* > n0`` for a particle that is, or has within the small radius, a
   free-surface particle: below ``n0`` it would read the kernel's deficit in the rows
   under the free surface as an expansion and pull them down.  Elsewhere the kernel is
   whole and it acts both ways, with the coefficient ``gamma + max(0, |n*/n0 - 1| -
   EXPANSION_BAND)`` (at most ``MAX_GAMMA``): in the spirit of Khayyer & Gotoh's (2011)
   error-compensating source, whose coefficients grow with the error (not their
   formula); the dead band leaves the small errors of a tank at rest to ``gamma``.
   With compression only, nothing answered an expansion, and on spheric10-lateral-water
   at 10 mm the mean ``n*/n0`` of these particles fell to 0.86 by 2.2 s and 0.83 by
   4 s (``stabilised``: 0.997, 0.984); with this term 0.963 and 0.941, and the still
   tank 0.0132 against 0.0121 ``sqrt(g h)`` (a band of 0.02: 0.977 and 0.962, still
   tank 0.0161; no band: 0.985 and 0.970, still tank 0.031, above the test's 0.02;
   2026-12-22, one run each).  Its ``n*`` counts the rigid particles moved by
   ``dt^2 (g - a_w)``, as 3 moves their velocity.

The rigid particles' pressures enter the gradient as extrapolated (negative on a wall
above the surface, where the hydrostatic line continues); what the solver stores,
writes and probes is clamped at zero like the fluid's.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from . import operators as ops
from .pressure import solve


# a consistent row keeps at least this share of the standard model's diagonal, or it
# falls back to the standard row (see ConsistentEquation._laplacian_rows)
MIN_DIAGONAL_SHARE = 0.5
# the density-error term's dead band and largest coefficient where the kernel is whole
# (module, item 4)
EXPANSION_BAND = 0.05
MAX_GAMMA = 0.5


class StandardEquation:
    """``koshizuka-1996``: the Laplacian model over the wall model's pairs."""

    requires: dict = {}

    def __init__(self, solver):
        self.s = solver

    def __call__(self, pairs, small, dt):
        return self.s._pressure_standard(pairs, small, dt)


class ConsistentEquation:
    """``first-order-consistent``: see the module."""

    # the settings it needs (slosh.case refuses others with this list)
    requires = {"wall_pressure": ("adami-2012",), "pressure_solver": ("amg-bicgstab", "direct")}

    def __init__(self, solver):
        self.s = solver
        self.kept_standard = np.zeros(0, dtype=bool)
        self.standard_rows = 0   # rows that kept the standard model, summed over the run
        self._slots = None       # (the list's index array, _pattern's structure)

    def _relative_density(self, small, k, n_star, g_eff, dt):
        """``n*`` of the fluid with each rigid particle moved by ``dt^2 (g - a_w)``, the
        prediction's displacement of fluid at rest on it (as its velocity in the
        divergence): the density term then reads the fluid's compression against the
        wall, not the prediction's fall towards it (in a tank at rest the fall brings the
        bottom rows 1e-5 l0 nearer the wall at 5 mm, and gamma = 0.003 lifted the whole
        line by 0.24 % of rho g h)."""
        s = self.s
        nf = s.n_fluid
        moved = ops.rows(small.dx, k) + dt**2 * ops.rows(g_eff, small.j[k] - nf)
        w = s.weight(np.sqrt(ops.rowdot(moved, moved)), s.re_s)
        return n_star + np.bincount(small.i[k], w - small.w_small[k], minlength=s.size)

    def _density_term(self, relative):
        """The number density and the coefficient (per particle) of the density-error
        term (module, item 4): compression only, at ``gamma``, where a free-surface
        particle is within the small radius (or the particle is one); both ways
        elsewhere, at ``gamma + max(0, |n*/n0 - 1| - EXPANSION_BAND)``."""
        s = self.s
        near = s.near_surface   # _detect's, for this surface
        error = np.abs(relative / s.ref.n0 - 1)
        gamma = np.where(near, s.cfg.gamma,
                         np.minimum(s.cfg.gamma + np.maximum(error - EXPANSION_BAND, 0.0), MAX_GAMMA))
        return np.where(near, np.maximum(relative, s.ref.n0), relative), gamma

    def _pattern(self, pairs):
        """The CSR structure of the fluid rows over the Verlet list's pairs, built once
        per list: the slot of each list pair's entry in row ``i`` (``upper``), in a
        fluid ``j``'s row (``lower``, -1 for a rigid ``j``), and of each diagonal."""
        s = self.s
        # keyed like mps.walls' pattern: the list's index array, replaced at every rebuild
        if self._slots is not None and self._slots[0] is pairs.i:
            return self._slots[1]
        nf, size = s.n_fluid, s.size
        self._slots = None   # the old list's structure goes first
        i, j = pairs.i, pairs.j
        kf = np.flatnonzero(i < nf)
        fj = kf[j[kf] < nf]
        rows = np.concatenate([i[kf], j[fj], np.arange(nf)]).astype(np.int64)
        cols = np.concatenate([j[kf], i[fj], np.arange(nf)]).astype(np.int64)
        # no key repeats: the list's pairs are unique with i < j, so (i, j) lies above the
        # diagonal and (j, i) below it
        order = np.argsort(rows * size + cols, kind="stable")
        index_type = np.int32 if len(rows) < 2**31 - 1 else np.int64
        slot = np.empty(len(rows), dtype=index_type)
        slot[order] = np.arange(len(rows), dtype=index_type)
        upper = np.full(len(i), -1, dtype=index_type)
        upper[kf] = slot[:len(kf)]
        lower = np.full(len(i), -1, dtype=index_type)
        lower[fj] = slot[len(kf):len(kf) + len(fj)]
        indptr = np.zeros(nf + 1, dtype=index_type)
        np.cumsum(np.bincount(rows, minlength=nf), out=indptr[1:])
        pattern = {"upper": upper, "lower": lower, "diag": slot[len(kf) + len(fj):],
                   "indices": cols[order].astype(index_type), "indptr": indptr, "nnz": len(rows)}
        self._slots = (pairs.i, pattern)
        return pattern

    def _laplacian_rows(self, pairs, small, defined_all, first_moment: bool = True):
        """The fluid rows of the first-order-consistent Laplacian over all particles (of
        the standard model over the same pairs with ``first_moment = False``), summed
        into the list's CSR structure (:meth:`_pattern`), the first moments from the
        weights' matrix.  Measured on the 1.5 mm dam break (20 steps after 3, alternated
        twice with the former assembly from a list of (row, column, value) entries
        summed by ``scipy.sparse``, nothing else running) *(script)*: 57.4 and 59.1
        against 86.2 and 86.3 ms of assembly a step, 158.6 and 163.3 against 187.6 and
        191.2 ms a step; the pressures after 40 steps equal to 2e-9 of the largest."""
        s = self.s
        nf, size, dim = s.n_fluid, s.size, s.dim
        pattern = self._pattern(pairs)
        keep = np.flatnonzero((pairs.w_lap > 0) & (pairs.i < nf) & defined_all[pairs.i] & defined_all[pairs.j])
        j, w = pairs.j[keep], pairs.w_lap[keep]
        c = 2 * dim / (s.ref.lam * s.ref.n0_laplacian)
        # the standard model's off-diagonal entries in the fluid rows (the list's pairs have
        # i < j and i fluid; a fluid j's row gets the pair too) and its diagonal
        fluid_j = j < nf
        w_fluid = w[fluid_j]
        off = np.bincount(np.concatenate([pattern["upper"][keep], pattern["lower"][keep[fluid_j]]]),
                          np.concatenate([w, w_fluid]), minlength=pattern["nnz"])
        weights = sp.csr_matrix((off, pattern["indices"], pattern["indptr"]), shape=(nf, size))
        row_sum = np.asarray(weights.sum(axis=1)).ravel()
        data = c * off
        diag = -c * row_sum
        self.kept_standard = np.zeros(nf, dtype=bool)
        if first_moment:
            # first moments b_i = sum_j w_ij (r_j - r_i), from the weights' matrix (the
            # diagonal slots hold zero in it)
            b = weights @ s.position - ops.row_scaled(s.position[:nf], times=row_sum)
            # the consistency term r_ij . <grad P>_i summed with the weights, b_i . C_i G_i P,
            # with the corrected gradient (G P)_i = D/n0 sum_j (P_j - P_i) (r_j - r_i) w_ij /
            # r_ij^2 over the small radius (every rigid particle within it of a fluid particle
            # is wet, hence defined).  Per pair: b_i . C_i (r_j - r_i) D/n0 w / r^2 in row i,
            # the same with the roles swapped (and r_i - r_j) in a fluid j's row
            weight = np.einsum("na,nab->nb", b, ops.correction_matrix(small, s.ref.n0, size, nf))
            unit = ops.row_scaled(small.dx, times=small.w_small / small.r2 * (dim / s.ref.n0))
            si, sj = small.i, small.j
            fl = sj < nf
            t_i = ops.rowdot(ops.rows(weight, si), unit)
            t_j = -ops.rowdot(ops.rows(weight, sj[fl]), unit[fl])
            t_diag = -(np.bincount(si, t_i, minlength=nf) + np.bincount(sj[fl], t_j, minlength=nf))
            # a particle whose kernel is mostly one-sided (splash, thin sheets) can get a
            # first-moment term that outweighs its own coefficient: its row would lose the
            # sign of its diagonal (measured: the 2.5 mm free sloshing's hierarchy build
            # failing on a negative diagonal) and the system its stability.  Such rows keep
            # the standard model; on a still tank no unknown row does (tests)
            self.kept_standard = ~(diag - c * t_diag <= MIN_DIAGONAL_SHARE * diag)
            use = ~self.kept_standard
            data += np.bincount(np.concatenate([pattern["upper"][small.index], pattern["lower"][small.index[fl]]]),
                                np.concatenate([-c * t_i * use[si], -c * t_j * use[sj[fl]]]), minlength=pattern["nnz"])
            diag = diag - c * t_diag * use
        data[pattern["diag"]] = diag
        return sp.csr_matrix((data, pattern["indices"], pattern["indptr"]), shape=(nf, size))

    def __call__(self, pairs, small, dt):
        s = self.s
        nf, size = s.n_fluid, s.size
        t_new = s.t + dt
        t0 = time.perf_counter()
        n_star, computed, surface = s._detect(small)
        wet_pairs = s.walls.wet_pairs(small)
        E, e, defined, g_eff = s.walls.extrapolation(small, wet_pairs, t_new)
        div = None
        if s.need_div:
            velocity = s.velocity.copy()
            velocity[nf:] += dt * g_eff
            div = ops.divergence(small, velocity, s.ref.n0, size)
        relative, gamma = self._density_term(self._relative_density(small, wet_pairs, n_star, g_eff, dt))
        rhs = s.source(relative, div, s.rho, dt, s.ref.n0, gamma)
        t1 = time.perf_counter()
        s.timings["operators"] += t1 - t0
        defined_all = np.concatenate([np.ones(nf, dtype=bool), defined])
        lap = self._laplacian_rows(pairs, small, defined_all)
        # P = [I; E] P_f + [0; e]
        A = (lap @ sp.vstack([sp.identity(nf, format="csr"), E], format="csr")).tocsr()
        const = lap @ np.concatenate([np.zeros(nf), e])
        unknown = ~surface[:nf]
        pockets = self._pockets(small, unknown)
        if pockets.any():
            unknown &= ~pockets
            surface[:nf] |= pockets
            s.pocket_particles += int(pockets.sum())
        # (the surface rows' fallback does not matter: they are Dirichlet rows)
        self.kept_standard &= unknown
        self.standard_rows += int(self.kept_standard.sum())
        # one size for every step (all fluid rows; a known particle's row is the identity,
        # scaled like the others, with its column dropped), so that amg-bicgstab can
        # reuse its hierarchy; negated, so that the diagonal is positive as amg-cg's
        known_diag = np.where(unknown, 0.0, np.median(np.abs(A.diagonal()[unknown])) if unknown.any() else 1.0)
        entry_rows = np.repeat(np.arange(nf), np.diff(A.indptr))
        A.data *= np.where(unknown[A.indices] & unknown[entry_rows], -1.0, 0.0)
        del entry_rows
        matrix = (A + sp.diags_array(known_diag)).tocsr()
        matrix.eliminate_zeros()
        matrix.sort_indices()
        b = np.where(unknown, const - rhs[:nf], 0.0)
        t2 = time.perf_counter()
        s.timings["pressure_assembly"] += t2 - t1
        # which rows are unknowns: a reused amg hierarchy follows their changes
        matrix.unknown = unknown
        # the first guess: the last solution before the clamp (MpsSolver.guess)
        x, info = solve(s.linear_solver, matrix, b, np.where(unknown, s.guess[:nf], 0.0), s.cfg.solver_tolerance,
                        s.cfg.solver_max_iterations, s.t, s.step_count)
        fluid = np.where(unknown, x, 0.0)
        s._solution = np.concatenate([fluid, s.guess[nf:]])
        if s.cfg.clamp_negative_pressure:
            np.maximum(fluid, 0.0, out=fluid)
        pressure = np.concatenate([fluid, E @ fluid + e])
        s.timings["pressure_solve"] += time.perf_counter() - t2
        s.timings["pressure_setup"] += info.setup_s
        stored = np.maximum(pressure, 0.0) if s.cfg.clamp_negative_pressure else pressure
        return pressure, stored, surface, info, int(unknown.sum()), computed

    def _pockets(self, small, unknown):
        """Unknown fluid particles in components (of the small-radius fluid graph) with no
        surface particle among their neighbours: their block is singular (only pressure
        differences are defined there), so they are splash, ``P = 0``."""
        nf = self.s.n_fluid
        k = (small.j < nf)
        i, j = small.i[k], small.j[k]
        both = unknown[i] & unknown[j]
        graph = sp.csr_matrix((np.ones(int(both.sum())), (i[both], j[both])), shape=(nf, nf))
        _, labels = connected_components(graph, directed=False)
        touch = (unknown[i] & ~unknown[j]) | (~unknown[i] & unknown[j])
        anchored_particles = np.zeros(nf, dtype=bool)
        anchored_particles[np.where(unknown[i], i, j)[touch]] = True
        anchored = np.zeros(labels.max() + 1 if nf else 0, dtype=bool)
        anchored[labels[anchored_particles]] = True
        return unknown & ~anchored[labels]


PRESSURE_EQUATIONS = {
    "koshizuka-1996": StandardEquation,
    "first-order-consistent": ConsistentEquation,
}
