"""Free-surface detection, registry ``free_surface`` (thesis 2.2.5).

Each detector returns a boolean mask over fluid and wall particles.  Common to
all: wall particles are judged by number density alone (their kernel is always
one-sided, so the asymmetry test does not apply to them), and any particle with
``n* < 0.5 n0`` (an isolated splash) is a surface particle, so that the pressure
matrix is never singular.
"""
from __future__ import annotations

import numpy as np

ISOLATED_RATIO = 0.5


def _common(n, is_wall, params, ref):
    isolated = n < ISOLATED_RATIO * ref.n0
    wall_surface = is_wall & (n < params.beta * ref.n0)
    return isolated | wall_surface


def number_density(n, asym, is_wall, params, ref) -> np.ndarray:
    """Surface if ``n*_i < beta n0`` (2-17); ``beta`` default 0.97."""
    return (n < params.beta * ref.n0) | _common(n, is_wall, params, ref)


def asymmetry(n, asym, is_wall, params, ref) -> np.ndarray:
    """Surface if ``|F_i| > alpha``, ``alpha = alpha_ratio |F0|`` (2-18, 2-19)."""
    fluid_surface = ~is_wall & (np.linalg.norm(asym, axis=1) > params.alpha_ratio * ref.f0)
    return fluid_surface | _common(n, is_wall, params, ref)


def combined(n, asym, is_wall, params, ref) -> np.ndarray:
    """Surface if ``n* < beta_low n0``; else if ``n* < beta n0`` and ``|F| > alpha``."""
    low = n < params.beta_low * ref.n0
    mid = (n < params.beta * ref.n0) & (np.linalg.norm(asym, axis=1) > params.alpha_ratio * ref.f0)
    return ((low | mid) & ~is_wall) | _common(n, is_wall, params, ref)


FREE_SURFACE = {
    "number-density": number_density,
    "asymmetry": asymmetry,
    "combined": combined,
}
# Detectors that need the asymmetry vector F (the others skip computing it).
NEEDS_ASYMMETRY = {"asymmetry", "combined"}
