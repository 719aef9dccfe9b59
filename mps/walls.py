"""Wall boundary conditions for the pressure, registry ``wall_pressure``.

- ``koshizuka-1996`` (the thesis's, MLParticle-SJTU's): wall particles are unknowns
  of the pressure equation like fluid particles (one-sided Laplacian), dummy
  particles take the pressure of their nearest wall particle.
- ``adami-2012`` (Adami, Hu & Adams 2012, J. Comput. Phys. 231, the standard of
  incompressible SPH): only fluid particles are unknowns; every wall and dummy
  particle gets the kernel-weighted fluid pressure extrapolated hydrostatically,
  ``P_w = sum_f w_wf [P_f + rho (g - a_w).(r_w - r_f)] / sum_f w_wf``, with
  ``a_w`` the wall's acceleration; a rigid particle without fluid neighbours takes
  its nearest wall particle's value continued hydrostatically (0 when dry).

Each class supplies the constant number density of rigid-rigid pairs, the pair
list of the pressure Laplacian with the unknown mask, and the rigid pressures
after the solve.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import operators as ops
from .neighbours import pair_lists, rigid_pairs
from .particles import DUMMY, FLUID, WALL
from .pressure import CsrPattern


class _Walls:
    # True when the Laplacian system's pairs are exactly the viscosity's (fluid and
    # wall particles, no dummies), so that the step can reuse its matrix
    shares_viscosity_pairs = False

    def __init__(self, solver):
        self.s = solver
        self._pattern = None
        pos = solver.layout.positions
        ri, rj = rigid_pairs(pos, solver.n_fluid, solver.re_l)
        pairs, small = pair_lists(ri, rj, pos, solver.weight, solver.re_s, solver.re_l)
        self.rigid_n = ops.number_density(small, solver.size)
        self.rigid_count = (np.bincount(small.i, minlength=solver.size)
                            + np.bincount(small.j, minlength=solver.size))[solver.n_fluid:]
        del small
        # the rigid pairs themselves are not kept (in 3D they are as large as the
        # fluid's): a subclass takes what its pressure equation needs of them
        self._keep_rigid_pairs(ri, rj, pairs.w_lap)

    def _keep_rigid_pairs(self, ri, rj, w_lap) -> None:
        pass

    def graph_pairs(self, small):
        """Pairs whose pressure-matrix entry is non-zero when both are unknowns, a
        subset of the matrix graph's edges for :func:`mps.pressure.unanchored`: the
        small-radius pairs (inside the Laplacian's radius too)."""
        return small.i, small.j

    def pattern(self, verlet_i, pi, pj) -> CsrPattern:
        """The CSR pattern of the Laplacian system, rebuilt when the neighbour list is
        (``verlet_i`` is the list's index array, replaced at every rebuild)."""
        if self._pattern is None or self._pattern.key is not verlet_i:
            self._pattern = None   # the old list's pattern (and its index arrays) go first
            self._pattern = CsrPattern(pi, pj, self.n_candidates)
            self._pattern.key = verlet_i
        return self._pattern


class PpeWalls(_Walls):
    """Wall particles in the pressure equation (Koshizuka & Oka 1996; thesis 2.2)."""

    shares_viscosity_pairs = True

    def __init__(self, solver):
        super().__init__(solver)
        self.n_candidates = solver.n_active

    def _keep_rigid_pairs(self, ri, rj, w_lap) -> None:
        # wall-wall pairs enter the one-sided Laplacian of the wall unknowns
        kind = self.s.kind
        both_wall = (kind[ri] == WALL) & (kind[rj] == WALL) & (w_lap > 0)
        # sorted by i, then j, as the neighbour list's pairs are: the wall rows follow the
        # fluid's, and the pressure matrix's half takes the pairs' values as they stand
        # (mps.pressure.CsrPattern)
        ri, rj, w_lap = ri[both_wall], rj[both_wall], w_lap[both_wall]
        swap = ri > rj
        ri, rj = np.where(swap, rj, ri), np.where(swap, ri, rj)
        order = np.lexsort((rj, ri))
        self.rigid_lap = (ri[order], rj[order], w_lap[order])

    def graph_pairs(self, small):
        """The small-radius pairs and the wall-wall pairs of the one-sided Laplacian
        (the wall rows' couplings among themselves are not in the neighbour list), as
        segments: no copy of the pair arrays."""
        ri, rj, _ = self.rigid_lap
        return (small.i, ri), (small.j, rj)

    def laplacian_system(self, pairs, surface):
        """Segments: the neighbour list's pairs without dummies (every candidate pair,
        w = 0 beyond the radius, so the pairs and the CSR pattern stay fixed while the
        list does) and the constant wall-wall pairs.  The list puts its pairs with
        dummies last (``NeighbourList(tail_from=n_active)``): the first segment is a
        view.  The copies this replaced (the index of the non-dummy pairs and both index
        arrays, 24 bytes a pair) held 55 MB on the 0.75 mm dam break; measured peak
        memory over 3 + 15 steps, alternated twice (under load 2): 565 and 516 MB before,
        463 and 463 MB after; thesis-surge 3D at 10 mm 1,857 and 1,876 MB before, 1,493
        and 1,492 after."""
        kind = self.s.kind
        unknown = (kind != DUMMY) & ~surface
        ri, rj, rw = self.rigid_lap
        if pairs.n_head is None:
            raise ValueError("PpeWalls needs the neighbour list's order (its pairs with dummies last: "
                             "NeighbourList(tail_from=n_active)), not a list in the plain order")
        h = pairs.n_head
        return (pairs.i[:h], ri), (pairs.j[:h], rj), (pairs.w_lap[:h], rw), unknown

    def rigid_pressure(self, pairs, pressure, t):
        s = self.s
        pressure[s.n_active:] = pressure[s.dummy_parent]


class ExtrapolatedWalls(_Walls):
    """Hydrostatically extrapolated wall pressure (Adami, Hu & Adams 2012)."""

    def __init__(self, solver):
        super().__init__(solver)
        s = solver
        parent = np.concatenate([np.arange(s.n_fluid, s.n_active), s.dummy_parent])
        self.parent = parent                         # per rigid particle (global index)
        self.offset_tank = s.rigid_tank - s.layout.positions[parent]   # r - r_parent, tank frame
        self.n_candidates = s.n_fluid

    def laplacian_system(self, pairs, surface):
        kind = self.s.kind
        unknown = (kind == FLUID) & ~surface
        lap = pairs.j < self.s.n_fluid
        return pairs.i[lap], pairs.j[lap], pairs.w_lap[lap], unknown

    def _effective_gravity(self, t: float, h: float = 1e-5) -> np.ndarray:
        """``g - a`` at every rigid particle (inertial frame), ``a`` by central differences."""
        s = self.s
        m = s.motion
        v_plus = m.velocity(m.to_inertial(s.rigid_tank, t + h), t + h)
        v_minus = m.velocity(m.to_inertial(s.rigid_tank, max(t - h, 0.0)), max(t - h, 0.0))
        acc = (v_plus - v_minus) / (t + h - max(t - h, 0.0))
        return s.gravity - acc

    def wet_pairs(self, pairs) -> np.ndarray:
        """The indices of the small-radius ``pairs`` of a fluid i and a rigid j (the
        list's pairs have i < j, so the fluid one is i)."""
        nf = self.s.n_fluid
        return np.flatnonzero((pairs.i < nf) & (pairs.j >= nf))

    def extrapolation(self, pairs, k, t):
        """The rigid pressures as an affine map of the fluid's, ``P_rigid = E P_fluid + e``
        (``E``: CSR, rigid rows and fluid columns), from the small-radius ``pairs`` ``k``
        of a fluid i and a rigid j at time ``t``; also which rigid particles have a
        pressure (fluid neighbours, or a parent wall particle with them: continued
        hydrostatically) and ``g - a`` at every rigid particle.  The others (dry) get 0.
        :meth:`rigid_pressure` applies it after the solve; the first-order-consistent
        equation (:mod:`mps.consistent`) puts it inside its matrix."""
        s = self.s
        nf, size = s.n_fluid, s.size
        g_eff = self._effective_gravity(t)
        fi, rj, w = pairs.i[k], pairs.j[k] - nf, pairs.w_small[k]
        # r_w - r_f = dx for the pair (fluid i, rigid j): dx = r_j - r_i (mps.neighbours.Pairs)
        head = s.rho * ops.rowdot(ops.rows(g_eff, rj), ops.rows(pairs.dx, k))
        den = np.bincount(rj, w, minlength=size - nf)
        wet = den > 0
        safe = np.where(wet, den, 1.0)
        E = sp.csr_matrix((w / safe[rj], (rj, fi)), shape=(size - nf, nf))
        e = np.bincount(rj, w * head, minlength=size - nf) / safe
        parent = self.parent - nf
        borrow = np.flatnonzero(~wet & wet[parent])
        if len(borrow):
            R = s.motion.rotation(t)
            offset = self.offset_tank[borrow] @ R.T
            e[borrow] = e[parent[borrow]] + s.rho * ops.rowdot(g_eff[borrow], offset)
            pick = np.arange(size - nf)
            pick[borrow] = parent[borrow]
            E = E[pick]
        # the rows of the others are empty (no fluid neighbour, their own row picked)
        defined = wet.copy()
        defined[borrow] = True
        e[~defined] = 0.0
        return E, e, defined, g_eff

    def rigid_pressure(self, pairs, pressure, t):
        nf = self.s.n_fluid
        E, e, _, _ = self.extrapolation(pairs, self.wet_pairs(pairs), t)
        pressure[nf:] = E @ pressure[:nf] + e


WALL_PRESSURE = {
    "koshizuka-1996": PpeWalls,
    "adami-2012": ExtrapolatedWalls,
}
