"""Measurements on the particle state (method.md section 3).

- pressure probe: a point on a wall fixed in the tank frame; the kernel-weighted
  mean (weight function of the case, radius ``re_number_density l0``) of the
  pressures of fluid and wall particles around it;
- wave gauge: a vertical line at ``x`` (and ``z``) in the tank frame; the liquid
  column height, the liquid volume in a thin strip around the line divided by the
  strip's width (:class:`Gauges`).
"""
from __future__ import annotations

import numpy as np

from .particles import DUMMY


class Probes:
    def __init__(self, solver):
        case = solver.case
        self.solver = solver
        self.names = [p.name for p in case.probes]
        points = []
        for p in case.probes:
            pt = [p.x, p.y] + ([p.z if p.z is not None else case.tank.width / 2] if case.dimension == 3 else [])
            points.append(pt)
        self.points = np.array(points, dtype=float).reshape(-1, case.dimension)
        self.radius = solver.re_s
        self.active = np.flatnonzero(solver.kind != DUMMY)

    def __call__(self, t: float) -> np.ndarray:
        s = self.solver
        if not self.names:
            return np.zeros(0)
        centres = s.motion.to_inertial(self.points, t)
        pos = s.position[self.active]
        pressure = s.pressure[self.active]
        out = np.zeros(len(self.names))
        for k, c in enumerate(centres):
            # the particles within the radius in x first (a superset of those within it:
            # sqrt(dx^2 + dy^2) rounds to no less than |dx|), then their distances as
            # sqrt(sum of squared offsets), a coordinate at a time: the same particles,
            # distances and sums as over every particle, without NumPy's slow per-row
            # broadcast and reduction (measured 2026-12-24: about 1 ms a probe at 21,600
            # particles)
            rows = np.flatnonzero(np.abs(pos[:, 0] - c[0]) <= self.radius)
            d2 = (pos[rows, 0] - c[0]) ** 2
            for axis in range(1, pos.shape[1]):
                d2 += (pos[rows, axis] - c[axis]) ** 2
            d = np.sqrt(d2)
            near = d < self.radius
            w = s.weight(d[near], self.radius)
            total = w.sum()
            out[k] = float((w * pressure[rows[near]]).sum() / total) if total > 0 else 0.0
        return out


class Gauges:
    """Liquid column heights: the liquid volume near the gauge line divided by the width.

    Each fluid particle carries the volume ``l0^D`` and is counted with the tent weight
    ``max(0, 1 - |x - x_g| / l0)`` (times the same in ``z`` in 3D), whose integral is
    ``l0`` (``l0^2``): ``eta = sum(weights) l0``.  On the initial lattice this is the
    number of particles in the column under the gauge times ``l0``; between columns it
    interpolates, so the reading moves continuously with the particles.
    """

    def __init__(self, solver):
        case = solver.case
        self.solver = solver
        self.names = [g.name for g in case.gauges]
        self.l0 = solver.l0
        self.x = np.array([g.x for g in case.gauges], dtype=float)
        if case.dimension == 3:
            self.z = np.array([g.z if g.z is not None else case.tank.width / 2 for g in case.gauges])

    def __call__(self, t: float, fluid_tank: np.ndarray) -> np.ndarray:
        if not self.names:
            return np.zeros(0)
        out = np.zeros(len(self.names))
        l0 = self.l0
        for k, x in enumerate(self.x):
            w = np.maximum(0.0, 1.0 - np.abs(fluid_tank[:, 0] - x) / l0)
            if self.solver.dim == 3:
                w *= np.maximum(0.0, 1.0 - np.abs(fluid_tank[:, 2] - self.z[k]) / l0)
            out[k] = w.sum() * l0
        return out


def first_mode_amplitude(fluid_tank: np.ndarray, length: float, l0: float) -> float:
    """Amplitude of the first antisymmetric sloshing mode of a 2D tank of length ``L``,
    ``a1 = 2/L int eta cos(pi x / L) dx``, from all fluid particles (tank frame): each
    carries the area ``l0^2`` and ``int_0^L h cos(pi x / L) dx = 0`` for the still
    depth ``h``, so ``a1 = 2/L l0^2 sum_p cos(pi x_p / L)``.  Unlike wave gauges near
    the walls it does not see the higher modes or the contact-line particles."""
    return float(2 / length * l0**2 * np.cos(np.pi * fluid_tank[:, 0] / length).sum())


def interior_unloaded_share(solver) -> float:
    """The share of the interior (non-surface) fluid particles at ``P <= 0`` after a
    step (0 when every fluid particle is on the surface).  Inside a liquid under
    gravity only the free surface is at ``P = 0``; a pressure solve that leaves most of
    the interior there has lost the load (the dam-break physics test and the variant
    matrix count such steps)."""
    nf = solver.n_fluid
    interior = ~solver.surface[:nf]
    return float((solver.pressure[:nf][interior] <= 0).mean()) if interior.any() else 0.0
