"""Particle shifting, registry ``shifting``.

The semi-implicit MPS step moves particles along streamlines only; on the start
lattice and in a still liquid the pressure-gradient errors let the square lattice
shear into clumps and voids, and that re-arrangement is the noise of a still tank
(measured here: inner speeds growing from 1e-4 to 2-4 % of ``sqrt(g h)`` within
0.3 s at 20 particles over the depth).  Shifting (Xu, Stansby & Laurence 2009;
Lind, Xu, Stansby & Rogers 2012, J. Comput. Phys. 231) moves every fluid particle
a little, each step, down the gradient of the particle concentration:

    dr_i = -A l0^2 <grad C>_i,   <grad C>_i = D/n0 sum_j (r_j - r_i)/|r_ij|^2 w_ij

(the MPS gradient, in Tanaka & Masunaga's symmetric form, of a unit concentration;
``A`` is ``mps.shifting_coefficient``, dimensionless, per step).  At the free
surface the concentration gradient is the missing half of the kernel, not
disorder: there only the component tangential to the surface is kept (Lind et al.
2012), the normal being the asymmetry vector ``F``
(:func:`mps.operators.asymmetry`).  Wall and dummy particles
count as neighbours, so a particle is pushed off a wall it is too close to.  A
shift is capped at ``0.2 l0`` per step.  Velocities are not re-interpolated
(first-order shifting; the shifts are a small fraction of ``l0``).

- ``none``: no shifting (the thesis's and MLParticle-SJTU's scheme).
- ``lind-2012``: as above.
"""
from __future__ import annotations

import numpy as np

from . import operators as ops

MAX_SHIFT = 0.2  # in spacings, per step


def shift_none(pairs, surface, n0, l0, coefficient, size, n_fluid, asymmetry=None):
    return None


def shift_lind_2012(pairs, surface, n0, l0, coefficient, size, n_fluid, asymmetry=None):
    """Shift vectors of the fluid particles (``(n_fluid, D)``).  ``asymmetry``: the
    vector ``F`` of every particle when the step has it already (surface detection)."""
    dim = pairs.dx.shape[1]
    e = ops._unit_over_r(pairs)
    grad_c = dim / n0 * (ops.scatter(pairs.i, e, size) - ops.scatter(pairs.j, e, size))[:n_fluid]
    shift = -coefficient * l0**2 * grad_c
    surf = surface[:n_fluid]
    if surf.any():
        # the outward normal is the asymmetry vector F (1/r weighted).  Not <grad C>
        # (1/r^2 weighted) itself: the shift is parallel to it, so projecting it out
        # left surface particles no shift at all (measured before 2026-12-14: three
        # surface particles at a wall clumped to 0.14 l0 in a still tank)
        f = (ops.asymmetry(pairs, n0, size) if asymmetry is None else asymmetry)[:n_fluid][surf]
        # row by row as ops.row_scaled does (the lengths as np.linalg.norm's: the same
        # sums in the same order), without NumPy's slow broadcast of (M, 1) factors
        normal = ops.row_scaled(f, over=np.maximum(ops.row_norm(f), 1e-30))
        s = shift[surf]
        shift[surf] = s - ops.row_scaled(normal, times=np.einsum("md,md->m", s, normal))
    length = ops.row_norm(shift)
    cap = MAX_SHIFT * l0
    long = np.flatnonzero(length > cap)
    if len(long):
        shift[long] = ops.row_scaled(shift[long], times=cap / np.maximum(length[long], 1e-30))
    return shift


SHIFTING = {
    "none": shift_none,
    "lind-2012": shift_lind_2012,
}
