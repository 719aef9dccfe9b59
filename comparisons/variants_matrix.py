"""``slosh bench variants``: which MPS variant passes which physics check.

Each registered variant is swapped into a base configuration one at a time (the
case-file defaults, or what ``--set`` gives, e.g. ``mps.scheme=stabilised``) and run
on the still tank (``hydrostatic``), on the Martin & Moyce dam break and on
``free-sloshing``, in a child process each (a diverging variant is a finding, not a
crash).  Measured per run: the bottom-pressure error against ``rho g h`` and the
largest particle speed over the second half of the still-tank run (relative to
``sqrt(g h)``); the largest relative error of the surge front against both
digitisations of Martin & Moyce for ``t sqrt(2g/a) < 3``, and in the same run the
steps in which 90 % of the interior fluid is at P <= 0 (the column's load lost); the first-mode period
against the linear one, fitted over three periods as in the physics test.  The
verdicts use the thresholds of the physics tests (3 %, 2 %, 10 %, no unloaded step, 3 %).  Writes
``variants.json`` and ``variants.md``.
"""
from __future__ import annotations

import math
import multiprocessing as mp
import time
from pathlib import Path
from queue import Empty

import numpy as np

from slosh.results import atomic_write_bytes, write_json

CASES = ("hydrostatic", "dambreak-martin-moyce", "free-sloshing")
THRESHOLDS = {"pressure": 0.03, "speed": 0.02, "front": 0.10, "period": 0.03}
# tests/test_mps_physics.py::test_dambreak_interior_pressure_stays_loaded: no step in which
# this share of the interior fluid particles is at P <= 0
UNLOADED_SHARE = 0.9


def _still(overrides, duration, queue):
    from mps.measure import Probes  # noqa: PLC0415
    from mps.step import MpsSolver  # noqa: PLC0415
    from slosh.case import load_case  # noqa: PLC0415
    case = load_case("hydrostatic", overrides + [f"run.duration={duration}"])
    s = MpsSolver(case)
    probes = Probes(s)
    pressures, peak = [], 0.0
    while s.t < duration:
        s.step()
        if s.t >= duration / 2:
            pressures.append(probes(s.t)[0])
            peak = max(peak, float(np.linalg.norm(s.velocity[:s.n_fluid], axis=1).max()))
    rho_g_h = case.liquid.density * case.liquid.gravity * case.depth
    queue.put({"pressure": abs(np.mean(pressures) / rho_g_h - 1), "speed": peak / math.sqrt(case.liquid.gravity * case.depth)})


def _front(overrides, queue):
    from mps.measure import interior_unloaded_share  # noqa: PLC0415
    from mps.step import MpsSolver  # noqa: PLC0415
    from reference.experiments import load_experiment  # noqa: PLC0415
    from slosh.case import load_case  # noqa: PLC0415
    case = load_case("dambreak-martin-moyce", overrides)
    a, g = case.liquid.column.width, case.liquid.gravity
    scale = math.sqrt(2 * g / a)
    s = MpsSolver(case)
    times, fronts, unloaded = [0.0], [1.0], 0
    while s.t * scale < 3.0:
        s.step()
        times.append(s.t * scale)
        fronts.append(s.position[:s.n_fluid, 0].max() / a)
        # the physics test's interior-pressure check: a step with 90 % of the interior
        # (non-surface) fluid at P <= 0 has lost the column's load
        unloaded += interior_unloaded_share(s) >= UNLOADED_SHARE
    errors = []
    for series in load_experiment("martin-moyce-1952-a2.25in").of("surge_front"):
        t, z = series.x * scale, series.y / a
        keep = t < 3.0
        errors.append(np.interp(t[keep], times, fronts) / z[keep] - 1)
    queue.put({"front": float(np.abs(np.concatenate(errors)).max()), "unloaded_steps": unloaded,
               "steps": s.step_count})


def sloshing_fit(case) -> dict:
    """The free-sloshing check's measurement (also the physics test's): ``case`` run
    for three linear periods (:func:`slosh.case.first_natural_period`), the first-mode
    amplitude of all fluid particles after every step
    (:func:`mps.measure.first_mode_amplitude`), fitted by
    :func:`comparisons.metrics.damped_cosine`.  Returns that fit with
    ``linear_period_s``."""
    from comparisons.metrics import damped_cosine  # noqa: PLC0415
    from mps.measure import first_mode_amplitude  # noqa: PLC0415
    from mps.step import MpsSolver  # noqa: PLC0415
    from slosh.case import first_natural_period  # noqa: PLC0415
    length = case.tank.length
    closed = first_natural_period(case.tank, case.depth, case.liquid.gravity)
    s = MpsSolver(case)
    times, modes = [0.0], [first_mode_amplitude(s.fluid_tank_frame(), length, s.l0)]
    while s.t < 3 * closed:
        s.step()
        times.append(s.t)
        modes.append(first_mode_amplitude(s.fluid_tank_frame(), length, s.l0))
    return damped_cosine(times, modes, closed) | {"linear_period_s": closed}


def _sloshing(overrides, queue):
    from slosh.case import load_case  # noqa: PLC0415
    fit = sloshing_fit(load_case("free-sloshing", overrides))
    error = fit["period_s"] / fit["linear_period_s"] - 1
    queue.put({"period": abs(error), "period_signed": error, "decay_time_s": fit["decay_time_s"]})


def _checked(target, *args) -> None:
    """In the child: run one check; a variant that fails puts why."""
    try:
        target(*args)
    except Exception as exc:  # noqa: BLE001  (the variant failed: record why)
        args[-1].put({"error": f"{type(exc).__name__}: {exc}"})


def _in_children(calls, jobs: int = 1, done=None) -> list[dict]:
    """Run each ``(target, args)`` in a forked child, ``jobs`` at a time; their results in
    order, each with its ``wall_s`` (from its child's start).  ``done(k, result)`` is
    called as each one finishes.  A child that dies without a result (a crash of the
    interpreter) is recorded as an error."""
    ctx = mp.get_context("fork")
    results: list[dict | None] = [None] * len(calls)
    pending, running = list(enumerate(calls)), {}
    try:
        _schedule(ctx, pending, running, results, jobs, done)
    except BaseException:   # an interrupt: the checks still running must not outlive it
        for proc, _, _ in running.values():
            proc.terminate()
            proc.join()
        raise
    return results


def _schedule(ctx, pending, running, results, jobs, done) -> None:
    while pending or running:
        while pending and len(running) < jobs:
            k, (target, args) = pending.pop(0)
            queue = ctx.Queue()
            proc = ctx.Process(target=_checked, args=(target, *args, queue))
            proc.start()
            running[k] = (proc, queue, time.perf_counter())
        for k, (proc, queue, t0) in list(running.items()):
            try:
                result = queue.get(timeout=0.05)
            except Empty:
                if proc.is_alive():
                    continue
                try:   # it may have put its result just before it ended
                    result = queue.get(timeout=0.2)
                except Empty:
                    result = {"error": f"the check's process ended with exit code {proc.exitcode} and no result"}
            proc.join()
            result["wall_s"] = time.perf_counter() - t0
            results[k] = result
            del running[k]
            if done is not None:
                done(k, result)


# The Laplacian radii (in spacings) the matrix tries: the thesis's 4.01 (its table 2-1, the
# case-file default), and 3.1 and 2.1, where a 2D lattice particle has 28 and 12 neighbours within the
# Laplacian radius against 48 (pressure rows of 29 and 13 entries against 49), and so the pressure
# matrix, the viscous term and the neighbour search with them.  Measured 2026-12-24
# (docs/findings.md, docs/performance.md: "The Laplacian radius").
LAPLACIAN_RADII = (4.01, 3.1, 2.1)


def base_settings(base=()) -> dict:
    """The variant names, the gradient correction and the radii of the base configuration."""
    from mps.variants import REGISTRIES  # noqa: PLC0415
    from slosh.case import load_case  # noqa: PLC0415
    cfg = load_case("hydrostatic", list(base)).mps
    return {key: getattr(cfg, key) for key in (*REGISTRIES, "gradient_correction", "re_number_density",
                                               "re_laplacian")}


def variant_list(base=()) -> list[tuple[str, str]]:
    """``("base", "")``, then every registered name that differs from the base's, the
    gradient correction switched, and each of :data:`LAPLACIAN_RADII` other than the
    base's (and not below its number-density radius, which the case refuses)."""
    from mps.variants import REGISTRIES  # noqa: PLC0415
    settings = base_settings(base)
    out = [("base", "")]
    for key, registry in REGISTRIES.items():
        out += [(key, name) for name in registry if settings[key] != name]
    out.append(("gradient_correction", "false" if settings["gradient_correction"] else "true"))
    out += [("re_laplacian", f"{r:g}") for r in LAPLACIAN_RADII
            if r != settings["re_laplacian"] and r >= settings["re_number_density"]]
    return out


def run_matrix(out: Path, still_duration: float = 1.0, base=(), jobs: int = 1) -> list[dict]:
    """The matrix; ``jobs`` checks at a time, each in its own process (``--jobs``: on 2
    cores, 2 halve the matrix's time, and each check's wall time is then measured with
    another check on the other core).  ``variants.json`` is rewritten as each variant's
    three checks are done, so an interrupted matrix keeps its finished rows."""
    from mps.variants import REGISTRIES, required_settings  # noqa: PLC0415
    from comparisons.beside import check_jobs  # noqa: PLC0415
    check_jobs(jobs)
    base = list(base)
    variants, calls = [], []
    for key, name in variant_list(base):
        # a registered variant's name is a TOML string; the other keys' values (the gradient
        # correction's true / false, the radii) are TOML literals as they stand
        value = repr(name) if key in REGISTRIES else name
        overrides = base + ([] if key == "base" else [f"mps.{key}={value}"])
        if key in REGISTRIES:
            overrides += [f"mps.{k}={v!r}" for k, v in required_settings(key, name).items()]
        variants.append(key if key == "base" else f"{key} = {name}")
        calls += [(_still, (overrides, still_duration)), (_front, (overrides,)), (_sloshing, (overrides,))]
    found: dict[int, dict] = {}

    def complete(v: int) -> bool:   # variant v's three checks are done
        return all(3 * v + c in found for c in range(3))

    def rows_done() -> list[dict]:
        rows = []
        for v, variant in enumerate(variants):
            if not complete(v):
                break
            rows.append({"variant": variant, "still": found[3 * v], "dambreak": found[3 * v + 1],
                         "sloshing": found[3 * v + 2]})
        return rows

    def done(k: int, result: dict) -> None:
        found[k] = result
        if complete(k // 3):
            write_json(out / "variants.json", {"thresholds": THRESHOLDS, "still_duration_s": still_duration,
                                               "base": base, "jobs": jobs, "rows": rows_done()})
    _in_children(calls, jobs, done)   # the last row's completion wrote variants.json whole
    rows = rows_done()
    atomic_write_bytes(out / "variants.md", markdown(rows, still_duration, base).encode())
    return rows


def _cell(result: dict, key: str, scale: float = 100.0) -> str:
    if "error" in result:
        return "fails: " + result["error"].split(":")[0]
    value = result[key]
    verdict = "pass" if value < THRESHOLDS[key] else "FAIL"
    return f"{scale * value:.1f} % {verdict}"


def _unloaded_cell(result: dict) -> str:
    if "error" in result:
        return "fails: " + result["error"].split(":")[0]
    if "unloaded_steps" not in result:
        return "-"
    k = result["unloaded_steps"]
    return f"{k} of {result['steps']} {'pass' if k == 0 else 'FAIL'}"


def markdown(rows: list[dict], still_duration: float, base=()) -> str:
    base_name = " ".join(f"--set {b}" for b in base) or "the case-file defaults (mlparticle-sjtu)"
    lines = ["# MPS variants against the physics checks", "",
             f"base: {base_name}; still tank: {still_duration:g} s at 5 mm, second half; dam break: Martin & Moyce, "
             "a/20, t sqrt(2g/a) < 3; free sloshing: 10 mm, damped-cosine fit over three linear periods",
             "", "| variant (one change from the base) | bottom pressure error (< 3 %) | max speed / sqrt(gh) (< 2 %) |"
             " surge-front error (< 10 %) | dam-break steps with the interior unloaded (none) |"
             " sloshing period error (< 3 %) | wall s |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        wall = r["still"]["wall_s"] + r["dambreak"]["wall_s"] + r["sloshing"]["wall_s"]
        lines.append(f"| {r['variant']} | {_cell(r['still'], 'pressure')} | {_cell(r['still'], 'speed')} | "
                     f"{_cell(r['dambreak'], 'front')} | {_unloaded_cell(r['dambreak'])} | "
                     f"{_cell(r['sloshing'], 'period')} | {wall:.0f} |")
    return "\n".join(lines) + "\n"
