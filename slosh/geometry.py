"""Tank geometry in the tank frame, shared by every method.

Baffles are thin plates; :func:`baffle_rectangle` gives the plate as an
axis-aligned rectangle ``(x0, x1, y0, y1)`` of its nominal thickness (zero for an
ideal thin plate).  Obstacles are solid boxes (:meth:`slosh.case.Obstacle.bounds`).
"""
from __future__ import annotations

import numpy as np

from .case import Baffle, Tank


def baffle_rectangle(baffle: Baffle, tank: Tank) -> tuple[float, float, float, float]:
    """The plate's extent ``(x0, x1, y0, y1)`` in the tank's x-y section."""
    half = baffle.thickness / 2
    if baffle.orientation == "bottom":
        return baffle.position - half, baffle.position + half, 0.0, baffle.size
    if baffle.orientation == "roof":
        return baffle.position - half, baffle.position + half, tank.height - baffle.size, tank.height
    return baffle.start, baffle.start + baffle.size, baffle.position - half, baffle.position + half


def _distance_to_rectangle(x: float, y: float, rect) -> float:
    x0, x1, y0, y1 = rect
    dx = max(x0 - x, 0.0, x - x1)
    dy = max(y0 - y, 0.0, y - y1)
    return float(np.hypot(dx, dy))


def distance_to_walls(tank: Tank, point) -> float:
    """Distance from a point (tank frame) to the nearest wall or baffle surface.

    Points outside the tank get their distance to the tank box (so a probe just
    outside a wall is "on" it within the tolerance the caller chooses).
    """
    x, y = float(point[0]), float(point[1])
    inside = 0 <= x <= tank.length and 0 <= y <= tank.height
    if inside:
        d = min(x, tank.length - x, y, tank.height - y)
    else:
        d = _distance_to_rectangle(x, y, (0.0, tank.length, 0.0, tank.height))
    if len(point) == 3 and tank.dimension == 3:
        z = float(point[2])
        d = min(d, z, tank.width - z) if 0 <= z <= tank.width else max(d, -z, z - tank.width)
    for b in tank.baffles:
        d = min(d, _distance_to_rectangle(x, y, baffle_rectangle(b, tank)))
    for o in tank.obstacles:
        bounds = o.bounds(tank)
        coords = [float(c) for c in point[:len(bounds)]]
        if len(coords) < len(bounds):      # a 2D point in a 3D tank: at mid-width
            coords.append(tank.width / 2)
        pairs = list(zip(coords, bounds))
        if all(lo <= c <= hi for c, (lo, hi) in pairs):     # inside the box: to its nearest face
            d = min(d, min(min(c - lo, hi - c) for c, (lo, hi) in pairs))
        else:
            d = min(d, float(np.sqrt(sum(max(lo - c, 0.0, c - hi) ** 2 for c, (lo, hi) in pairs))))
    return d


def wall_normal(tank: Tank, point) -> np.ndarray:
    """Unit inward normal of the tank wall nearest to ``point`` (tank frame, 2D section)."""
    x, y = float(point[0]), float(point[1])
    candidates = {(1.0, 0.0): x, (-1.0, 0.0): tank.length - x, (0.0, 1.0): y, (0.0, -1.0): tank.height - y}
    normal = min(candidates, key=candidates.get)
    return np.array(normal)
