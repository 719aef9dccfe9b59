"""``slosh run CASE --method mps``: the run loop, its outputs, checkpoints and failures.

Writes into the run directory (atomically): ``run.json`` (manifest),
``probes.csv``, ``gauges.csv``, ``frames.pvd`` + ``frames/*.vtu`` and
``checkpoint.npz``.  A checkpoint holds the whole solver state, the recorded
series and the output schedule; the neighbour list is rebuilt after every
checkpoint both in an uninterrupted run and after a resume, so a resumed run
reproduces the uninterrupted one exactly.  A numerical failure stops the run with
``status = "failed"`` and the error in the manifest, keeping what was recorded.
"""
from __future__ import annotations

import hashlib
import json
import logging
import resource
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from slosh.errors import NumericalFailure
from slosh.results import FORCES, GAUGES, MANIFEST, PROBES, force_columns, versions, write_json, write_table

from .measure import Gauges, Probes
from .output import write_frame, write_pvd
from .particles import DUMMY
from .step import MpsSolver

log = logging.getLogger(__name__)
CHECKPOINT = "checkpoint.npz"
# a run whose interior number density falls below this is logged as expanded (a ninth
# more volume for the same particles)
EXPANSION_WARNING = 0.9


def case_fingerprint(case) -> str:
    return hashlib.sha256(json.dumps(case.to_dict(), sort_keys=True, default=str).encode()).hexdigest()[:16]


class Recorder:
    """Sampled series and the output schedule (all part of a checkpoint)."""

    def __init__(self, case):
        self.case = case
        self.probe_rows: list[np.ndarray] = []
        self.gauge_rows: list[np.ndarray] = []
        self.frames: list[tuple[float, str]] = []
        # forces.csv: rows (t, force..., moment...), each the mean over the interval
        # between two samples, at its midpoint, from the impulses accumulated every step
        # (MpsRun.accumulate_impulse); "impulse" is the running total, "last" its value
        # and the time at the previous sample
        self.force_rows: list[np.ndarray] = []
        n = case.dimension + (1 if case.dimension == 2 else 3)
        self.impulse = np.zeros(n)
        self.last_impulse: np.ndarray | None = None
        self.last_sample_t: float | None = None
        self.next = {"sample": 0.0, "frame": 0.0, "checkpoint": case.run.checkpoint_interval or np.inf}
        self.dt = {"min": np.inf, "max": 0.0, "sum": 0.0}
        self.iterations = {"sum": 0, "max": 0}
        # the mean n*/n0 where the kernel is whole, each step (MpsSolver.interior_density)
        self.density = {"first": None, "min": None, "t_min": None, "last": None}

    def due(self, key: str, t: float) -> bool:
        return t >= self.next[key] - 1e-12

    def advance(self, key: str, interval: float, t: float) -> None:
        if interval <= 0:
            self.next[key] = t if key == "sample" else np.inf
            return
        while self.next[key] <= t + 1e-12:
            self.next[key] += interval

    def to_arrays(self) -> dict:
        return {"probe_rows": np.array(self.probe_rows), "gauge_rows": np.array(self.gauge_rows),
                "force_rows": np.array(self.force_rows), "impulse": self.impulse,
                "last_impulse": np.array([] if self.last_impulse is None else self.last_impulse),
                "last_sample_t": np.array([] if self.last_sample_t is None else [self.last_sample_t]),
                "frames": json.dumps(self.frames), "next": json.dumps(self.next), "dt": json.dumps(self.dt),
                "iterations": json.dumps(self.iterations), "density": json.dumps(self.density)}

    def from_arrays(self, data) -> None:
        self.probe_rows = [r for r in data["probe_rows"]]
        self.gauge_rows = [r for r in data["gauge_rows"]]
        if "impulse" in data:
            self.force_rows = [r for r in data["force_rows"]]
            self.impulse = np.array(data["impulse"], dtype=float)
            self.last_impulse = np.array(data["last_impulse"], dtype=float) if data["last_impulse"].size else None
            self.last_sample_t = float(data["last_sample_t"][0]) if data["last_sample_t"].size else None
        self.frames = [tuple(f) for f in json.loads(str(data["frames"]))]
        self.next = json.loads(str(data["next"]))
        self.dt = json.loads(str(data["dt"]))
        self.iterations = json.loads(str(data["iterations"]))
        if "density" in data:
            self.density = json.loads(str(data["density"]))

    def record_density(self, value: float, t: float) -> None:
        if not np.isfinite(value):
            return
        d = self.density
        if d["first"] is None:
            d["first"] = value
        if d["min"] is None or value < d["min"]:
            d["min"], d["t_min"] = value, t
        d["last"] = value


class MpsRun:
    def __init__(self, case, out: Path, progress=None, label: str | None = None):
        self.case, self.out, self.progress, self.label = case, Path(out), progress, label
        self.wall_start = time.perf_counter()
        setup0 = time.perf_counter()
        self.solver = MpsSolver(case)
        self.setup_s = time.perf_counter() - setup0
        self.probes = Probes(self.solver)
        self.gauges = Gauges(self.solver)
        self.rec = Recorder(case)
        self.output_s = 0.0
        self.status, self.error = "running", None
        # the mass of a fluid particle (2D: of the tank's width) and the liquid's mass
        s = self.solver
        self.particle_mass = s.rho * s.l0 ** s.dim * (case.tank.width if s.dim == 2 else 1.0)
        self.liquid_mass = self.particle_mass * s.n_fluid
        self._momenta = None

    # ------------------------------------------------------------------ forces
    def momenta(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The liquid's momentum ``P``, its angular momentum about the pivot where it is
        now ``L_p`` (2D: a 1-vector), the pivot's velocity ``v_p`` and the moment of the
        weight about the pivot ``M (c - r_p) x g``, ``c`` the centre of mass."""
        s = self.solver
        r, v = s.position[:s.n_fluid], s.velocity[:s.n_fluid]
        _, d, vp, _ = s.motion.frame(s.t)
        rp = s.motion.pivot + d
        m, n = self.particle_mass, max(s.n_fluid, 1)
        # column by column: sums and dot products of strided columns, where (N, D)
        # broadcasts loop per row (measured: 0.045 against 0.79 ms a step for 12,780 fluid
        # particles, spheric10-roof at 5 mm: 0.14 % of its 31.9 ms step)
        cols = [r[:, k] for k in range(s.dim)]
        vels = [v[:, k] for k in range(s.dim)]
        sv = np.array([float(c.sum()) for c in vels])
        P = m * sv
        c = np.array([float(col.sum()) / n for col in cols]) - rp    # centre of mass less the pivot

        def moment(a, b):      # sum over particles of r_a v_b - r_b v_a, about the pivot
            return float(np.dot(cols[a], vels[b]) - np.dot(cols[b], vels[a])) - (rp[a] * sv[b] - rp[b] * sv[a])
        g = s.gravity
        if s.dim == 2:
            L = np.array([m * moment(0, 1)])
            tg = np.array([self.liquid_mass * (c[0] * g[1] - c[1] * g[0])])
        else:
            L = m * np.array([moment(1, 2), moment(2, 0), moment(0, 1)])
            tg = self.liquid_mass * np.cross(c, g)
        return P, L, np.asarray(vp, dtype=float), tg

    def accumulate_impulse(self, before, dt: float) -> None:
        """Add a step's impulse of the liquid on the tank: the force is what the tank
        does not give the liquid of its change of momentum, ``-dP/dt + M g``, and the
        moment about the moving pivot ``-dL_p/dt - v_p x P + M (c - r_p) x g``
        (trapezoidal over the step for the last two), so that a sample interval's mean
        is exact for the force and second order for the moment."""
        after = self.momenta()
        (P0, L0, v0, g0), (P1, L1, v1, g1) = before, after
        force = -(P1 - P0) + self.liquid_mass * self.solver.gravity * dt

        def vxP(v, P):
            return np.array([v[0] * P[1] - v[1] * P[0]]) if self.solver.dim == 2 else np.cross(v, P)
        moment = -(L1 - L0) + 0.5 * dt * (g0 + g1 - vxP(v0, P0) - vxP(v1, P1))
        self.rec.impulse = self.rec.impulse + np.concatenate([force, moment])
        self._momenta = after

    # ------------------------------------------------------------------ outputs
    def sample(self) -> None:
        s, rec = self.solver, self.rec
        rec.probe_rows.append(np.concatenate([[s.t], self.probes(s.t)]))
        rec.gauge_rows.append(np.concatenate([[s.t], self.gauges(s.t, s.fluid_tank_frame())]))
        if rec.last_sample_t is not None and s.t > rec.last_sample_t:
            span = s.t - rec.last_sample_t
            rec.force_rows.append(np.concatenate([[0.5 * (s.t + rec.last_sample_t)],
                                                  (rec.impulse - rec.last_impulse) / span]))
        rec.last_sample_t, rec.last_impulse = s.t, rec.impulse.copy()

    def frame(self) -> None:
        s = self.solver
        frames_dir = self.out / "frames"
        frames_dir.mkdir(parents=True, exist_ok=True)
        name = f"frames/frame_{len(self.rec.frames):05d}.vtu"
        keep = s.kind != DUMMY
        write_frame(self.out / name, s.position[keep], {
            "pressure": s.pressure[keep], "velocity": s.velocity[keep], "kind": s.kind[keep].astype(np.int32),
            "free_surface": s.surface[keep].astype(np.int32), "id": s.ids[keep].astype(np.int32)})
        self.rec.frames.append((s.t, name))
        write_pvd(self.out / "frames.pvd", self.rec.frames)

    def write_series(self) -> None:
        for path, names, rows in ((PROBES, self.probes.names, self.rec.probe_rows),
                                  (GAUGES, self.gauges.names, self.rec.gauge_rows),
                                  (FORCES, force_columns(self.case.dimension), self.rec.force_rows)):
            data = np.array(rows).reshape(-1, 1 + len(names))
            write_table(self.out / path, data[:, 0], {n: data[:, k + 1] for k, n in enumerate(names)})

    def checkpoint(self) -> None:
        state = self.solver.state()
        arrays = {k: np.asarray(v) for k, v in state.items()}
        arrays.update(self.rec.to_arrays())
        arrays["fingerprint"] = np.array(case_fingerprint(self.case))
        tmp = self.out / f".{CHECKPOINT}.tmp.npz"
        np.savez(tmp, **arrays)
        tmp.replace(self.out / CHECKPOINT)
        self.solver.invalidate_caches()

    def restore(self) -> bool:
        path = self.out / CHECKPOINT
        if not path.exists():
            return False
        with np.load(path) as data:
            if str(data["fingerprint"]) != case_fingerprint(self.case):
                from slosh.errors import CaseError  # noqa: PLC0415
                raise CaseError("--resume", str(self.out), "the checkpoint there belongs to a different case or settings")
            self.solver.restore({k: data[k] for k in ("t", "step", "position", "velocity", "pressure", "guess", "surface",
                                                      "dt_last", "ids", "counters") if k in data})
            self.rec.from_arrays(data)
        log.info("resumed from t = %.4f s, step %d", self.solver.t, self.solver.step_count)
        return True

    def manifest(self) -> dict:
        s, rec = self.solver, self.rec
        steps = max(s.step_count, 1)
        wall = time.perf_counter() - self.wall_start
        phases = dict(s.timings)
        phases["output"] = self.output_s
        phases["setup"] = self.setup_s
        stepping = sum(v for k, v in phases.items() if k not in ("output", "setup"))
        counts = s.layout.counts
        return {
            "method": "mps", "label": self.label or "mps", "status": self.status, "error": self.error,
            "case": self.case.to_dict(), "case_fingerprint": case_fingerprint(self.case),
            "variants": {k: getattr(self.case.mps, k) for k in
                         ("scheme", "weight", "gradient", "free_surface", "ppe_source", "wall_pressure",
                          "pressure_equation", "gradient_correction", "shifting", "shifting_coefficient", "collision",
                          "clamp_negative_pressure", "compressibility", "gamma")},
            "resolution": {"spacing": s.l0, "particles": counts},
            "geometry_snapped": s.layout.snapped,
            "reference_values": {"n0": s.ref.n0, "n0_laplacian": s.ref.n0_laplacian, "lambda": s.ref.lam, "f0": s.ref.f0},
            "solver": {"pressure_solver": self.case.mps.pressure_solver, "tolerance": self.case.mps.solver_tolerance,
                       "iterations_mean": rec.iterations["sum"] / steps, "iterations_max": rec.iterations["max"],
                       "neighbour_search": f"scipy cKDTree.query_pairs, Verlet skin {self.case.mps.verlet_skin} l0 "
                                           "(widened up to 1.5 times that while lists serve two steps or fewer; "
                                           "none while lists at the widest serve one step)"
                                           + ("; the next step's search started in a thread at predicted positions "
                                              "(mps.neighbour_prefetch)" if self.case.mps.neighbour_prefetch else ""),
                       "preconditioner": (f"pyamg smoothed aggregation of the matrix without couplings below "
                                          f"{self.case.mps.preconditioner_drop} of the strongest, kept up to "
                                          f"{self.case.mps.preconditioner_reuse} steps"
                                          + ("; a reused one's finest level sweeps the current matrix "
                                             "(mps.preconditioner_refresh)" if self.case.mps.preconditioner_refresh else
                                             "; a reused one's finest smoother follows the rows that became known "
                                             "or unknown (mps.preconditioner_follow)"
                                             if self.case.mps.preconditioner_follow else ""))
                       if self.case.mps.pressure_solver in ("amg-cg", "amg-bicgstab") else None,
                       "neighbour_builds": s.neighbours.builds, "neighbour_builds_skinless": s.neighbours.skinless_builds,
                       # mps.neighbour_prefetch: searches started in a thread ahead, and
                       # the lists taken from them (counted in neighbour_builds too)
                       "neighbour_prefetches": s.neighbours.prefetches if self.case.mps.neighbour_prefetch else None,
                       "neighbour_prefetched": s.neighbours.prefetched if self.case.mps.neighbour_prefetch else None,
                       "preconditioner_builds": s.solver_rebuilds,
                       "preconditioner_refreshes": s.solver_refreshes,
                       "preconditioner_rows_followed": s.solver_followed,
                       "pocket_particles_set_to_zero": s.pocket_particles,
                       # first-order-consistent only: unknown rows that kept the standard model
                       "rows_kept_standard": getattr(s.pressure_equation, "standard_rows", None),
                       "wall_reflections": s.wall_reflections,
                       "isolated_steps": s.isolated_steps if self.case.mps.courant_isolated else None,
                       # mps.max_correction_displacement: steps taken again with half the step
                       "rejected_steps": s.rejected_steps if self.case.mps.max_correction_displacement > 0 else None,
                       "outside_retries": s.outside_retries if self.case.mps.max_correction_displacement > 0 else None,
                       "time_step": self._time_step_rule()},
            "steps": s.step_count, "simulated_time_s": s.t,
            "interior_number_density": dict(rec.density, definition=(
                "mean n*/n0 of the fluid particles with no free-surface particle within the small radius, each "
                "step: 1 on the initial lattice, below 1 where the liquid has expanded (its volume grows as "
                "1/value)")),
            "dt": {"min": rec.dt["min"] if s.step_count else None, "max": rec.dt["max"],
                   "mean": rec.dt["sum"] / steps},
            "wall_time_s": wall, "time_per_phase_s": phases,
            "particle_steps_per_s": counts["total"] * s.step_count / stepping if stepping > 0 else None,
            "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "blas": [{"api": p.get("internal_api"), "threads": p.get("num_threads")} for p in threadpool_info()],
            "heap_retains_freed_memory": s.heap_retained,
            "versions": versions(),
            "outputs": {"probes": PROBES, "gauges": GAUGES, "frames": "frames.pvd", "forces": FORCES,
                        "units": {"probes": "Pa (gauge)", "gauges": "m (liquid column height)",
                                  "forces": "N and N m, inertial axes, moment about the pivot"},
                        "force_method": (
                            "momentum balance of the liquid: each row is the mean over the interval between two "
                            "samples (at its midpoint) of -dP/dt + M g and of -dL_p/dt - v_p x P + M (c - r_p) x g, "
                            "from the momenta before and after every step: everything the walls, baffles and "
                            "obstacles do to the liquid (wall pressure, viscous drag, collisions, reflections), "
                            "and also the net of the fluid's internal pressure forces, which MPS gradient models "
                            "do not cancel exactly"),
                        "liquid_mass_kg": self.liquid_mass},
        }

    def _time_step_rule(self) -> str:
        m = self.case.mps
        if m.dt > 0:
            rule = "fixed"
        elif m.courant_advection:
            rule = f"adaptive, Courant {m.courant_advection} on the flow's speed, {m.courant} on sqrt(g h)"
        else:
            rule = f"adaptive, Courant {m.courant}"
        if m.courant_isolated and m.dt == 0:
            rule += "; particles with none within the Laplacian radius step from their distance to the nearest"
        if m.max_correction_displacement > 0:
            rule += (f"; a step in which a particle moves more than {m.max_correction_displacement:g} l0 beyond "
                     f"r + dt u (its accelerations' move: pressure, collisions, shifting) is taken again "
                     f"with half the step, up to {MpsSolver.STEP_RETRIES} times")
        return rule

    def save(self) -> None:
        t0 = time.perf_counter()
        self.write_series()
        write_json(self.out / MANIFEST, self.manifest())
        self.output_s += time.perf_counter() - t0

    # ------------------------------------------------------------------ loop
    def run(self, resume: bool = False, max_steps: int | None = None) -> dict:
        self.out.mkdir(parents=True, exist_ok=True)
        cfg = self.case.run
        if not (resume and self.restore()):
            (self.out / CHECKPOINT).unlink(missing_ok=True)
            self._outputs()
        s, rec = self.solver, self.rec
        self._momenta = self.momenta()
        try:
            while s.t < cfg.duration - 1e-12 and (max_steps is None or s.step_count < max_steps):
                t0 = s.t
                stats = s.step()
                self.accumulate_impulse(self._momenta, s.t - t0)
                rec.dt["min"] = min(rec.dt["min"], stats.dt)
                rec.dt["max"] = max(rec.dt["max"], stats.dt)
                rec.dt["sum"] += stats.dt
                rec.iterations["sum"] += stats.iterations
                rec.iterations["max"] = max(rec.iterations["max"], stats.iterations)
                rec.record_density(s.interior_density, s.t)
                self._outputs()
                if self.progress:
                    self.progress(s.t, s.step_count, f"PPE it {stats.iterations}")
        except NumericalFailure as exc:
            self.status, self.error = "failed", str(exc)
            self.save()
            log.error("MPS run stopped: %s (results so far kept in %s)", exc, self.out)
            raise
        self.status = "complete" if s.t >= cfg.duration - 1e-12 else "stopped"
        low = rec.density["min"]
        if low is not None and low < EXPANSION_WARNING:
            log.warning("the liquid expanded: the mean n*/n0 where the kernel is whole fell to %.3f at t = %.3f s "
                        "(1 on the initial lattice); its pressures and impacts are suspect", low, rec.density["t_min"])
        self.save()
        return self.manifest()

    def _outputs(self) -> None:
        t0 = time.perf_counter()
        s, rec, cfg = self.solver, self.rec, self.case.run
        if rec.due("sample", s.t):
            self.sample()
            rec.advance("sample", cfg.probe_interval, s.t)
        if cfg.frame_interval > 0 and rec.due("frame", s.t):
            self.frame()
            rec.advance("frame", cfg.frame_interval, s.t)
        if rec.due("checkpoint", s.t) and s.step_count > 0:
            self.output_s += time.perf_counter() - t0
            rec.advance("checkpoint", cfg.checkpoint_interval, s.t)
            self.save()
            self.checkpoint()
            return
        self.output_s += time.perf_counter() - t0


def run_case(case, out, resume: bool = False, progress=None, max_steps: int | None = None,
             label: str | None = None, **options) -> dict:
    """Run the MPS method on ``case`` and write its results into ``out``."""
    if options:
        log.debug("ignoring options not used by MPS: %s", sorted(options))
    with threadpool_limits(limits=1):
        return MpsRun(case, Path(out), progress, label).run(resume=resume, max_steps=max_steps)
