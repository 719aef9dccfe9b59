"""``summary.csv`` and ``sweep.html`` of a sweep (:mod:`comparisons.sweep`).

One row per point and method.  For each probe, from its pressure record smoothed
like a sensor (:data:`comparisons.compare.SMOOTHING_MS`, 5 ms) and cut into
excitation cycles (:func:`comparisons.metrics.impact_peaks`):

- **impact threshold** ``p_thr = p_static + IMPACT_FRACTION * rho g h``, with
  ``p_static = rho g max(h - y_probe, 0)`` the still-tank pressure at the probe and
  ``h`` the still depth: an impact is a pressure rise of 10 % of the hydrostatic
  bottom pressure above what the probe feels at rest (for a roof probe, which is
  dry at rest, ``0.1 rho g h``: 199 Pa at 40 % fill, 348 Pa at 70 % of the roof
  tank);
- ``<probe>_impact``: whether any cycle's peak exceeds it; ``<probe>_impacts``: how
  many cycles do; ``<probe>_peak_max``: the largest smoothed pressure;
- **representative peaks**: the peaks above the threshold of the cycles after the
  first excitation period (the thesis leaves out the first cycle, whose slosh has
  not grown yet): ``_peak_mean``, ``_peak_std`` (ddof 1), ``_peak_count``.

For each column of ``forces.csv`` (the force and moment on the tank), ``<F>_max_abs``:
its largest magnitude smoothed like the probes, and ``<F>_amplitude``: its response at
the excitation period (:func:`comparisons.metrics.harmonics`), fitted after the first
excitation period (empty for records shorter than two periods).

For each gauge, ``<gauge>_period_s``: the dominant period of the liquid column
height (:func:`comparisons.metrics.dominant_period`, spectrum estimate, after the
first two excitation periods when the record is long enough; empty for records
shorter than two excitation periods, whose spectrum cannot resolve it).  Also the
excitation period, the run's wall time and status (and error).
"""
from __future__ import annotations

import base64
import csv
import html
import io
import math
from pathlib import Path

import numpy as np

from comparisons.compare import SMOOTHING_MS
from comparisons.compare import excitation_period as forcing_period
from comparisons.metrics import dominant_period, harmonics, impact_peaks, moving_average
from comparisons.sweep import format_value
from slosh.results import load_run

IMPACT_FRACTION = 0.1  # of rho g h above the still-tank pressure at the probe
SKIP_PERIODS = 1.0  # excitation periods left out of the representative peaks
MIN_PERIODS_FOR_PERIOD = 2.0  # a gauge period needs a record of at least this many excitation periods
SUMMARY = "summary.csv"
HTML = "sweep.html"


# --------------------------------------------------------------------------- metrics of one run
def still_depth(case: dict) -> float:
    liquid, tank = case["liquid"], case["tank"]
    if "column" in liquid:
        return float(liquid["column"]["height"])
    if "depth" in liquid:
        return float(liquid["depth"])
    return float(liquid["fill_ratio"]) * float(tank["height"])


def excitation_period(case: dict, duration: float) -> float:
    """The excitation period (s): the motion's, the first component's for a combined
    motion, a table's (:func:`slosh.motion.table_period`), else the record length
    (one 'cycle')."""
    motion = case.get("motion", {})
    if motion.get("period"):
        return float(motion["period"])
    comps = motion.get("components") or []
    if comps:
        return float(comps[0]["period"])
    return forcing_period(case) or float(duration)   # a table's, from the table


def run_metrics(path: str | Path) -> dict:
    """The summary columns of one run directory (probe and gauge metrics)."""
    run = load_run(path)
    case = run.manifest.get("case", {})
    rho, g = float(case["liquid"]["density"]), float(case["liquid"]["gravity"])
    depth = still_depth(case)
    duration = float(case["run"]["duration"])
    period = excitation_period(case, duration)
    out = {"excitation_period_s": period}
    probes = {p["name"]: p for p in case.get("probes", [])}
    for name, p in run.probes.items():
        out.update(probe_metrics(name, run.probe_t, p, period, rho * g * max(depth - probes[name]["y"], 0.0),
                                 rho * g * depth))
    for name, f in run.forces.items():
        out.update(force_metrics(name, run.force_t, f, period))
    for name, eta in run.gauges.items():
        value = math.nan
        if len(run.gauge_t) > 3 and np.ptp(run.gauge_t) >= MIN_PERIODS_FOR_PERIOD * period:
            value = dominant_period(run.gauge_t, eta, excitation_period=period)["period_spectrum_s"]
        out[f"{name}_period_s"] = value
    return out


def probe_metrics(name: str, t, p, period: float, p_static: float, p_scale: float) -> dict:
    """Impact statistics of one probe record (Pa); see the module docstring."""
    threshold = p_static + IMPACT_FRACTION * p_scale
    keys = ("impact", "impacts", "peak_mean", "peak_std", "peak_max", "peak_count", "threshold_pa")
    row = dict.fromkeys((f"{name}_{k}" for k in keys), math.nan)
    row[f"{name}_threshold_pa"] = threshold
    if len(t) < 3:
        return row
    everything = impact_peaks(t, p, period, threshold=threshold, smoothing_ms=SMOOTHING_MS)
    later = impact_peaks(t, p, period, threshold=threshold, smoothing_ms=SMOOTHING_MS,
                         cycle_origin=everything["cycle_origin_s"], t_start=float(np.min(t)) + SKIP_PERIODS * period) \
        if float(np.max(t)) > float(np.min(t)) + SKIP_PERIODS * period else {"count": 0, "mean": math.nan,
                                                                            "std": math.nan}
    smooth_max = max(everything["peaks"]) if everything["count"] else _smoothed_max(t, p)
    row.update({f"{name}_impact": everything["count"] > 0, f"{name}_impacts": everything["count"],
                f"{name}_peak_mean": later["mean"], f"{name}_peak_std": later["std"],
                f"{name}_peak_max": smooth_max, f"{name}_peak_count": later["count"]})
    return row


def force_metrics(name: str, t, f, period: float) -> dict:
    """``<name>_max_abs`` and ``<name>_amplitude`` of one force or moment record (N or
    N m); see the module docstring."""
    row = {f"{name}_max_abs": math.nan, f"{name}_amplitude": math.nan}
    if len(t) < 3:
        return row
    order = np.argsort(t, kind="stable")
    t, f = np.asarray(t, dtype=float)[order], np.asarray(f, dtype=float)[order]
    row[f"{name}_max_abs"] = float(np.max(np.abs(moving_average(t, f, SMOOTHING_MS / 1000.0))))
    start = float(t[0]) + SKIP_PERIODS * period
    if float(t[-1]) - start >= period:
        row[f"{name}_amplitude"] = harmonics(t, f, [period], (start, float(t[-1])))["harmonics"][0]["amplitude"]
    return row


def _smoothed_max(t, p) -> float:
    order = np.argsort(t, kind="stable")
    return float(np.max(moving_average(np.asarray(t)[order], np.asarray(p)[order], SMOOTHING_MS / 1000.0)))


# --------------------------------------------------------------------------- the table
def summary_rows(sweep, jobs) -> list[dict]:
    """One row per job: varied values, method, status, error, wall time, metrics (not
    for failed runs, whose last samples are the divergence itself; partial metrics
    for interrupted ones)."""
    rows = []
    for job in jobs:
        row = {key: job.values[key] for key in sweep.vary}
        row.update({"method": job.method, "status": job.state, "error": job.error or "", "wall_time_s": math.nan})
        manifest_path = job.out / "run.json"
        if manifest_path.exists() and job.state in ("complete", "interrupted", "stopped"):
            try:
                metrics = run_metrics(job.out)
            except (ValueError, KeyError, OSError) as exc:
                row["error"] = row["error"] or f"summary: {exc}"
            else:
                row.update(metrics)
        if manifest_path.exists():  # a failed run's wall time, but no metrics: its last samples are the blow-up
            row["wall_time_s"] = load_run(job.out).manifest.get("wall_time_s", math.nan)
        rows.append(row)
    return rows


def _format(value) -> str:
    if isinstance(value, bool) or isinstance(value, np.bool_):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def write_csv(path: Path, rows: list[dict], exact: tuple[str, ...] = ()) -> None:
    """Rows as CSV; the ``exact`` columns (the varied keys) are written as in the point
    names, everything else with 6 significant digits."""
    columns: list[str] = []
    for row in rows:
        columns += [c for c in row if c not in columns]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([format_value(row[c]) if c in exact and c in row else _format(row.get(c, ""))
                         for c in columns])
    from slosh.results import atomic_write_bytes  # noqa: PLC0415
    atomic_write_bytes(path, buf.getvalue().encode())


def write_summary(out: Path, sweep, jobs) -> list[dict]:
    """Write ``summary.csv`` and ``sweep.html`` into ``out``; returns the rows."""
    rows = summary_rows(sweep, jobs)
    write_csv(Path(out) / SUMMARY, rows, exact=tuple(sweep.vary))
    write_html(Path(out) / HTML, sweep, rows)
    return rows


# --------------------------------------------------------------------------- the page
def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def _probes(rows) -> list[str]:
    names = []
    for row in rows:
        names += [k[: -len("_threshold_pa")] for k in row if k.endswith("_threshold_pa") and
                  k[: -len("_threshold_pa")] not in names]
    return names


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def peak_figure(key: str, others: list[str], probe: str, rows: list[dict]):
    """Mean of representative peaks against ``key`` (error bars: one standard deviation;
    open markers: the largest peak), one line per method and combination of the other
    varied keys; points without an impact sit at zero with a cross."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["method"],) + tuple(row[o] for o in others), []).append(row)
    for k, (label, members) in enumerate(sorted(groups.items(), key=lambda kv: str(kv[0]))):
        members = sorted(members, key=lambda r: r[key])
        x = [r[key] for r in members] if _numeric([r[key] for r in members]) else list(range(len(members)))
        mean = np.array([r.get(f"{probe}_peak_mean", math.nan) for r in members], float)
        std = np.array([r.get(f"{probe}_peak_std", math.nan) for r in members], float)
        peak = np.array([r.get(f"{probe}_peak_max", math.nan) for r in members], float)
        impact = np.array([r.get(f"{probe}_impact") is True for r in members])
        name = ", ".join([label[0]] + [f"{o}={v}" for o, v in zip(others, label[1:])])
        colour = f"C{k % 10}"
        ax.errorbar(x, np.where(impact, mean, np.nan), yerr=np.nan_to_num(std), fmt="o-", color=colour,
                    capsize=3, label=f"{name}: mean of representative peaks")
        ax.plot(x, np.where(impact, peak, np.nan), "^", mfc="none", color=colour, label=f"{name}: largest peak")
        xs = np.asarray(x, float)
        ax.plot(xs[~impact], np.zeros((~impact).sum()), "x", color=colour, ms=9, label=f"{name}: no impact")
    ax.set_xlabel(key)
    ax.set_ylabel(f"{probe} impact pressure (Pa)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return fig


def impact_map(keys: list[str], probe: str, rows: list[dict], method: str):
    """Impact (filled), no impact (open) and failed (cross) over the first two varied keys."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    fig, ax = plt.subplots(figsize=(5.0, 4.0))
    kx, ky = keys[:2]
    for row in (r for r in rows if r["method"] == method):
        x, y = row[kx], row[ky]
        if row["status"] != "complete":
            ax.plot(x, y, "kx", ms=10)
        elif row.get(f"{probe}_impact") is True:
            ax.plot(x, y, "o", color="C3", ms=12)
            ax.annotate(f"{row[f'{probe}_peak_max']:.0f}", (x, y), textcoords="offset points", xytext=(0, 9),
                        ha="center", fontsize=7)
        else:
            ax.plot(x, y, "o", mfc="none", color="C0", ms=12)
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    ax.set_title(f"{method}: {probe} impact (filled, Pa), none (open), not complete (x)", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def write_html(path: Path, sweep, rows: list[dict]) -> None:
    """A self-contained page: figures as embedded PNGs, then the summary table."""
    keys = list(sweep.vary)
    methods = sorted({r["method"] for r in rows})
    parts = [f"<h1>Sweep of {html.escape(sweep.case_name)}</h1>",
             f"<p>{html.escape(sweep.description)}</p>" if sweep.description else "",
             "<p>Varied: " + "; ".join(f"<code>{html.escape(k)}</code> = {html.escape(str(v))}"
                                       for k, v in sweep.vary.items()) + ". Set: "
             + (html.escape(", ".join(f"{k}={v}" for k, v in sweep.set.items())) or "nothing")
             + ". Removed: " + (html.escape(", ".join(sweep.unset)) or "nothing")
             + f". Methods: {html.escape(', '.join(methods))}.</p>",
             f"<p>Impact: a cycle peak of the {SMOOTHING_MS:g} ms-smoothed pressure above the still-tank "
             f"pressure at the probe plus {IMPACT_FRACTION:g} &rho; g h. Representative peaks: the impacts of the "
             f"cycles after the first {SKIP_PERIODS:g} excitation period; bars: one standard deviation.</p>"]
    done = [r for r in rows if r["status"] == "complete"]
    for probe in _probes(rows):
        for key in keys:
            if not _numeric([r[key] for r in rows]):
                continue
            fig = peak_figure(key, [k for k in keys if k != key], probe, done)
            parts.append(f"<h2>{html.escape(probe)} against {html.escape(key)}</h2>"
                         f"<img src='data:image/png;base64,{_png(fig)}'>")
        if len(keys) >= 2:
            parts.append(f"<h2>{html.escape(probe)}: impact map</h2>")
            for method in methods:
                parts.append(f"<img src='data:image/png;base64,{_png(impact_map(keys, probe, rows, method))}'>")
    parts.append("<h2>Summary</h2>" + _table(rows))
    page = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>sweep</title><style>"
            "body{font-family:sans-serif;max-width:1100px;margin:auto} table{border-collapse:collapse;font-size:12px}"
            "td,th{border:1px solid #ccc;padding:2px 5px}</style></head><body>" + "".join(parts) + "</body></html>")
    from slosh.results import atomic_write_bytes  # noqa: PLC0415
    atomic_write_bytes(path, page.encode())


def _table(rows: list[dict]) -> str:
    columns: list[str] = []
    for row in rows:
        columns += [c for c in row if c not in columns]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_format(r.get(c, '')))}</td>" for c in columns) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"
