"""Free-surface detection, registry ``free_surface`` (thesis 2.2.5).

Each detector returns a boolean mask over fluid and wall particles.  Common to
all: wall particles are judged by number density alone (their kernel is always
one-sided, so the asymmetry test does not apply to them), and a fluid particle is
an isolated splash, hence a surface particle, when ``n* < 0.5 n0`` or when its
number density counting fluid neighbours only is below ``0.3 n0``: a droplet of a
few particles pressed against a wall gains number density from the wall particles
and would otherwise get a large pressure and be shot off the wall.  (A fluid
particle in a right-angled corner of the bulk keeps about ``0.43 n0`` of fluid
neighbours, so 0.3 leaves corners alone.)  This keeps the pressure matrix
non-singular.  (The same test cannot tell a wall particle touched by one splash
particle, 0.16 n0 of fluid, from one in a corner of the bulk, 0.08 n0: walls are
judged by their total number density, and after the fluid is classified by
:func:`splash_only_walls`.)
"""
from __future__ import annotations

import numpy as np

from .operators import row_norm

from .particles import WALL

ISOLATED_RATIO = 0.5
ISOLATED_FLUID_RATIO = 0.3


def _common(n, n_fluid, is_wall, params, ref):
    isolated = (n < ISOLATED_RATIO * ref.n0) | (~is_wall & (n_fluid < ISOLATED_FLUID_RATIO * ref.n0))
    wall_surface = is_wall & (n < params.beta * ref.n0)
    return isolated | wall_surface


def number_density(n, n_fluid, asym, count, is_wall, params, ref) -> np.ndarray:
    """Surface if ``n*_i < beta n0`` (2-17); ``beta`` default 0.97."""
    return (n < params.beta * ref.n0) | _common(n, n_fluid, is_wall, params, ref)


def asymmetry(n, n_fluid, asym, count, is_wall, params, ref) -> np.ndarray:
    """Surface if ``|F_i| > alpha``, ``alpha = alpha_ratio |F0|`` (2-18, 2-19)."""
    fluid_surface = ~is_wall & (row_norm(asym) > params.alpha_ratio * ref.f0)
    return fluid_surface | _common(n, n_fluid, is_wall, params, ref)


def combined(n, n_fluid, asym, count, is_wall, params, ref) -> np.ndarray:
    """Surface if ``n* < beta_low n0``; else if ``n* < beta n0`` and ``|F| > alpha``."""
    low = n < params.beta_low * ref.n0
    mid = (n < params.beta * ref.n0) & (row_norm(asym) > params.alpha_ratio * ref.f0)
    return ((low | mid) & ~is_wall) | _common(n, n_fluid, is_wall, params, ref)


def neighbour_count(n, n_fluid, asym, count, is_wall, params, ref) -> np.ndarray:
    """Surface if the particle has fewer than ``beta_count N0`` neighbours within the
    number-density radius (Tanaka & Masunaga 2010, J. Comput. Phys. 229; ``N0``
    counted on the lattice, 12 in 2D and 32 in 3D; ``beta_count`` default 0.85).
    Unlike the number density, the count does not grow when two particles are
    pressed together: a compressed particle in a thin sheet or splash, which the
    number density calls interior, stays a surface particle and does not take a
    large pressure among Dirichlet neighbours.  Fluid particles only; walls as in
    the other detectors."""
    return _few_neighbours(count, is_wall, params, ref) | _common(n, n_fluid, is_wall, params, ref)


def combined_count(n, n_fluid, asym, count, is_wall, params, ref) -> np.ndarray:
    """``combined`` or ``neighbour-count``: a surface particle by either test.

    With ``count_asymmetry`` > 0 the count test applies only where the kernel is
    one-sided, ``|F| > count_asymmetry |F0|`` (the suite's own restriction, not a
    published one): a thin sheet's compressed particle has its neighbours on one
    side, while a particle deep in the liquid with a neighbour or two too few (a
    disordered, slightly expanded neighbourhood) has a symmetric kernel.  Measured on
    the 1 m dam break at t = 0.3 s (stabilised, 2026-12-22): of the 18 particles the
    count test alone called free surface, the 14 within 2 l0 of a ``combined`` surface
    particle had |F| / |F0| 0.54 in the median, the 4 deeper ones 0.03-0.06 (interior
    particles: 0.064 at the 99th percentile).  Such a particle gets P = 0 under a
    column of liquid, and the hydrostatic pressure around it moves its neighbours by
    about C^2 l0 a step (C the Courant number on sqrt(g h)): with the count test
    everywhere that geometry diverges at Courant 0.3, without it it does not
    (docs/performance.md)."""
    few = _few_neighbours(count, is_wall, params, ref)
    if params.count_asymmetry > 0:
        k = np.flatnonzero(few)   # the asymmetry of the count test's candidates only
        few[k] = row_norm(asym[k]) > params.count_asymmetry * ref.f0
    return combined(n, n_fluid, asym, count, is_wall, params, ref) | few


def _few_neighbours(count, is_wall, params, ref) -> np.ndarray:
    return ~is_wall & (count < params.beta_count * ref.count0)


def splash_only_walls(pairs, surface, kind, n_fluid: int) -> np.ndarray:
    """Wall particles none of whose fluid neighbours (small-radius ``pairs``) is an
    interior particle of ``surface``: they are wetted by splash only, and as unknowns
    would take the impact of a lone droplet as a pressure spread over the wall
    (measured on spheric10-lateral-water at 10 mm: 5.7e5 Pa, the droplet shot off at
    14 m/s).  They are free-surface particles; the collision model stops the droplet."""
    wet = (pairs.i < n_fluid) & (kind[pairs.j] == WALL)
    wet_inner = np.bincount(pairs.j[wet], ~surface[pairs.i[wet]], minlength=kind.size) > 0
    return (kind == WALL) & ~wet_inner


def near_surface(pairs, surface) -> np.ndarray:
    """Particles that are, or have within the small radius (``pairs``), a free-surface
    particle: where the free surface may cut their kernel."""
    near = surface.copy()
    near[pairs.i[surface[pairs.j]]] = True
    near[pairs.j[surface[pairs.i]]] = True
    return near


FREE_SURFACE = {
    "number-density": number_density,
    "asymmetry": asymmetry,
    "combined": combined,
    "neighbour-count": neighbour_count,
    "combined-count": combined_count,
}
# Detectors that need the asymmetry vector F (the others skip computing it).
NEEDS_ASYMMETRY = {"asymmetry", "combined", "combined-count"}
# Detectors that need the neighbour count (the others get None).
NEEDS_COUNT = {"neighbour-count", "combined-count"}
