"""Reference values of the particle operators on a full, unbounded initial lattice.

``n0`` (number density) and ``lambda`` (Laplacian model, thesis 2-16) are computed
once per radius on a square (2D) or cubic (3D) lattice of spacing ``l0`` around a
particle at the origin, as Koshizuka & Oka (1996) prescribe, never on the real,
bounded fluid.  ``|F0|`` is the free-surface asymmetry of a particle on a flat
free surface (thesis 2-19).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def lattice_offsets(dimension: int, reach: float) -> np.ndarray:
    """Integer lattice offsets (in units of l0) within ``reach`` of the origin, origin excluded."""
    k = int(np.ceil(reach)) + 1
    axes = [np.arange(-k, k + 1)] * dimension
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dimension).astype(float)
    r = np.linalg.norm(grid, axis=1)
    return grid[(r > 0) & (r < reach)]


@dataclass(frozen=True)
class ReferenceValues:
    n0: float            # number density at the small radius (number density, gradient, divergence)
    n0_laplacian: float  # number density at the Laplacian radius
    lam: float           # lambda of the Laplacian model, in m^2
    f0: float            # |F| of a particle on a flat free surface (dimensionless)
    count0: int = 0      # number of neighbours within the small radius


def reference_values(weight, dimension: int, spacing: float, re_small: float, re_laplacian: float) -> ReferenceValues:
    """``n0``, ``n0_laplacian``, ``lambda`` and ``|F0|`` for radii given in spacings."""
    off_s = lattice_offsets(dimension, re_small) * spacing
    off_l = lattice_offsets(dimension, re_laplacian) * spacing
    r_s = np.linalg.norm(off_s, axis=1)
    r_l = np.linalg.norm(off_l, axis=1)
    w_s = weight(r_s, re_small * spacing)
    w_l = weight(r_l, re_laplacian * spacing)
    n0 = float(w_s.sum())
    n0_lap = float(w_l.sum())
    lam = float((w_l * r_l**2).sum() / w_l.sum())
    # flat free surface: neighbours with y <= 0 only (y is axis 1)
    below = off_s[:, 1] <= 0
    f = dimension / n0 * ((-off_s[below]) / r_s[below, None] * w_s[below, None]).sum(axis=0)
    return ReferenceValues(n0=n0, n0_laplacian=n0_lap, lam=lam, f0=float(np.linalg.norm(f)), count0=int(len(r_s)))
