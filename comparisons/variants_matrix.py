"""``slosh bench variants``: which MPS variant passes which physics check.

Each registered variant is swapped into the defaults one at a time and run on the
still tank (``hydrostatic``) and on the Martin & Moyce dam break, in a child
process each (a diverging variant is a finding, not a crash).  Measured per run:
the bottom-pressure error against ``rho g h`` and the largest particle speed over
the second half of the still-tank run (relative to ``sqrt(g h)``), and the largest
relative error of the surge front against both digitisations of Martin & Moyce for
``t sqrt(2g/a) < 3``.  The verdicts use the thresholds of the physics tests (3 %,
2 %, 10 %).  Writes ``variants.json`` and ``variants.md``.
"""
from __future__ import annotations

import math
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from slosh.results import atomic_write_bytes, write_json

THRESHOLDS = {"pressure": 0.03, "speed": 0.02, "front": 0.10}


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
    from mps.step import MpsSolver  # noqa: PLC0415
    from reference.experiments import load_experiment  # noqa: PLC0415
    from slosh.case import load_case  # noqa: PLC0415
    case = load_case("dambreak-martin-moyce", overrides)
    a, g = case.liquid.column.width, case.liquid.gravity
    scale = math.sqrt(2 * g / a)
    s = MpsSolver(case)
    times, fronts = [0.0], [1.0]
    while s.t * scale < 3.0:
        s.step()
        times.append(s.t * scale)
        fronts.append(s.position[:s.n_fluid, 0].max() / a)
    errors = []
    for series in load_experiment("martin-moyce-1952-a2.25in").of("surge_front"):
        t, z = series.x * scale, series.y / a
        keep = t < 3.0
        errors.append(np.interp(t[keep], times, fronts) / z[keep] - 1)
    queue.put({"front": float(np.abs(np.concatenate(errors)).max())})


def _in_child(target, *args) -> dict:
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    t0 = time.perf_counter()

    def wrapped(*a):
        try:
            target(*a)
        except Exception as exc:  # the variant failed: record why
            a[-1].put({"error": f"{type(exc).__name__}: {exc}"})

    proc = ctx.Process(target=wrapped, args=(*args, queue))
    proc.start()
    result = queue.get()
    proc.join()
    result["wall_s"] = time.perf_counter() - t0
    return result


def variant_list() -> list[tuple[str, str]]:
    from mps.variants import DEFAULTS, REGISTRIES  # noqa: PLC0415
    out = [("defaults", "")]
    for key, registry in REGISTRIES.items():
        out += [(key, name) for name in registry if DEFAULTS.get(key) != name]
    out.append(("gradient_correction", "true"))
    return out


def run_matrix(out: Path, still_duration: float = 1.0) -> list[dict]:
    rows = []
    for key, name in variant_list():
        value = name if name == "true" else repr(name)
        overrides = [] if key == "defaults" else [f"mps.{key}={value}"]
        still = _in_child(_still, overrides, still_duration)
        front = _in_child(_front, overrides)
        rows.append({"variant": key if key == "defaults" else f"{key} = {name}", "still": still, "dambreak": front})
        write_json(out / "variants.json", {"thresholds": THRESHOLDS, "still_duration_s": still_duration, "rows": rows})
    atomic_write_bytes(out / "variants.md", markdown(rows, still_duration).encode())
    return rows


def _cell(result: dict, key: str, scale: float = 100.0) -> str:
    if "error" in result:
        return "fails: " + result["error"].split(":")[0]
    value = result[key]
    verdict = "pass" if value < THRESHOLDS[key] else "FAIL"
    return f"{scale * value:.1f} % {verdict}"


def markdown(rows: list[dict], still_duration: float) -> str:
    lines = ["# MPS variants against the physics checks", "",
             f"still tank: {still_duration:g} s at 5 mm, second half; dam break: Martin & Moyce, a/20, t sqrt(2g/a) < 3",
             "", "| variant (one change from the defaults) | bottom pressure error (< 3 %) | max speed / sqrt(gh) (< 2 %) |"
             " surge-front error (< 10 %) | wall s |", "|---|---|---|---|---|"]
    for r in rows:
        wall = r["still"]["wall_s"] + r["dambreak"]["wall_s"]
        lines.append(f"| {r['variant']} | {_cell(r['still'], 'pressure')} | {_cell(r['still'], 'speed')} | "
                     f"{_cell(r['dambreak'], 'front')} | {wall:.0f} |")
    return "\n".join(lines) + "\n"
