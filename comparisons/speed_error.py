"""Speed against error: ``slosh bench --vs-error CASE``.

MPS at three or more spacings and VOF at three or more cell sizes run to the same
simulated time; each run is scored against the case's best reference and the wall
time is plotted against the error (log-log) with the Pareto front marked.

References, as the issue prescribes: ``rho g h`` for ``hydrostatic`` (mean bottom
pressure over the last half second), the linear natural period for ``free-sloshing``
(zero-crossing period of the wall gauges), the experiment's impact-peak statistics
where the case names an experiment, otherwise the finest VOF run
(:func:`comparisons.compare.default_references`).
"""
from __future__ import annotations

import json
import logging
import math
import shutil
from pathlib import Path

import numpy as np

from comparisons.beside import check_jobs, run_beside
from slosh.case import load_case
from slosh.cli import load_method
from slosh.errors import NumericalFailure
from slosh.results import atomic_write_bytes, load_run, write_json

log = logging.getLogger(__name__)


def _run(case_name: str, method: str, overrides: list[str], out: Path, stop=None):
    case = load_case(case_name, overrides)
    if (out / "run.json").exists():
        old = json.loads((out / "run.json").read_text())
        if old.get("status") == "complete" and old.get("case") == case.to_dict():
            return load_run(out)
    try:
        load_method(method)(case, out, **({"stop": stop} if stop is not None else {}))
    except NumericalFailure as exc:
        # a run that breaks is a finding of the study, not the end of it: its manifest
        # says failed and where, and the scoring leaves it out of the error axis
        log.warning("%s at %s failed: %s", method, out.name, exc)
    return load_run(out)


def _hydrostatic_error(run) -> tuple[float, str]:
    case = run.manifest["case"]
    late = run.probe_t >= run.probe_t[-1] - 0.5
    expected = case["liquid"]["density"] * case["liquid"]["gravity"] * case["liquid"]["depth"]
    return abs(run.probes["bottom"][late].mean() / expected - 1), "|bottom pressure / (rho g h) - 1|"


def _period_error(run) -> tuple[float, str]:
    from comparisons.metrics import dominant_period  # noqa: PLC0415
    from slosh.case import first_natural_period_of  # noqa: PLC0415
    closed = first_natural_period_of(run.manifest["case"])
    periods = [dominant_period(run.gauge_t, eta)["period_zero_crossing_s"] for eta in run.gauges.values()]
    return abs(float(np.nanmean(periods)) / closed - 1), "|period / linear period - 1|"


def score_runs(case_name: str, runs: list) -> list[dict]:
    """One error figure per run, with what it is."""
    if case_name == "hydrostatic":
        errors = [_hydrostatic_error(r) for r in runs]
    elif case_name == "free-sloshing":
        errors = [_period_error(r) for r in runs]
    else:
        from comparisons import compare  # noqa: PLC0415
        from reference.experiments import resolve  # noqa: PLC0415
        case = runs[0].manifest["case"]
        experiment = resolve(case.get("reference")) if case.get("reference") else None
        scored = compare.score(runs, compare.default_references(runs, experiment))
        errors = [(m["summary"]["error"], m["summary"]["error_name"]) for m in scored["methods"].values()]
    return [_row(run, error, name) for run, (error, name) in zip(runs, errors)]


def _row(run, error: float, error_name: str) -> dict:
    """One run's line of the study: method, resolution, size, wall time and its error."""
    from comparisons.compare import resolution, resolution_size  # noqa: PLC0415
    res = resolution(run)
    return {"method": run.method, "resolution_m": resolution_size(run),
            "size": res.get("fluid_particles") or res.get("particles") or res.get("cells"),
            "wall_time_s": run.manifest.get("wall_time_s"), "error": error, "error_name": error_name,
            "path": str(run.path)}


def pareto(rows: list[dict]) -> list[bool]:
    """True for runs no other run beats in both wall time and error."""
    flags = []
    for r in rows:
        dominated = any(o is not r and o["wall_time_s"] <= r["wall_time_s"] and o["error"] <= r["error"]
                        and (o["wall_time_s"] < r["wall_time_s"] or o["error"] < r["error"]) for o in rows)
        flags.append(bool(np.isfinite(r["error"])) and not dominated)
    return flags


def plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for method, marker in (("mps", "o"), ("vof", "s"), ("linear", "^")):
        pts = [r for r in rows if r["method"] == method and np.isfinite(r["error"]) and r["error"] > 0]
        if pts:
            ax.loglog([p["wall_time_s"] for p in pts], [p["error"] for p in pts], marker + "-", label=method)
            ranged = [p for p in pts if p.get("realisations", 1) > 1 and p["error_max"] > p["error_min"] > 0]
            if ranged:   # the realisations' range around their mean
                ax.errorbar([p["wall_time_s"] for p in ranged], [p["error"] for p in ranged], fmt="none",
                            yerr=[[p["error"] - max(p["error_min"], 1e-12) for p in ranged],
                                  [p["error_max"] - p["error"] for p in ranged]], capsize=3, color="0.4")
            for p in pts:
                ax.annotate(f"{p['resolution_m']:g} m", (p["wall_time_s"], p["error"]), fontsize=7,
                            textcoords="offset points", xytext=(4, 4))
    front = sorted((r for r, f in zip(rows, pareto(rows)) if f and r["error"] > 0), key=lambda r: r["wall_time_s"])
    if front:
        ax.loglog([r["wall_time_s"] for r in front], [r["error"] for r in front], "k--", lw=1, label="Pareto front")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel(rows[0]["error_name"] if rows else "error")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:   # a study of failed runs only has nothing to plot
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def realisation_overrides(case_name: str, overrides, k: int) -> list[str]:
    """What makes MPS realisation ``k`` (0: the case as it is) differ from the others:
    the fluid is re-sorted every ``interval + k`` steps instead of every ``interval``
    (``mps.reorder_interval``, 100 when the case never sorts).  Sorting changes nothing
    but the order of the sums, so the realisations differ by round-off alone; an
    impact is chaotic enough to turn that into a different peak (measured on
    spheric10-lateral-water at 10 mm, stabilised, intervals 0, 50, 100, 200: mean
    impact peak -12.5, +12.7, +41.7 and +77.7 % against the experiment, impact times
    within 0.05 s of each other)."""
    if k == 0:
        return []
    interval = load_case(case_name, list(overrides)).mps.reorder_interval or 100
    return [f"mps.reorder_interval={interval + k}"]


def ensemble_rows(rows: list[dict]) -> list[dict]:
    """One row per method and resolution: a single run as it is, several realisations
    as the mean of their errors (the expected error of one run) with their range and
    the mean wall time of one run."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["method"], r["resolution_m"]), []).append(r)
    out = []
    for members in groups.values():
        if len(members) == 1:
            out.append(members[0] | {"realisations": 1})
            continue
        errors = np.array([m["error"] for m in members], dtype=float)
        ok = np.isfinite(errors)
        walls = [m["wall_time_s"] for m in members if m.get("wall_time_s")]
        failed = [m.get("status") for m in members if m.get("status", "complete") != "complete"]
        row = members[0] | {"realisations": len(members), "wall_time_s": float(np.mean(walls)) if walls else None,
                            "error": float(errors[ok].mean()) if ok.any() else math.nan,
                            "error_min": float(errors[ok].min()) if ok.any() else math.nan,
                            "error_max": float(errors[ok].max()) if ok.any() else math.nan,
                            "errors": errors.tolist(), "paths": [m["path"] for m in members]}
        if failed:
            row["status"] = f"{len(failed)} of {len(members)} failed: {failed[0]}"
        out.append(row)
    return out


def vs_error(case_name: str, mps_spacings, vof_cells, duration: float | None, out: Path, overrides=(),
             realisations: int = 1, jobs: int = 1) -> dict:
    """The study; ``realisations`` MPS runs per spacing (:func:`realisation_overrides`),
    scored one by one and summarised by :func:`ensemble_rows`.  ``jobs`` 2 or more: the
    VOF runs, whose work is interFoam's process, run beside the MPS runs
    (:mod:`comparisons.beside`), and each run's wall time is measured with the other
    method on the machine's other core."""
    from slosh.errors import CaseError  # noqa: PLC0415
    if realisations < 1:
        raise CaseError("--realisations", realisations, "must be >= 1")
    check_jobs(jobs)
    out.mkdir(parents=True, exist_ok=True)
    base = list(overrides) + ["run.frame_interval=0"] + ([f"run.duration={duration}"] if duration else [])

    def mps_runs():
        return [_run(case_name, "mps", base + [f"mps.spacing={s}"] + realisation_overrides(case_name, base, k),
                     out / (f"mps-{s:g}" if k == 0 else f"mps-{s:g}-r{k}"))
                for s in mps_spacings for k in range(realisations)]
    vof_jobs = []
    if vof_cells and shutil.which("interFoam"):
        vof_jobs = [lambda stop, c=c: _run(case_name, "vof", base + [f"vof.cell_size={c}"], out / f"vof-{c:g}", stop)
                    for c in vof_cells]
    elif vof_cells:
        log.warning("interFoam not found: VOF left out of the speed-against-error study")
    beside_runs = jobs >= 2 and bool(vof_jobs) and bool(mps_spacings)
    if beside_runs:
        vof_runs, runs = run_beside(vof_jobs, mps_runs)
    else:
        runs = mps_runs()
        vof_runs = [job(None) for job in vof_jobs]
    runs += vof_runs
    complete = [r for r in runs if r.manifest.get("status") == "complete"]
    rows = score_runs(case_name, complete) if complete else []
    for run in runs:
        if run.manifest.get("status") != "complete":
            rows.append(_row(run, float("nan"), rows[0]["error_name"] if rows else "")
                        | {"status": f"{run.manifest.get('status')}: {run.manifest.get('error')}"})
    runs_scored = rows
    rows = ensemble_rows(rows)
    for row, front in zip(rows, pareto(rows)):
        row["pareto"] = front
    plot(rows, out / "speed_vs_error.png", f"{case_name}: wall time against error")
    result = {"case": case_name, "duration_s": duration, "realisations": realisations, "rows": rows,
              "runs": runs_scored, "vof_beside_mps": beside_runs}
    write_json(out / "speed_vs_error.json", result)
    lines = [f"# Speed against error: {case_name}", "", f"error: {rows[0]['error_name'] if rows else ''}", ""]
    if beside_runs:
        lines += ["The VOF runs ran beside the MPS runs (--jobs 2): each wall time was measured with the other "
                  "method on the machine's other core.", ""]
    if realisations > 1:
        lines += [f"MPS: {realisations} realisations per spacing, differing by round-off only (the steps at which "
                  "the fluid is re-sorted); error = the mean of theirs (the expected error of one run), wall time "
                  "= one run's.", ""]
    lines += ["| method | resolution (m) | particles / cells | runs | wall time (s) | error | error range | Pareto | status |",
              "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['method']} | {r['resolution_m']} | {r['size']} | {r['realisations']} | {r['wall_time_s'] or 0:.1f} | "
              f"{r['error']:.4g} | "
              + (f"{r['error_min']:.4g} - {r['error_max']:.4g}" if r["realisations"] > 1 else "")
              + f" | {'yes' if r['pareto'] else ''} | {r.get('status', 'complete')} |" for r in rows]
    atomic_write_bytes(out / "speed_vs_error.md", ("\n".join(lines) + "\n").encode())
    return result
