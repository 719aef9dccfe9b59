"""Measurements on the particle state (method.md section 3).

- pressure probe: a point on a wall fixed in the tank frame; the kernel-weighted
  mean (weight function of the case, radius ``re_number_density l0``) of the
  pressures of fluid and wall particles around it;
- wave gauge: a vertical line at ``x`` (and ``z``) in the tank frame; the liquid
  column height ``eta = N l0^D / A``, with ``N`` the fluid particles inside a strip
  of half-width ``l0`` around the line (``A`` its width in 2D, its area in 3D,
  clipped to the tank).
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
        out = np.zeros(len(self.names))
        for k, c in enumerate(centres):
            d = np.sqrt(((pos - c) ** 2).sum(axis=1))
            near = d < self.radius
            w = s.weight(d[near], self.radius)
            total = w.sum()
            out[k] = float((w * s.pressure[self.active][near]).sum() / total) if total > 0 else 0.0
        return out


class Gauges:
    def __init__(self, solver):
        case = solver.case
        self.solver = solver
        self.names = [g.name for g in case.gauges]
        l0 = solver.l0
        self.half = l0
        self.x = np.array([g.x for g in case.gauges], dtype=float)
        size = solver.layout.snapped
        widths = np.minimum(self.x + l0, size["length"]) - np.maximum(self.x - l0, 0.0)
        if case.dimension == 3:
            self.z = np.array([g.z if g.z is not None else case.tank.width / 2 for g in case.gauges])
            depth = np.minimum(self.z + l0, size["width"]) - np.maximum(self.z - l0, 0.0)
            widths = widths * depth
        self.area = widths
        self.volume = l0 ** case.dimension

    def __call__(self, t: float, fluid_tank: np.ndarray) -> np.ndarray:
        if not self.names:
            return np.zeros(0)
        out = np.zeros(len(self.names))
        for k, x in enumerate(self.x):
            inside = np.abs(fluid_tank[:, 0] - x) < self.half
            if self.solver.dim == 3:
                inside &= np.abs(fluid_tank[:, 2] - self.z[k]) < self.half
            out[k] = inside.sum() * self.volume / self.area[k]
        return out
