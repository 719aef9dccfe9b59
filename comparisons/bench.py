"""``slosh bench``: speed of each method, measured, never asserted.

For every resolution the MPS benchmark runs in a fresh child process (so that the
peak resident memory is that resolution's own): a few warm-up steps, then a fixed
number of timed steps, or the steps to a given simulated time (``--simulate``).  It records particles by kind, steps, simulated time, wall
time, particle-steps per second, wall time per simulated second, time per phase,
pressure-solver iterations, peak memory, and the step cost in units of one sparse
matrix-vector product with the same pressure matrix timed in the same process (a
figure that moves little with the machine's load).  The exponent of cost per step
against particle count is fitted over the resolutions.  The VOF benchmark runs
OpenFOAM for a short simulated time per cell size.  Results go to ``bench.json``
and ``bench.md``.
"""
from __future__ import annotations

import json
import logging
import multiprocessing as mp
import resource
import time
from pathlib import Path

import numpy as np

from slosh.results import write_json, atomic_write_bytes

log = logging.getLogger(__name__)
DEFAULT_CASE = "spheric10-roof"


def _spmv_seconds(matrix, repeats: int = 30) -> float:
    x = np.random.default_rng(0).standard_normal(matrix.shape[0])
    matrix @ x
    t0 = time.perf_counter()
    for _ in range(repeats):
        matrix @ x
    return (time.perf_counter() - t0) / repeats


def _resident_mb() -> float:
    """The process's resident memory now (MB of 2^20 bytes), from /proc where it exists,
    else its peak so far."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _bench_mps_child(case_name: str, overrides: list[str], steps: int, warmup: int, queue,
                     until: float | None = None) -> None:
    """``until``: time steps until this simulated time (s from rest, warm-up included)
    instead of ``steps`` of them: the wall time per simulated second of a developed
    flow, whose steps are smaller and dearer than those from rest."""
    from threadpoolctl import threadpool_limits  # noqa: PLC0415
    import mps.step as step_module  # noqa: PLC0415
    from slosh.case import load_case  # noqa: PLC0415
    try:
        with threadpool_limits(limits=1):
            case = load_case(case_name, overrides)
            # what the process holds before the solver exists (the interpreter, NumPy,
            # SciPy and pyamg, the parsed case): the peak above it is the solver's own.
            # The libraries that the solver imports on first use are imported first.
            import pyamg  # noqa: F401, PLC0415
            import scipy.sparse.csgraph  # noqa: F401, PLC0415
            import scipy.spatial  # noqa: F401, PLC0415
            baseline = _resident_mb()
            solver = step_module.MpsSolver(case)
            for _ in range(warmup):
                solver.step()
            solver.timings.clear()
            iterations = []
            kernel0 = resource.getrusage(resource.RUSAGE_SELF).ru_stime
            t0 = time.perf_counter()
            sim0 = solver.t
            if until is None:
                for _ in range(steps):
                    iterations.append(solver.step().iterations)
            else:
                while solver.t < until:
                    iterations.append(solver.step().iterations)
            steps = len(iterations)
            wall = time.perf_counter() - t0
            t_end, builds = solver.t, solver.neighbours.builds
            rebuilds = solver.solver_rebuilds
            refreshes = solver.solver_refreshes
            followed = solver.solver_followed
            kernel = resource.getrusage(resource.RUSAGE_SELF).ru_stime - kernel0
            # the timed steps' own phases and counts, before the untimed step below adds its own
            timings, rejected = dict(solver.timings), solver.rejected_steps
            prefetched = solver.neighbours.prefetched if case.mps.neighbour_prefetch else None
            # the matrix for the product's price comes from one more, untimed, step: kept
            # through the timed ones, each step's matrix lived on while the next step
            # built its own, and that raised the peak (measured 2026-12-21 on the 0.75 mm
            # dam break: 278.8 against 255.8 MB resident, one script each)
            with step_module.last_pressure_matrix() as last:
                solver.step()
            spmv = _spmv_seconds(last["matrix"])
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        counts = solver.layout.counts
        per_step = wall / steps
        # the timed steps' simulated time (not the untimed step's after them)
        per_simulated_s = wall / max(t_end - sim0, 1e-300)
        # a scale-free figure: wall time per unit of sqrt(h / g) (h the depth or the
        # dam-break column height), comparable between tanks of other sizes
        reference_time = (case.depth / case.liquid.gravity) ** 0.5
        queue.put({
            "case": case_name, "overrides": overrides, "spacing": case.mps.spacing, "dimension": case.dimension,
            "particles": counts, "pressure_unknowns_max": int(last["matrix"].shape[0]),
            "matrix_nnz": int(last["matrix"].nnz), "steps": steps, "warmup_steps": warmup, "until_s": until,
            "neighbour_builds": builds, "solver_rebuilds": rebuilds,
            # mps.neighbour_prefetch: lists taken from a search started ahead (in builds)
            "neighbour_prefetched": prefetched,
            # mps.preconditioner_refresh: reused hierarchies whose finest level was refreshed
            "solver_refreshes": refreshes,
            # mps.preconditioner_follow: rows whose change of kind a reused hierarchy followed
            "solver_rows_followed": followed,
            # mps.max_correction_displacement: steps taken again with half the step (their
            # first attempts' time is in the wall time; steps counts the steps taken)
            "rejected_steps": rejected,
            "simulated_time_s": t_end - sim0, "end_time_s": t_end, "wall_time_s": wall, "wall_per_step_s": per_step,
            "particle_steps_per_s": counts["total"] * steps / wall,
            "wall_per_simulated_s": per_simulated_s,
            "reference_time_s": reference_time, "wall_per_reference_time_s": per_simulated_s * reference_time,
            "time_per_phase_s": {k: v / steps for k, v in timings.items()},
            "pressure_fraction": timings["pressure_solve"] / wall,
            # time in the kernel (page faults of fresh temporaries, mostly): mps.heap
            "kernel_fraction": kernel / wall, "heap_retains_freed_memory": solver.heap_retained,
            "ppe_iterations_mean": float(np.mean(iterations)), "ppe_iterations_max": int(np.max(iterations)),
            "spmv_s": spmv, "step_cost_in_spmv": per_step / spmv,
            "peak_memory_mb": peak_mb,
            "bytes_per_particle": peak_mb * 2**20 / counts["total"],
            "baseline_memory_mb": baseline,
            "solver_bytes_per_particle": (peak_mb - baseline) * 2**20 / counts["total"],
            "variants": {k: getattr(case.mps, k) for k in ("weight", "gradient", "free_surface", "ppe_source",
                                                          "wall_pressure", "pressure_solver")},
        })
    except Exception as exc:  # reported to the parent, which raises
        queue.put({"error": f"{type(exc).__name__}: {exc}"})


def bench_mps(case: str, resolutions: list[float], steps: int, warmup: int = 3, overrides=(), rounds: int = 1,
              until: float | None = None) -> list[dict]:
    """One child process per resolution and round; returns one row per resolution, in
    resolution order.

    With ``rounds`` > 1 the resolutions run round-robin, ``rounds`` times, and each
    resolution's row is its fastest round (the convention of ``timeit``: the least
    disturbed measurement of the same work; the runs are bit-identical), with every
    round's time per step under ``wall_per_step_rounds_s``.  On this shared 2-core
    machine the 3 mm dam break's step took 18.6 to 26.3 ms in four runs of one
    afternoon, which moved the fitted exponent from 1.09 to 1.22."""
    ctx = mp.get_context("fork")
    per_resolution = {spacing: [] for spacing in resolutions}
    for round_ in range(rounds):
        for spacing in resolutions:
            queue = ctx.Queue()
            proc = ctx.Process(target=_bench_mps_child,
                               args=(case, list(overrides) + [f"mps.spacing={spacing}"], steps, warmup, queue, until))
            proc.start()
            row = queue.get()
            proc.join()
            if "error" in row:
                raise RuntimeError(f"benchmark at spacing {spacing} failed: {row['error']}")
            log.info("mps %s at %g m (round %d of %d): %.0f particle-steps/s", case, spacing, round_ + 1, rounds,
                     row["particle_steps_per_s"])
            per_resolution[spacing].append(row)
    rows = []
    for spacing in resolutions:
        runs = per_resolution[spacing]
        best = dict(min(runs, key=lambda r: r["wall_per_step_s"]))
        best["rounds"] = rounds
        best["wall_per_step_rounds_s"] = [r["wall_per_step_s"] for r in runs]
        rows.append(best)
    return rows


def round_exponents(rows: list[dict]) -> list[float]:
    """The exponent fitted to each round alone (rows from :func:`bench_mps`)."""
    rounds = rows[0].get("rounds", 1) if rows else 1
    if rounds < 2 or len(rows) < 2:
        return []
    return [scaling_exponent([dict(r, wall_per_step_s=r["wall_per_step_rounds_s"][k]) for r in rows])
            for k in range(rounds)]


def bench_vof(case: str, resolutions: list[float], duration: float, out: Path) -> list[dict]:
    from comparisons.openfoam.runner import run_case  # noqa: PLC0415
    from slosh.case import load_case  # noqa: PLC0415
    rows = []
    for cell in resolutions:
        c = load_case(case, [f"vof.cell_size={cell}", f"run.duration={duration}", "run.frame_interval=0"])
        t0 = time.perf_counter()
        m = run_case(c, out / f"vof-{cell:g}")
        wall = time.perf_counter() - t0
        steps = m.get("time_steps") or 0
        cells = m.get("cells") or 0
        rows.append({"case": case, "cell_size": cell, "cells": cells, "steps": steps, "simulated_time_s": duration,
                     "wall_time_s": wall, "wall_per_simulated_s": wall / duration,
                     "cell_steps_per_s": cells * steps / wall if wall > 0 else None,
                     "dt": m.get("dt"), "n_processes": m.get("n_processes", 1)})
    return rows


def scaling_exponent(rows: list[dict], size_key: str = "particles", cost_key: str | None = None) -> float | None:
    """Slope of log(wall per step), or of log(``cost_key``), against log(size) over the
    resolutions."""
    if len(rows) < 2:
        return None
    n = [r[size_key]["total"] if isinstance(r[size_key], dict) else r[size_key] for r in rows]
    if cost_key:
        cost = [r[cost_key] for r in rows]
    else:
        cost = [r.get("wall_per_step_s") or r["wall_time_s"] / max(r["steps"], 1) for r in rows]
    return float(np.polyfit(np.log(n), np.log(cost), 1)[0])


def mps_scaling(rows: list[dict]) -> dict:
    """The step cost's exponent against all particles, and what lies behind it: against
    the fluid particles (the dummy particles, nearly free, are a larger share of a
    coarse layout), against the pressure matrix's non-zeros (the pairs, which grow
    faster than the particles while the share of particles near a wall or the surface,
    with truncated kernels, falls), and the exponent of one sparse matrix-vector
    product alone (memory bandwidth once the matrix outgrows the caches)."""
    fluid = [dict(r, fluid_particles=r["particles"]["fluid"]) for r in rows]
    return {"mps_exponent": scaling_exponent(rows), "mps_exponent_rounds": round_exponents(rows),
            "mps_exponent_vs_fluid": scaling_exponent(fluid, "fluid_particles"),
            "mps_exponent_vs_nnz": scaling_exponent(rows, "matrix_nnz"),
            "spmv_exponent": scaling_exponent(rows, cost_key="spmv_s"),
            "nnz_per_unknown": [r["matrix_nnz"] / r["pressure_unknowns_max"] for r in rows],
            **memory_fit(rows)}


def memory_fit(rows: list[dict]) -> dict:
    """Peak memory as ``fixed + per_particle x N``, least squares over the resolutions:
    the marginal bytes a particle costs, and what the process holds whatever the size
    (the interpreter and libraries, and the solver's fixed arrays).  Empty with fewer
    than two resolutions."""
    if len(rows) < 2:
        return {}
    n = np.array([r["particles"]["total"] for r in rows], dtype=float)
    peak = np.array([r["peak_memory_mb"] for r in rows]) * 2**20
    slope, intercept = np.polyfit(n, peak, 1)
    return {"memory_bytes_per_particle_fit": float(slope), "memory_fixed_mb_fit": float(intercept / 2**20)}


def markdown(result: dict) -> str:
    lines = ["# slosh bench", "", f"machine: {result['machine']}", ""]
    if result.get("mps"):
        lines += [f"## MPS, {result['mps'][0]['case']} ({result['mps'][0]['dimension']}D)", "",
                  "| spacing (m) | particles (fluid/wall/dummy) | steps | particle-steps/s | ms/step | wall s per sim s |"
                  " wall s per sqrt(h/g) | neighbours | operators | assembly | solve (setup) | PPE its | step/SpMV |"
                  " peak MB | B/particle | B/particle above start | kernel % |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in result["mps"]:
            p, ph = r["particles"], r["time_per_phase_s"]
            lines.append(
                f"| {r['spacing']:g} | {p['total']} ({p['fluid']}/{p['wall']}/{p['dummy']}) | {r['steps']} | "
                f"{r['particle_steps_per_s']:,.0f} | {1e3 * r['wall_per_step_s']:.1f} | {r['wall_per_simulated_s']:.1f} | "
                f"{r['wall_per_reference_time_s']:.1f} | "
                f"{1e3 * ph.get('neighbours', 0):.1f} | {1e3 * ph.get('operators', 0):.1f} | "
                f"{1e3 * ph.get('pressure_assembly', 0):.1f} | {1e3 * ph.get('pressure_solve', 0):.1f} "
                f"({1e3 * ph.get('pressure_setup', 0):.1f}) | {r['ppe_iterations_mean']:.1f} | "
                f"{r['step_cost_in_spmv']:.0f} | {r['peak_memory_mb']:.0f} | {r['bytes_per_particle']:.0f} | "
                f"{r.get('solver_bytes_per_particle', float('nan')):.0f} | "
                f"{100 * r.get('kernel_fraction', float('nan')):.0f}{'*' if r.get('heap_retains_freed_memory') else ''} |")
        if any(r.get("heap_retains_freed_memory") for r in result["mps"]):
            lines += ["", "kernel % marked *: freed large blocks kept in the heap (mps.heap; SLOSH_HEAP_RETAIN=0 "
                      "turns it off)"]
        if result["mps"][0].get("until_s") is not None:
            lines += ["", f"timed from the warm-up until t = {result['mps'][0]['until_s']:g} s from rest (the developed "
                      "flow); neighbour-list and multigrid-hierarchy builds in the run: " + "; ".join(
                          f"{r['spacing']:g}: {r['neighbour_builds']} and {r['solver_rebuilds']} in "
                          f"{r['steps'] + r['warmup_steps']} steps"
                          + (f" ({r['neighbour_prefetched']} lists prefetched)" if r.get("neighbour_prefetched") is not None
                             else "")
                          + (f" ({r['solver_refreshes']} reused hierarchies refreshed)"
                             if r.get("solver_refreshes") is not None else "")
                          + (f"; {r['rejected_steps']} step{'s' if r['rejected_steps'] > 1 else ''} taken again with half the step"
                             if r.get("rejected_steps")
                             else "") for r in result["mps"])]
        rounds = result["mps"][0].get("rounds", 1)
        if rounds > 1:
            lines += ["", f"{rounds} rounds, round-robin over the resolutions: each row is its resolution's fastest "
                      "round; ms/step of every round: " + "; ".join(
                          f"{r['spacing']:g}: " + ", ".join(f"{1e3 * v:.1f}" for v in r["wall_per_step_rounds_s"])
                          for r in result["mps"])]
        if result.get("mps_exponent") is not None:
            lines += ["", f"cost per step ~ N^{result['mps_exponent']:.2f} over these resolutions"]
            if result.get("mps_exponent_rounds"):
                lines += ["(each round alone: " + ", ".join(f"{e:.2f}" for e in result["mps_exponent_rounds"]) + ")"]
        if result.get("memory_bytes_per_particle_fit") is not None:
            lines += ["", f"peak memory ~ {result['memory_fixed_mb_fit']:.0f} MB + "
                      f"{result['memory_bytes_per_particle_fit']:,.0f} bytes x particles over these resolutions "
                      "(B/particle above start: the peak less the process's resident memory before the solver "
                      f"was built, {min(r['baseline_memory_mb'] for r in result['mps']):.0f}-"
                      f"{max(r['baseline_memory_mb'] for r in result['mps']):.0f} MB)"]
        if result.get("mps_exponent_vs_nnz") is not None:
            per_row = ", ".join(f"{v:.1f}" for v in result["nnz_per_unknown"])
            lines += [f"cost per step ~ N_fluid^{result['mps_exponent_vs_fluid']:.2f} against the fluid particles",
                      f"cost per step ~ nnz^{result['mps_exponent_vs_nnz']:.2f} against the pressure matrix's "
                      f"non-zeros (per row: {per_row}); one SpMV alone ~ N^{result['spmv_exponent']:.2f}"]
    if result.get("vof"):
        lines += ["", f"## VOF (interFoam), {result['vof'][0]['case']}", "",
                  "| cell (m) | cells | steps | sim s | wall s | cell-steps/s | wall s per sim s | processes |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in result["vof"]:
            rate = f"{r['cell_steps_per_s']:,.0f}" if r.get("cell_steps_per_s") else "-"
            lines.append(f"| {r['cell_size']:g} | {r['cells']} | {r['steps']} | {r['simulated_time_s']:g} | "
                         f"{r['wall_time_s']:.1f} | {rate} | {r['wall_per_simulated_s']:.1f} | {r['n_processes']} |")
        if result.get("vof_exponent") is not None:
            lines += ["", f"cost per step ~ cells^{result['vof_exponent']:.2f} over these meshes"]
    return "\n".join(lines) + "\n"


def _header() -> dict:
    """The machine and the date, at the head of every benchmark file."""
    import os  # noqa: PLC0415
    import platform  # noqa: PLC0415
    return {"machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
            "date": time.strftime("%Y-%m-%d %H:%M:%S")}


# ------------------------------------------------------------------ what each optimisation buys
# Each entry switches one optimisation off (a case key, so that a user can do the same);
# "baseline" is the shipped configuration.
ABLATIONS = [
    ("baseline", "the shipped defaults", []),
    ("no Verlet skin", "neighbour search at every step (mps.verlet_skin = 0)", ["mps.verlet_skin=0"]),
    ("hierarchy every step", "AMG hierarchy rebuilt at every step (mps.preconditioner_reuse = 1)",
     ["mps.preconditioner_reuse=1"]),
    ("full-matrix AMG", "AMG hierarchy built from the full pressure matrix (mps.preconditioner_drop = 0)",
     ["mps.preconditioner_drop=0"]),
    ("Jacobi CG", "CG with a diagonal preconditioner instead of AMG (mps.pressure_solver = jacobi-cg)",
     ["mps.pressure_solver='jacobi-cg'"]),
    # the layout starts in lattice order, so a short benchmark sees little of this: it
    # pays once the flow has scrambled the order (mps/step.py, MpsSolver._reorder)
    ("no re-sorting", "fluid never re-sorted by cell (mps.reorder_interval = 0)", ["mps.reorder_interval=0"]),
]


def ablation(case: str, spacing: float, steps: int, overrides=(), repeats: int = 2) -> list[dict]:
    """The benchmark of one resolution with each optimisation of :data:`ABLATIONS` off
    in turn, ``repeats`` rounds in alternating order (the machine's load drifts; each
    row keeps its fastest round).  Every run starts from the same state and runs the
    same steps, so the ratios compare like with like."""
    best: dict[str, dict] = {}
    for round_ in range(repeats):
        order = ABLATIONS if round_ % 2 == 0 else ABLATIONS[::-1]
        for label, what, extra in order:
            row = bench_mps(case, [spacing], steps, overrides=list(overrides) + extra)[0]
            if label not in best or row["wall_per_step_s"] < best[label]["wall_per_step_s"]:
                best[label] = dict(row, label=label, what=what, rounds=repeats)
    rows = [best[label] for label, _, _ in ABLATIONS]
    base = rows[0]["wall_per_step_s"]
    for r in rows:
        r["step_time_over_baseline"] = r["wall_per_step_s"] / base
    return rows


def ablation_markdown(rows: list[dict]) -> str:
    r0 = rows[0]
    lines = [f"# What each optimisation buys: MPS {r0['case']} at {r0['spacing']:g} m "
             f"({r0['particles']['total']} particles, {r0['steps']} steps, fastest of {r0['rounds']} alternating rounds)",
             "", "| configuration | ms/step | x baseline | neighbours | assembly | solve (setup) | PPE its | step/SpMV |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ph = r["time_per_phase_s"]
        lines.append(f"| {r['label']}: {r['what']} | {1e3 * r['wall_per_step_s']:.1f} | {r['step_time_over_baseline']:.2f} | "
                     f"{1e3 * ph.get('neighbours', 0):.1f} | {1e3 * ph.get('pressure_assembly', 0):.1f} | "
                     f"{1e3 * ph.get('pressure_solve', 0):.1f} ({1e3 * ph.get('pressure_setup', 0):.1f}) | "
                     f"{r['ppe_iterations_mean']:.1f} | {r['step_cost_in_spmv']:.0f} |")
    return "\n".join(lines) + "\n"


def run_bench(method: str, case: str, spacings, cells, steps: int, duration: float, out: Path, overrides=(),
              rounds: int = 1, until: float | None = None) -> dict:
    """``spacings`` for MPS and ``cells`` for VOF (:func:`resolutions`); ``until``: MPS
    steps to that simulated time instead of ``steps``."""
    out.mkdir(parents=True, exist_ok=True)
    result = _header()
    if method in ("mps", "all"):
        result["mps"] = bench_mps(case, spacings, steps, overrides=overrides, rounds=rounds, until=until)
        result.update(mps_scaling(result["mps"]))
    if method in ("vof", "all"):
        result["vof"] = bench_vof(case, cells, duration, out)
        result["vof_exponent"] = scaling_exponent(result["vof"], "cells")
    write_json(out / "bench.json", result)
    atomic_write_bytes(out / "bench.md", markdown(result).encode())
    return result


# ------------------------------------------------------------------ CLI
def add_arguments(parser) -> None:
    parser.add_argument("target", nargs="*", metavar="[mps|vof|all|variants|ablation] [CASE]",
                        help=f"method (default mps) and case (default {DEFAULT_CASE}); 'variants': the MPS "
                             "variant-against-physics-check matrix, one change at a time from the base that --set gives (default: the "
                             "case-file defaults); 'ablation': the MPS step with each "
                             "optimisation switched off in turn (first --resolutions value, default 5 mm)")
    parser.add_argument("--resolutions", type=lambda s: [float(v) for v in s.split(",")], default=None,
                        help="comma-separated spacings / cell sizes in m (default: 0.01,0.005 for MPS)")
    parser.add_argument("--steps", type=int, default=50, help="timed MPS steps per resolution")
    parser.add_argument("--duration", type=float, default=0.2, help="simulated seconds per VOF resolution")
    parser.add_argument("--simulate", type=float, default=None, metavar="T",
                        help="MPS: time the steps until T simulated seconds from rest instead of --steps (the wall "
                             "time per simulated second of the developed flow)")
    parser.add_argument("--rounds", type=int, default=1,
                        help="MPS: run the resolutions round-robin this many times and keep each one's fastest "
                             "round (every round's time is reported too)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", default="bench")
    parser.add_argument("--vs-error", action="store_true",
                        help="speed against error: MPS and VOF at three resolutions each, scored against the reference")
    parser.add_argument("--realisations", type=int, default=1,
                        help="MPS runs per spacing for --vs-error, differing by round-off only (impact peaks are "
                             "chaotic: the table gives their mean error and range)")
    parser.add_argument("--vof-resolutions", type=lambda s: [float(v) for v in s.split(",") if v], default=None,
                        help="VOF cell sizes for --vs-error (default 0.02,0.01,0.005; empty: no VOF)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="--vs-error: 2 runs the VOF runs beside the MPS runs; variants: checks at a time "
                             "(each run's wall time is then measured with another on the machine's other core; "
                             "default 1, one run at a time)")


def _method_and_case(target: list[str]) -> tuple[str, str]:
    from slosh.errors import CaseError  # noqa: PLC0415
    methods = ("mps", "vof", "all", "variants", "ablation")
    method = target[0] if target and target[0] in methods else "mps"
    rest = target[1:] if target and target[0] in methods else target
    if len(rest) > 1:
        raise CaseError("bench", " ".join(target), "expected [mps|vof|all] [CASE]")
    return method, rest[0] if rest else DEFAULT_CASE


def resolutions(args) -> tuple[list[float], list[float]]:
    """The MPS spacings and VOF cell sizes a command runs: ``--resolutions`` (both, for
    ``all``; the MPS spacings for ``--vs-error``, whose cells are ``--vof-resolutions``),
    or the defaults."""
    default_cells = [0.02, 0.01, 0.005]
    if args.vs_error:
        cells = default_cells if args.vof_resolutions is None else args.vof_resolutions
        return args.resolutions or [0.02, 0.01, 0.005], cells
    spacings = args.resolutions or ([0.005] if args.method == "ablation" else [0.01, 0.005])
    return spacings, args.resolutions or default_cells


def check_arguments(args) -> None:
    """Refuse bad input before any run: every resolution must give a valid case (a spacing
    too coarse for the depth, say, is named with its key and value), and the step count
    and duration must be positive."""
    from slosh.case import load_case  # noqa: PLC0415
    from comparisons.beside import check_jobs  # noqa: PLC0415
    from slosh.errors import CaseError  # noqa: PLC0415
    if args.steps < 1:
        raise CaseError("--steps", args.steps, "a positive number of timed steps")
    if args.rounds < 1:
        raise CaseError("--rounds", args.rounds, "a positive number of rounds")
    if args.duration <= 0:
        raise CaseError("--duration", args.duration, "a positive simulated time in s")
    check_jobs(args.jobs)
    if args.simulate is not None and args.simulate <= 0:
        raise CaseError("--simulate", args.simulate, "a positive simulated time in s")
    if args.simulate is not None and (args.method not in ("mps", "all") or args.vs_error):
        raise CaseError("--simulate", args.simulate, "times the MPS benchmark only (slosh bench mps|all); "
                        "--vs-error and vof take --duration")
    if args.method == "variants":
        # the base (--set) applies to every case of the matrix: each must accept it
        from comparisons.variants_matrix import CASES  # noqa: PLC0415
        for name in CASES:
            load_case(name, list(args.set))
        return
    mps = args.method in ("mps", "all", "ablation") or args.vs_error
    vof = args.method in ("vof", "all") or args.vs_error
    # every run's case is the case with the overrides and one resolution: loading each
    # checks the case and the overrides too (the lists are never empty)
    spacings, cells = resolutions(args)
    if mps:
        for spacing in spacings:
            load_case(args.case, [*args.set, f"mps.spacing={spacing}"])
    if vof:
        for cell in cells:
            load_case(args.case, [*args.set, f"vof.cell_size={cell}"])


def main(args) -> int:
    args.method, args.case = _method_and_case(args.target)
    check_arguments(args)
    if args.method == "variants":
        from comparisons import variants_matrix  # noqa: PLC0415
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        duration = args.duration if args.duration != 0.2 else 1.0
        rows = variants_matrix.run_matrix(out, duration, base=args.set, jobs=args.jobs)
        print(variants_matrix.markdown(rows, duration, base=args.set))
        return 0
    if args.method == "ablation":
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        spacing = resolutions(args)[0][0]
        rows = ablation(args.case, spacing, args.steps, args.set)
        write_json(out / "ablation.json", _header() | {"rows": rows})
        atomic_write_bytes(out / "ablation.md", ablation_markdown(rows).encode())
        print(ablation_markdown(rows))
        print(f"written: {out / 'ablation.json'}, {out / 'ablation.md'}")
        return 0
    if args.vs_error:
        from comparisons.speed_error import vs_error  # noqa: PLC0415
        case = args.case
        vs_error(case, *resolutions(args), args.duration if args.duration != 0.2 else None, Path(args.out), args.set,
                          realisations=args.realisations, jobs=args.jobs)
        print((Path(args.out) / "speed_vs_error.md").read_text())
        print(f"written: {Path(args.out) / 'speed_vs_error.png'}")
        return 0
    result = run_bench(args.method, args.case, *resolutions(args), args.steps, args.duration, Path(args.out),
                       args.set, rounds=args.rounds, until=args.simulate)
    print(markdown(result))
    print(f"written: {Path(args.out) / 'bench.json'}, {Path(args.out) / 'bench.md'}")
    return 0
