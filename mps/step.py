"""One semi-implicit MPS time step (thesis 2.2.6), assembled from the chosen variants.

1. ``u* = u^n + dt (nu <lap u^n> + g)``, ``r* = r^n + dt u*`` (fluid only); walls
   move rigidly to ``t^{n+1}``; optional collision model at ``r*``.
2. Neighbours and ``n*`` at ``r*``.
3. Free-surface detection; ``P = 0`` there.
4. Pressure Poisson equation for ``P^{n+1}`` (source term by name).
5. ``<grad P^{n+1}>`` at ``r*`` (gradient model by name).
6. ``u^{n+1} = u* - dt/rho <grad P>``, ``r^{n+1} = r* + dt (u^{n+1} - u*)``.

The Courant limit bounds what a step's velocity moves a particle, ``dt |u^n|``, not what
the step's accelerations add to it: the pressure correction's ``dt^2 |<grad P>| / rho``
above all, and the collisions, the shifting and the body forces.  In a semi-implicit
method the pressure's acceleration is known only after the solve, so the force
condition of explicit particle methods (``dt <= C sqrt(l0 / |a|)``) is checked after
the step: one in which a particle moves more than ``mps.max_correction_displacement``
spacings beyond ``r^n + dt u^n`` (1 by default; 0 turns the rule off) is taken again
from ``r^n, u^n`` with half the step, up to :attr:`MpsSolver.STEP_RETRIES` times
(:meth:`MpsSolver.step`).  At an impact that move can be several spacings: a particle
shot through a wall's particle layers, or past its neighbours.  A droplet that the
isolated rule lets cross more than a spacing a step (``mps.courant_isolated``) moves
with its velocity, and is not held back.

The weight, gradient, surface detector, source term and linear solver are looked
up once in the registries and bound into :class:`MpsSolver`; the loop itself has
no variant ``if``.
"""
from __future__ import annotations

import logging
import math
import time
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from slosh.errors import NumericalFailure
from slosh.motion import TankMotion

from . import operators as ops
from .lattice import reference_values
from .heap import retain_freed_memory
from .neighbours import NeighbourList, Pairs, largest_square, moved_pairs, pair_lists
from .particles import DUMMY, FLUID, WALL, build_layout, wall_speed_bound
from .pressure import MATRIX_OBSERVERS, NEEDS_DIVERGENCE, PRESSURE_SOLVERS, assemble_pattern, solve, unanchored
from .surface import NEEDS_ASYMMETRY, NEEDS_COUNT, near_surface, splash_only_walls
from .variants import REGISTRIES

log = logging.getLogger(__name__)


@contextmanager
def last_pressure_matrix():
    """Keep the last pressure matrix that solvers solve while the block runs (for
    benchmarks and tests), whichever pressure equation assembled it: yields a dict
    whose ``"matrix"`` is it."""
    kept = {}

    def keep(matrix):
        kept["matrix"] = matrix

    MATRIX_OBSERVERS.append(keep)
    try:
        yield kept
    finally:
        MATRIX_OBSERVERS.remove(keep)


@dataclass
class StepStats:
    dt: float
    iterations: int
    residual: float
    unknowns: int
    surface: int
    rebuilt: bool


class MpsSolver:
    """State and step of an MPS simulation of one case (inertial frame)."""

    def __init__(self, case):
        self.case = case
        # in 3D, freed pair-length temporaries stay in the heap (mps.heap, measured)
        self.heap_retained = retain_freed_memory(case.dimension)
        cfg = case.mps
        self.cfg = cfg
        self.l0 = cfg.spacing
        self.dim = case.dimension
        self.rho = case.liquid.density
        self.nu = case.liquid.viscosity
        self.gravity = np.zeros(self.dim)
        self.gravity[1] = -case.liquid.gravity
        self.weight = REGISTRIES["weight"][cfg.weight]
        self.gradient = REGISTRIES["gradient"][cfg.gradient]
        self.detect_surface = REGISTRIES["free_surface"][cfg.free_surface]
        self.source = REGISTRIES["ppe_source"][cfg.ppe_source]
        self.shift = REGISTRIES["shifting"][cfg.shifting]
        self.need_asym = cfg.free_surface in NEEDS_ASYMMETRY
        self.need_count = cfg.free_surface in NEEDS_COUNT
        self.need_div = cfg.ppe_source in NEEDS_DIVERGENCE
        self.re_s = cfg.re_number_density * self.l0
        self.re_l = cfg.re_laplacian * self.l0
        self.ref = reference_values(self.weight, self.dim, self.l0, cfg.re_number_density, cfg.re_laplacian)
        self.layout = build_layout(case)
        self.kind = self.layout.kind
        self.n_fluid = int((self.kind == FLUID).sum())
        self.n_active = int((self.kind != DUMMY).sum())   # fluid + wall, the PPE candidates
        self.size = self.kind.size
        self.motion = TankMotion(case)
        self.rigid_tank = self.layout.positions[self.n_fluid:].copy()
        self.dummy_parent = self.layout.dummy_parent
        self.walls = REGISTRIES["wall_pressure"][cfg.wall_pressure](self)
        self.linear_solver = PRESSURE_SOLVERS[cfg.pressure_solver].from_config(cfg)
        self.pressure_equation = REGISTRIES["pressure_equation"][cfg.pressure_equation](self)
        # no particle in a tank of height H can physically move faster than free fall from
        # the roof plus the wall speed; 20 times that is divergence, not an impact
        # constant for a case (a motion table's bound is read from its spline): found once
        self.wall_speed = wall_speed_bound(case, self.motion)
        self.speed_limit = 20 * (math.sqrt(2 * case.liquid.gravity * case.tank.height) + self.wall_speed)
        self.pocket_particles = 0
        self.wall_reflections = 0
        self.isolated_steps = 0   # steps that mps.courant_isolated lengthened
        self.rejected_steps = 0   # steps taken again with half the step (mps.max_correction_displacement)
        self.outside_retries = 0  # of those, the ones taken again only for particles out through a wall
        self.near_surface = np.zeros(0, dtype=bool)
        self.interior_density = math.nan
        # the tank frame's boxes (snapped): the fluid's and the solids'
        size = self.layout.snapped
        self.extent = np.array([size["length"], size["height"]] + ([size["width"]] if self.dim == 3 else []))
        # solid boxes inside the tank as (low, high) per axis: baffles span the width (3D)
        width = [[0.0, self.extent[2]]] if self.dim == 3 else []
        self.solid_boxes = ([np.array([b["x"], b["y"]] + width).T for b in size.get("baffles", [])]
                            + [np.array([o[a] for a in "xyz"[:self.dim]]).T for o in size.get("obstacles", [])])
        self.neighbours = NeighbourList(self.n_fluid, self.re_l, cfg.verlet_skin * self.l0, self.rigid_tank,
                                        tail_from=self.n_active, prefetch=cfg.neighbour_prefetch)
        self.timings = defaultdict(float)
        self.reset(0.0)

    @property
    def solver_rebuilds(self) -> int:
        """Preconditioner (multigrid hierarchy) builds so far, whichever pressure equation
        called the solver (the consistent equation solves through it too)."""
        return self.linear_solver.rebuilds

    @property
    def solver_followed(self) -> int | None:
        """Rows whose change of kind (known, unknown) a reused hierarchy's finest smoother
        followed so far (``mps.preconditioner_follow``; None where the solver has none)."""
        return getattr(self.linear_solver, "followed", None)

    @property
    def solver_refreshes(self) -> int | None:
        """Reused hierarchies whose finest level was refreshed so far
        (``mps.preconditioner_refresh``; None without it)."""
        return self.linear_solver.refreshes if self.cfg.preconditioner_refresh else None

    # ------------------------------------------------------------------ set-up
    def reset(self, t: float) -> None:
        """Initial state: fluid at rest with hydrostatic pressure as the first guess."""
        self.t = t
        self.step_count = 0
        # each particle's index in the initial layout: the fluid is re-sorted during a
        # run (:meth:`_reorder`), and frames carry this as the particle's id
        self.ids = np.arange(self.size)
        self.position = self.motion.to_inertial(self.layout.positions, t)
        self.velocity = np.zeros_like(self.position)
        self._move_walls(t)
        y = self.layout.positions[:, 1]
        fluid = self.kind == FLUID
        top = y[fluid].max(initial=0.0)
        # hydrostatic below the liquid's top, for the fluid and for the wall particles the
        # liquid touches (a fluid particle within the number-density radius); dummies and
        # dry walls 0, so that a released column's dry floor and far wall start unloaded
        # (their probes read 0 at t = 0, as after the first solve)
        wet = self.kind == WALL
        if wet.any() and fluid.any():
            gap, _ = cKDTree(self.layout.positions[fluid]).query(self.layout.positions[wet],
                                                                 distance_upper_bound=self.re_s)
            wet[np.flatnonzero(wet)] = np.isfinite(gap)
        self.pressure = np.where(fluid | wet, self.rho * self.case.liquid.gravity * np.maximum(top - y, 0), 0.0)
        # the pressure solve's first guess: its last solution before the clamp (the
        # hydrostatic pressure at the start)
        self.guess = self.pressure.copy()
        self._solution = None
        self.surface = np.zeros(self.size, dtype=bool)
        self.dt_last = 0.0
        self._last_pairs = None
        self._last_system = None
        if self.cfg.reorder_interval:
            self._reorder()   # the layout's own order is not the cells' order

    # event counters reported in run.json; a checkpoint carries them, so that a
    # resumed run reports the counts of the uninterrupted one
    COUNTERS = ("wall_reflections", "isolated_steps", "rejected_steps", "pocket_particles", "outside_retries")

    def state(self) -> dict:
        return {"t": self.t, "step": self.step_count, "position": self.position, "velocity": self.velocity,
                "pressure": self.pressure, "guess": self.guess, "surface": self.surface, "dt_last": self.dt_last,
                "ids": self.ids,
                "counters": np.array([getattr(self, k) for k in self.COUNTERS], dtype=np.int64)}

    def restore(self, state: dict) -> None:
        self.t = float(state["t"])
        self.step_count = int(state["step"])
        for key in ("position", "velocity", "pressure", "surface"):
            setattr(self, key, np.array(state[key]))
        # checkpoints written before the guess was kept: the pressure, the guess then
        self.guess = np.array(state["guess"] if "guess" in state else state["pressure"])
        self._solution = None
        # checkpoints written before the fluid was re-sorted hold no ids: the layout's order
        self.ids = np.array(state["ids"]) if "ids" in state else np.arange(self.size)
        self.dt_last = float(state["dt_last"])
        # checkpoints written before the counters were carried restart them from 0
        for key, value in zip(self.COUNTERS, state.get("counters", np.zeros(len(self.COUNTERS), dtype=np.int64))):
            setattr(self, key, int(value))
        self.invalidate_caches()

    def invalidate_caches(self) -> None:
        """Forget the neighbour list, the last pairs and the preconditioner (at
        checkpoints, so that a resumed run repeats the uninterrupted one exactly)."""
        self.neighbours.invalidate()
        self.linear_solver.invalidate()
        self._last_pairs = None
        self._last_system = None

    # ------------------------------------------------------------------ pieces
    def _move_walls(self, t: float) -> None:
        rigid = self.motion.to_inertial(self.rigid_tank, t)
        self.position[self.n_fluid:] = rigid
        self.velocity[self.n_fluid:] = self.motion.velocity(rigid, t)

    def fluid_tank_frame(self, t: float | None = None) -> np.ndarray:
        return self.motion.to_tank(self.position[:self.n_fluid], self.t if t is None else t)

    def time_step(self) -> float:
        """Courant-limited step ``min(C_a l0 / max(|u|, wall speed), C l0 / sqrt(g h))``,
        capped at dt_max and the viscous limit; ``C_a`` is ``mps.courant_advection``, or
        ``mps.courant`` when that is 0 (the default).  With ``mps.courant_isolated`` a
        particle with no other within the Laplacian radius counts with a speed scaled
        to its distance from the nearest (:meth:`_isolated_speed`)."""
        if self.cfg.dt > 0:
            return self.cfg.dt
        speed2 = ops.row_squares(self.velocity[:self.n_fluid])
        u = math.sqrt(float(speed2.max(initial=0)))
        advection = self.cfg.courant_advection or self.cfg.courant
        floor = self.cfg.courant * self.l0 / math.sqrt(self.case.liquid.gravity * self.case.depth)
        dt = min(advection * self.l0 / max(u, self.wall_speed, 1e-300), floor)
        if self.cfg.courant_isolated and u > self.wall_speed and dt < floor:
            # only where the flow's speed binds: the isolated particles' speeds, scaled
            isolated = self._isolated_speed(speed2, advection, advection * self.l0 / floor)
            longer = min(advection * self.l0 / max(isolated, self.wall_speed, 1e-300), floor)
            self.isolated_steps += longer > dt
            dt = longer
        viscous = 0.25 * self.l0**2 / self.nu / self.dim
        return min(dt, viscous, self.cfg.dt_max)

    ISOLATED_BLOCK = 64

    def _isolated_speed(self, speed2: np.ndarray, courant: float, binding: float) -> float:
        """The fluid's largest speed for the advective limit when particles far from any
        other take their step from their distance to it (``mps.courant_isolated``).

        The Courant limit keeps a particle from crossing more than ``C l0`` of its
        neighbourhood in a step.  A droplet with no particle within the Laplacian radius
        ``re_l`` interacts with nothing: it may move up to ``A = max(C l0, (g - re_s) / 2)``
        in a step, ``g`` its distance to the nearest particle (fluid, wall or dummy,
        at r^n), ``re_s`` the small (gradient) radius.  Two such particles closing on each
        other at ``A`` each, or one at ``A`` and a connected one at ``C l0 <= A``, then
        still stop outside each other's small radius, and the step after they are within
        ``re_l`` of each other, and so back under the plain limit.  A droplet counts
        with the speed ``u C l0 / A``.  Returns the largest of these over the particles
        faster than ``binding`` (slower ones cannot set the step), taken fastest first
        in blocks until the next particle is slower than the largest found; the
        particles' distances come from a k-d tree of all particles, built only when
        this rule is consulted.  ``speed2``: the fluid particles' squared speeds."""
        speed = np.sqrt(speed2)
        fast = np.flatnonzero(speed > binding)
        fast = fast[np.argsort(-speed[fast], kind="stable")]
        allowed = courant * self.l0
        if len(fast) and self._connected(int(fast[0])):
            # the fastest particle has a neighbour within re_l: it counts with its own
            # speed, which bounds every other particle's (the reach is at least the
            # allowed distance), so it is the result, computed as the loop below would
            # (speed * allowed / allowed, the same bits), and no tree is built
            return float(speed[fast[0]] * allowed / allowed)
        # the nearest distances are exact whatever the tree's shape; unbalanced and
        # uncompacted it builds faster (measured on 24,824 points, one process: 2.9
        # against 5.3 ms, best of 10), and it lives for this one query
        tree = cKDTree(self.position[:self.size], balanced_tree=False, compact_nodes=False)
        found = 0.0
        for a in range(0, len(fast), self.ISOLATED_BLOCK):
            block = fast[a:a + self.ISOLATED_BLOCK]
            if speed[block[0]] <= found:
                break
            gap = tree.query(self.position[block], k=2)[0][:, 1]
            reach = np.where(gap > self.re_l, np.maximum(allowed, 0.5 * (gap - self.re_s)), allowed)
            found = max(found, float((speed[block] * allowed / reach).max()))
        return found

    def _connected(self, k: int) -> bool:
        """Whether the list in use pairs fluid particle ``k`` with a particle now within
        the Laplacian radius (a little inside it: a distance that rounds near the radius
        is left to the k-d tree): then ``k`` is not isolated (:meth:`_isolated_speed`).
        False means only that the list shows no such pair (the list was searched at
        other positions); the caller then measures.  Measured 2026-12-24 over the
        developed dam break's second with the dam-break settings: the rule was consulted
        at 411 steps, and its k-d tree took 3.6 ms a consultation (a profile)."""
        nb = self.neighbours
        if nb.i is None or not len(nb.i):
            return False
        # the list's pairs with k: its own row (sorted by i) and the pairs (i, k) with i < k
        start, stop = np.searchsorted(nb.i[:nb.n_head], [k, k + 1])
        others = [nb.j[start:stop]]
        if nb.n_head < len(nb.i):   # the dummies' tail, sorted by i too
            a, b = np.searchsorted(nb.i[nb.n_head:], [k, k + 1]) + nb.n_head
            others.append(nb.j[a:b])
        others.append(nb.i[np.flatnonzero(nb.j == k)])
        others = np.concatenate(others).astype(np.intp)
        if not len(others):
            return False
        d = self.position[others] - self.position[k]
        return bool((ops.row_squares(d) < (self.re_l * (1 - 1e-9)) ** 2).any())

    def _pairs(self, t: float) -> tuple[Pairs, Pairs, bool]:
        """The Verlet list's pairs (Laplacian weights only), the small-radius subset with
        offsets and distances, and whether the list was rebuilt."""
        t0 = time.perf_counter()
        rebuilt = self.neighbours.update(self.fluid_tank_frame(t))
        pairs, small = pair_lists(self.neighbours.i, self.neighbours.j, self.position, self.weight, self.re_s,
                                  self.re_l, self.neighbours.n_head)
        self.timings["neighbours"] += time.perf_counter() - t0
        return pairs, small, rebuilt

    def _collisions(self, pairs: Pairs, dt: float) -> np.ndarray:
        """Koshizuka et al. (1998) collision model: approaching pairs closer than
        ``collision_distance l0`` exchange normal momentum with restitution ``e``.

        Against wall and dummy particles the distance is ``wall_collision_distance l0``
        (0.75 by default): wall particles are l0 apart, so a particle aimed at the
        middle of a gap is never nearer than 0.5 l0 to either and, with 0.5, slips
        through the wall (measured on spheric10-lateral-water at 10 mm: splash left
        through the roof).  At 0.75 it is caught 0.56 l0 before the wall line, while a
        particle resting on a wall (l0 from it, 0.87 l0 when pressed) is not touched.
        ``pairs``: the small-radius pairs (both distances are at most l0, and the small
        radius is above l0: case validation).  Returns the fluid particles whose
        velocity (and position) changed."""
        none = np.zeros(0, dtype=np.intp)
        wide = max(self.cfg.wall_collision_distance, self.cfg.collision_distance) * self.l0
        k = np.flatnonzero(pairs.r < wide)
        if len(k) == 0:
            return none
        limit = np.where(pairs.j[k] >= self.n_fluid, self.cfg.wall_collision_distance, self.cfg.collision_distance)
        k = k[pairs.r[k] < limit * self.l0]
        if len(k) == 0:
            return none
        i, j = pairs.i[k], pairs.j[k]
        n = ops.rows(pairs.dx, k) / pairs.r[k, None]
        vn = ops.rowdot(ops.rows(self.velocity, j) - ops.rows(self.velocity, i), n)
        approaching = vn < 0
        if not approaching.any():
            return none
        i, j, n, vn = i[approaching], j[approaching], n[approaching], vn[approaching]
        rigid = j >= self.n_fluid
        factor = (1 + self.cfg.collision_restitution) * np.where(rigid, 1.0, 0.5)
        impulse = (factor * vn)[:, None] * n
        du = ops.scatter(i, impulse, self.size)
        du -= ops.scatter(j[~rigid], impulse[~rigid], self.size)
        du[self.n_fluid:] = 0.0
        self.velocity[:self.n_fluid] += du[:self.n_fluid]
        self.position[:self.n_fluid] += dt * du[:self.n_fluid]
        # every particle of an approaching pair (rigid ones keep their motion)
        touched = np.concatenate([i, j[~rigid]])
        return np.unique(touched[touched < self.n_fluid])

    def _detect(self, small: Pairs) -> tuple:
        """``n*``, the asymmetry vector (None when the detector does not need it) and the
        free-surface mask over all particles."""
        n_star = ops.number_density(small, self.size, self.walls.rigid_n)
        # the asymmetry vector is returned too: the shifting's surface normal reuses it
        computed = ops.asymmetry(small, self.ref.n0, self.size) if self.need_asym else None
        asym = computed if computed is not None else np.zeros((self.size, self.dim))
        active = slice(0, self.n_active)
        fluid_pairs = small.j < self.n_fluid
        n_fluid = ops.scatter(small.i[fluid_pairs], small.w_small[fluid_pairs], self.size) + \
            ops.scatter(small.j[fluid_pairs], small.w_small[fluid_pairs], self.size)
        count = None
        if self.need_count:   # small pairs all have w > 0: every pair is a neighbour
            count = np.bincount(small.i, minlength=self.size) + np.bincount(small.j, minlength=self.size)
            count[self.n_fluid:] += self.walls.rigid_count
            count = count[active]
        surface_active = self.detect_surface(n_star[active], n_fluid[active], asym[active], count,
                                             self.kind[active] == WALL, self.cfg, self.ref)
        surface = np.zeros(self.size, dtype=bool)
        surface[active] = surface_active
        surface |= splash_only_walls(small, surface, self.kind, self.n_fluid)
        # the liquid's volume, as the particles see it: the mean n*/n0 where the kernel is
        # whole (no free-surface particle within the small radius); 1 on the initial
        # lattice, below 1 where the liquid has expanded (the run's manifest keeps it)
        self.near_surface = near_surface(small, surface)
        inner = ~self.near_surface[:self.n_fluid]
        self.interior_density = float(n_star[:self.n_fluid][inner].mean() / self.ref.n0) if inner.any() else math.nan
        return n_star, computed, surface

    def _pressure_standard(self, pairs: Pairs, small: Pairs, dt: float) -> tuple:
        """The ``koshizuka-1996`` pressure equation (:mod:`mps.consistent`): returns the
        pressure for the gradient, the pressure to store (the same array), the surface
        mask, the solve's info, the number of unknowns and the asymmetry vector."""
        t0 = time.perf_counter()
        n_star, computed, surface = self._detect(small)
        div = ops.divergence(small, self.velocity, self.ref.n0, self.size) if self.need_div else None
        rhs = self.source(n_star, div, self.rho, dt, self.ref.n0, self.cfg.gamma)
        t1 = time.perf_counter()
        self.timings["operators"] += t1 - t0
        pi, pj, w, unknown = self.walls.laplacian_system(pairs, surface)
        coefficient = 2 * self.dim / (self.ref.lam * self.ref.n0_laplacian)
        diag_extra = self.rho * self.cfg.compressibility / dt**2
        n = self.walls.n_candidates
        pattern = self.walls.pattern(pairs.i, pi, pj)
        matrix = assemble_pattern(pattern, pi, pj, w, unknown, diag_extra, coefficient)
        if self.walls.shares_viscosity_pairs:
            self._last_system = (pattern, w)
        # the small pairs' sparser graph first (unanchored) only where it is sparser: at
        # re_laplacian = re_number_density the matrix's graph is those pairs' graph
        # (between two unknowns), and its components are found directly (measured
        # 2026-12-24 on a system of the developed 1 m dam break at 2.1 l0, script, one
        # process: 3.4-4.3 against 6.1-6.7 ms a call; the same pockets either way)
        near = self.walls.graph_pairs(small) if self.re_l > self.re_s else None
        pockets = unanchored(matrix, unknown[:n], near=near)
        if pockets.any():
            # a pocket of unknowns with no free-surface neighbour makes the system singular
            # (only pressure differences are defined there): it is treated as splash, P = 0
            unknown = unknown.copy()
            unknown[:n] &= ~pockets
            surface[:n] |= pockets
            self.pocket_particles += int(pockets.sum())
            matrix = assemble_pattern(pattern, pi, pj, w, unknown, diag_extra, coefficient)
        b = np.where(unknown[:n], -rhs[:n], 0.0)
        x0 = np.where(unknown[:n], self.guess[:n], 0.0)
        t2 = time.perf_counter()
        self.timings["pressure_assembly"] += t2 - t1
        pressure = np.zeros(self.size)
        x, info = solve(self.linear_solver, matrix, b, x0, self.cfg.solver_tolerance,
                        self.cfg.solver_max_iterations, self.t, self.step_count)
        pressure[:n] = np.where(unknown[:n], x, 0.0)
        self.timings["pressure_solve"] += time.perf_counter() - t2
        self.timings["pressure_setup"] += info.setup_s
        # the next solve starts from this solution, not from the clamped pressure, which
        # is a guess little better than zero where the solution went negative (2026-12-25,
        # spheric10-roof 2D at 5 mm, whose roll starts impulsively; 60 systems each: from
        # rest the clamped pressure left a residual of 0.99 of the right-hand side, the
        # solution 0.29, zero 1; 13.97, 13.00 and 14.52 CG iterations; at t = 0.3 s 0.88,
        # 0.43 and 1; 13.52, 13.43 and 13.50)
        self._solution = pressure.copy()
        if self.cfg.clamp_negative_pressure:
            np.maximum(pressure, 0.0, out=pressure)
        t3 = time.perf_counter()
        self.walls.rigid_pressure(small, pressure, self.t + dt)
        if self.cfg.clamp_negative_pressure:
            np.maximum(pressure, 0.0, out=pressure)
        self.timings["motion_walls"] += time.perf_counter() - t3
        return pressure, pressure, surface, info, int(np.count_nonzero(unknown)), computed

    # ------------------------------------------------------------------ the step
    STEP_RETRIES = 3   # halvings of a step before it is taken as it comes (mps.max_correction_displacement)

    def step(self) -> StepStats:
        dt = self.time_step()
        nf = self.n_fluid
        # viscosity at r^n with the pair list of the previous step (positions differ from
        # r^n only by the pressure correction dt^2/rho grad P), or a fresh one at the start
        t0 = time.perf_counter()
        if self._last_system is not None:
            lap_u = self._viscous_laplacian(*self._last_system)
            # the pattern may be rebuilt below: hold no second one while it is
            self._last_system = None
        else:
            pairs = self._last_pairs
            if pairs is None:
                pairs, _, _ = self._pairs(self.t)
                t0 = time.perf_counter()
            lap_mask = self.kind[pairs.j] != DUMMY
            lap_u = ops.laplacian(pairs, self.velocity, self.ref.n0_laplacian, self.ref.lam, self.size,
                                  lap_mask, self.dim)[:nf]
            # the step makes its own pairs at r*: hold no second set while it does
            del pairs, lap_mask
            self._last_pairs = None
        self.timings["operators"] += time.perf_counter() - t0
        limit = self.cfg.max_correction_displacement * self.l0
        start = (self.position[:nf].copy(), self.velocity[:nf].copy()) if limit > 0 else None
        tank = None
        for retry in range(self.STEP_RETRIES + 1):
            pressure, stored, surface, info, unknowns, rebuilt = self._advance(dt, lap_u)
            if start is None or retry == self.STEP_RETRIES:
                break
            beyond = math.sqrt(largest_square(self.position[:nf] - start[0] - dt * start[1]))
            tank = self.fluid_tank_frame(self.t + dt)
            outside = self._outside(tank)
            if beyond <= limit and outside is None:
                break
            # a particle moved more than the limit beyond r^n + dt u^n (the Courant limit
            # bounds only dt |u^n|, not the pressure correction's dt^2 |grad P| / rho), or
            # more than a spacing out through a wall (which _check would stop the run
            # for): the step is taken again from r^n, u^n with half the time step
            log.debug("t = %.6g s, step %d: %s in a step of %.4g ms; halving it", self.t, self.step_count + 1,
                      f"{int(outside.sum())} fluid particles more than a spacing outside the tank"
                      if outside is not None else
                      f"a particle moved {beyond / self.l0:.3g} l0 beyond r + dt u", dt * 1e3)
            self.position[:nf], self.velocity[:nf] = start
            self.rejected_steps += 1
            self.outside_retries += outside is not None and beyond <= limit   # the ones the run would have stopped for
            dt *= 0.5
            tank = None
        self.pressure, self.surface = stored, surface
        # the solve's own solution where the standard equation gave one, else the pressure
        self.guess = stored.copy() if self._solution is None else self._solution
        self._solution = None
        t_new = self.t + dt
        self.t, self.dt_last = t_new, dt
        self.step_count += 1
        tank = self._check(t_new, tank)
        if self.cfg.wall_reflection:
            self._reflect_off_walls(t_new, tank)
        if self.cfg.reorder_interval and self.step_count % self.cfg.reorder_interval == 0:
            t0 = time.perf_counter()
            self._reorder()
            self.timings["neighbours"] += time.perf_counter() - t0
        return StepStats(dt, info.iterations, info.residual, unknowns, int(surface.sum()), rebuilt)

    def _advance(self, dt: float, lap_u: np.ndarray) -> tuple:
        """Steps 1-6 of the module's step from r^n, u^n (in ``position``, ``velocity``)
        over ``dt``: leaves r^{n+1}, u^{n+1} there and the walls at t + dt, and returns
        the pressure for the gradient, the pressure to store, the surface mask, the
        solve's info, the number of unknowns and whether the list was rebuilt (the
        step commits the time, the pressure and the surface)."""
        nf = self.n_fluid
        t0 = time.perf_counter()
        # nu lap u + g, the (D,) gravity added a column at a time (ops.add_to_rows)
        accel = ops.add_to_rows(self.nu * lap_u, self.gravity)
        accel *= dt
        self.velocity[:nf] += accel
        del accel
        self.position[:nf] += dt * self.velocity[:nf]
        self.timings["operators"] += time.perf_counter() - t0
        t_new = self.t + dt
        t0 = time.perf_counter()
        self._move_walls(t_new)
        self.timings["motion_walls"] += time.perf_counter() - t0
        # beyond the small radius only the Laplacian weights are used: the full list
        # carries no offsets or distances (pair_lists)
        pairs, small, rebuilt = self._pairs(t_new)
        if self.cfg.collision:
            t0 = time.perf_counter()
            moved = self._collisions(small, dt)
            if len(moved):
                if self.neighbours.complete(self.fluid_tank_frame(t_new), moved):
                    # pairs brought within the radius that the list lacked: a new list
                    pairs, small = pair_lists(self.neighbours.i, self.neighbours.j, self.position, self.weight,
                                              self.re_s, self.re_l, self.neighbours.n_head)
                else:
                    pairs, small = moved_pairs(pairs, small, self.position, self.weight, self.re_s, self.re_l, moved)
            self.timings["operators"] += time.perf_counter() - t0
        if self.neighbours.prefetch_enabled:
            # the next step searches at its r* = r^{n+1} + dt' u*: predicted from this
            # step's r* and u* with this step's dt, without the pressure correction and
            # the viscosity (NeighbourList.prefetch; the search runs beside the solve)
            t0 = time.perf_counter()
            ahead = ops.add_to_rows(self.velocity[:nf].copy(), dt * self.gravity)   # u* + dt g
            ahead *= dt
            ahead += self.position[:nf]   # r* + dt (u* + dt g)
            self.neighbours.prefetch(self.motion.to_tank(ahead, t_new + dt))
            self.timings["neighbours"] += time.perf_counter() - t0
        pressure, stored, surface, info, unknowns, asymmetry = self.pressure_equation(pairs, small, dt)
        t0 = time.perf_counter()
        grad = self.gradient(small, pressure, self.ref.n0, self.size)[:nf]
        if self.cfg.gradient_correction:
            grad = np.einsum("nij,nj->ni", ops.correction_matrix(small, self.ref.n0, self.size, nf), grad)
        correction = -dt / self.rho * grad
        self.velocity[:nf] += correction
        self.position[:nf] += dt * correction
        shift = self.shift(small, surface, self.ref.n0, self.l0, self.cfg.shifting_coefficient, self.size, nf,
                           asymmetry=asymmetry)
        if shift is not None:
            self.position[:nf] += shift
        self.timings["operators"] += time.perf_counter() - t0
        if self._last_system is None:
            self._last_pairs = pairs
        return pressure, stored, surface, info, unknowns, rebuilt

    def _reorder(self) -> bool:
        """Sort the fluid particles by their cell (side ``l0``, tank frame, rows along x
        within planes), so that particles near in space stay near in memory.

        A mixing flow scrambles the layout's order, and every gather of the step (pairs,
        the pressure matrix, the multigrid hierarchy) then misses the caches: measured on
        the 0.75 mm dam break (85,000 particles, stabilised), 484 ms per step in cell
        order against 658 ms in a random order.  (The dam break itself keeps most
        neighbourhoods: after 0.5 s at 1.5 mm the median index distance of neighbour
        pairs was 389 unsorted against 383 sorted, and the steps equal within noise.)  Every
        ``mps.reorder_interval`` steps, at the end of a step, so that a resumed run sorts
        at the same steps; the neighbour list, the last step's Laplacian and the
        multigrid hierarchy refer to the old indices and are rebuilt.  Returns False
        (nothing changed) when the order already holds."""
        nf = self.n_fluid
        cell = np.floor(self.fluid_tank_frame() / self.l0).astype(np.int64)
        order = np.lexsort(cell.T)   # the last coordinate is the primary key
        if np.array_equal(order, np.arange(nf)):
            return False
        for array in (self.position, self.velocity, self.pressure, self.guess, self.surface, self.ids):
            array[:nf] = array[:nf][order]
        self.invalidate_caches()
        return True

    def _viscous_laplacian(self, pattern, w) -> np.ndarray:
        """``<lap u>`` of the fluid particles from the last Laplacian system's pairs and
        weights (the same pairs as the viscosity's: fluid and wall, no dummies)."""
        n = pattern.n
        # read only: it may share the pattern's index arrays
        weights = pattern.matrix(w, np.zeros(n), compactable=False)
        u = self.velocity[:n]
        row_sum = weights @ np.ones(n)
        lap = weights @ u - ops.row_scaled(u, times=row_sum)
        return 2 * self.dim / (self.ref.lam * self.ref.n0_laplacian) * lap[:self.n_fluid]

    def _reflect_off_walls(self, t: float, tank: np.ndarray | None = None) -> int:
        """Fluid particles behind a wall face (the tank's faces and those of the baffles and
        obstacles, in the tank frame) are mirrored back across it, and the normal component of their
        velocity relative to the wall, if it points into the wall, is reversed and scaled
        by the collision restitution.  Returns how many were (``wall_reflections`` counts
        them over the run, and ``run.json`` reports it).

        A safeguard, not a boundary model: the walls' pressure keeps the fluid off them,
        and the collision model stops what approaches a wall particle.  But a splash
        particle aimed at the gap between two wall particles (l0 apart) can be kicked
        through it: measured on spheric10-lateral-water at 11.5 mm (stabilised, re-sorted
        every 102 steps), a particle hit the left wall at 2.7 m/s level with the gap, was
        stopped at 0.07 l0 from the face by the collision model, then took 1.1e5 Pa in
        the next pressure solve (its number density counted the wall) and moved to
        0.26 l0 behind the face; between the wall layer and the first dummy layer, whose
        pressures are equal, no force pushed it back, and it crept outwards until the
        run stopped at t = 2.56 s ("left the tank").  Particles more than a spacing
        behind a face make the step be taken again with half the step (with
        ``mps.max_correction_displacement`` on), and stop the run when the last retry still has
        them (:meth:`_check` runs first).  ``tank``: the fluid
        positions in the tank frame at ``t``, if :meth:`_check` has them."""
        tank = self.fluid_tank_frame(t) if tank is None else tank
        behind = np.zeros(len(tank), dtype=bool)
        for d in range(tank.shape[1]):   # a column at a time (NumPy's .any(axis=1) is slow)
            behind |= (tank[:, d] < 0) | (tank[:, d] > self.extent[d])
        for low, high in self.solid_boxes:
            behind |= self._in_box(tank, low, high)
        rows = np.flatnonzero(behind)
        if len(rows) == 0:
            return 0
        R = self.motion.rotation(t)
        p = tank[rows]
        rel = (self.velocity[rows] - self.motion.velocity(self.position[rows], t)) @ R   # tank-frame components
        e = self.cfg.collision_restitution

        def mirror(mask, axis, face, outward):
            # outward: the direction (+1/-1) that points into the solid
            p[mask, axis] = 2 * face - p[mask, axis]
            into = mask & (outward * rel[:, axis] > 0)
            rel[into, axis] *= -e

        for axis in range(self.dim):
            mirror(p[:, axis] < 0, axis, 0.0, -1)
            mirror(p[:, axis] > self.extent[axis], axis, self.extent[axis], +1)
        for low, high in self.solid_boxes:
            inside = self._in_box(p, low, high)
            if not inside.any():
                continue
            # the nearest of the box's faces that are not on the tank's own walls (faces
            # low and high of each axis in turn)
            gaps = np.column_stack([g for axis in range(self.dim) for g in (p[:, axis] - low[axis], high[axis] - p[:, axis])])
            on_tank = np.array([v for axis in range(self.dim) for v in (low[axis] <= 0.0, high[axis] >= self.extent[axis])])
            gaps[:, on_tank] = np.inf
            nearest = np.argmin(gaps, axis=1)
            faces = [(axis, value, outward) for axis in range(self.dim)
                     for value, outward in ((low[axis], +1), (high[axis], -1))]
            for face, (axis, value, outward) in enumerate(faces):
                mirror(inside & (nearest == face), axis, value, outward)
        self.position[rows] = self.motion.to_inertial(p, t)
        self.velocity[rows] = self.motion.velocity(self.position[rows], t) + rel @ R.T
        self.wall_reflections += len(rows)
        return len(rows)

    @staticmethod
    def _in_box(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """Which ``points`` lie strictly inside the box ``[low, high]`` (tank frame)."""
        inside = np.ones(len(points), dtype=bool)
        for axis in range(len(low)):
            inside &= (points[:, axis] > low[axis]) & (points[:, axis] < high[axis])
        return inside

    OUTSIDE_MARGIN = 1.0   # in spacings: a fluid particle further out has left the tank

    def _outside(self, tank: np.ndarray) -> np.ndarray | None:
        """The mask of the fluid particles (tank-frame positions ``tank``) more than
        ``OUTSIDE_MARGIN`` spacings outside the tank, None when there are none: the
        coordinate-wise bounds first, the per-particle mask only when they are crossed."""
        margin = self.OUTSIDE_MARGIN * self.l0
        if not len(tank) or not any(tank[:, d].min() < -margin or tank[:, d].max() > self.extent[d] + margin
                                    for d in range(tank.shape[1])):
            return None
        return ((tank < -margin) | (tank > self.extent + margin)).any(axis=1)

    def _check(self, t: float, tank: np.ndarray | None = None) -> np.ndarray:
        """Stop on NaN/Inf or fluid particles that left the tank; returns the fluid
        positions in the tank frame (``tank``: those positions at ``t``, if the step has
        them)."""
        nf = self.n_fluid
        # whole-array tests first: the per-particle masks (reductions over rows of D
        # elements, slow in NumPy) only to name the failure
        if not (np.isfinite(self.position[:nf]).all() and np.isfinite(self.velocity[:nf]).all()):
            bad = ~np.isfinite(self.position[:nf]).all(axis=1) | ~np.isfinite(self.velocity[:nf]).all(axis=1)
            k = int(np.flatnonzero(bad)[0])
            raise NumericalFailure(f"NaN/Inf in {int(bad.sum())} fluid particles (first: particle {k})", t, self.step_count)
        if not np.isfinite(self.pressure).all():
            raise NumericalFailure("NaN/Inf in the pressure", t, self.step_count)
        speed2 = ops.row_squares(self.velocity[:nf])
        k = int(np.argmax(speed2))
        if speed2[k] > self.speed_limit**2:
            raise NumericalFailure(f"particle {k} at {np.round(self.position[k], 4).tolist()} m moves at "
                                   f"{math.sqrt(speed2[k]):.3g} m/s, above the physical bound {self.speed_limit:.3g} m/s "
                                   "(20 x (sqrt(2 g H) + wall speed)): the run diverges", t, self.step_count)
        tank = self.fluid_tank_frame(t) if tank is None else tank
        out = self._outside(tank)
        if out is not None:
            k = int(np.flatnonzero(out)[0])
            raise NumericalFailure(f"{int(out.sum())} fluid particles left the tank (first: particle {k} at "
                                   f"{np.round(tank[k], 4).tolist()} m in the tank frame)", t, self.step_count)
        return tank
