"""The score tables of ``slosh compare`` and of the verify report, as rows of strings,
rendered as plain text, Markdown or HTML.  Built only from the dict of
:func:`comparisons.compare.score`."""
from __future__ import annotations

import html
import math
from dataclasses import dataclass, field


@dataclass
class Table:
    title: str
    header: list[str]
    rows: list[list[str]] = field(default_factory=list)
    note: str = ""


def fmt(value, digits: int = 4) -> str:
    """A number to ``digits`` significant figures; '-' for None/NaN."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {fmt(v)}" for k, v in value.items())
    return str(value)


def pct(value) -> str:
    """A relative error as a signed percentage."""
    if value is None or not math.isfinite(value):
        return "-"
    return f"{100 * value:+.1f} %"


def pct_abs(value) -> str:
    """A magnitude (RMS, maximum of |.|) as an unsigned percentage."""
    if value is None or not math.isfinite(value):
        return "-"
    return f"{100 * value:.1f} %"


def _signed(value) -> str:
    return f"{value:+.3f}" if value is not None and math.isfinite(value) else "-"


def _resolution(res: dict) -> str:
    parts = []
    for key, value in res.items():
        if key.endswith("_m") and value:
            parts.append(f"{key[:-2].replace('_', ' ')} {1000 * value:.3g} mm")
        elif isinstance(value, dict):
            parts.append(f"{key} " + "/".join(fmt(v) for v in value.values()))
        elif value is not None:
            parts.append(f"{key.removeprefix('n_').replace('_', ' ')} {fmt(value)}")
    return ", ".join(parts) or "-"


def runs_table(scores: dict) -> Table:
    table = Table("Runs: wall time, resolution and overall error",
                  ["method", "status", "wall time (s)", "resolution", "error", "error measure", "lowest interior n*/n0"],
                  note="lowest interior n*/n0 (MPS): the lowest over the steps of the mean n*/n0 of the fluid particles "
                       "with no free-surface particle within the small radius; 1: the liquid keeps its volume, 0.9: "
                       "it has grown by a ninth (run.json: interior_number_density).")
    for label, m in scores["methods"].items():
        summary = m.get("summary", {})
        density = m.get("interior_number_density_min")
        table.rows.append([label, str(m.get("status")), fmt(m.get("wall_time_s")), _resolution(m.get("resolution", {})),
                           fmt(summary.get("error"), 3), summary.get("error_name", ""),
                           "-" if density is None else f"{density:.3f}"])
    return table


def probe_table(scores: dict, name: str) -> Table:
    ref = scores["reference"]["probes"].get(name)
    settings = scores.get("settings", {})
    experiment = any(r["kind"] in ("experiment", "published simulation") for r in scores.get("references", []))
    note = (f"Largest pressure per cycle of {fmt(settings.get('cycle_period_s'))} s above the threshold; simulated "
            f"pressures smoothed over {fmt(settings.get('smoothing_ms'))} ms (a sensor)"
            + ("; reference data as published" if experiment else "")
            + ". Errors compare the cycles each run covers; the reference row shows its whole record.")
    table = Table(f"Probe {name}: impact peaks (Pa)", ["method", "against", "impacts", "mean", "median", "std", "max",
                                                      "err mean", "err median", "err max", "first impacts: rel. error",
                                                      "first impacts: time shift (s)"],
                  note=note)
    if ref:
        p = ref["peaks"]
        table.rows.append([f"{ref['source']} (reference)", "-", fmt(p["count"]), fmt(p["mean"]), fmt(p["median"]),
                           fmt(p["std"]), fmt(p["max"]), "", "", "", ", ".join(fmt(v) for v in p["first"]),
                           ", ".join(f"{v:.3f}" for v in p["times_s"][:len(p["first"])])])
        table.note += f" Threshold {fmt(p['threshold'])} Pa (10 % of the reference's largest)."
    for label, m in scores["methods"].items():
        entry = m["probes"].get(name)
        if not entry:
            continue
        p, err = entry["peaks"], entry.get("relative_error", {})
        table.rows.append([label, entry.get("source") or "-", fmt(p["count"]), fmt(p["mean"]), fmt(p["median"]),
                           fmt(p["std"]), fmt(p["max"]), pct(err.get("mean")), pct(err.get("median")),
                           pct(err.get("max")), ", ".join(pct(v) for v in err.get("first", [])) or "-",
                           ", ".join(_signed(v) for v in err.get("first_time_shift_s", [])) or "-"])
    return table


def gauge_table(scores: dict, name: str) -> Table:
    ref = scores["reference"]["gauges"].get(name)
    table = Table(f"Gauge {name}: period and error of the liquid height",
                  ["method", "against", "period, spectrum (s)", "period, zero crossings (s)", "NRMS", "lag (s)",
                   "lag (deg)", "amplitude ratio", "period error"],
                  note="NRMS: RMS difference / RMS amplitude of the reference; lag > 0: the method lags behind.")
    if ref:
        per = ref["period"]
        table.rows.append([f"{ref['source']} (reference)", "-", fmt(per.get("period_spectrum_s")),
                           fmt(per.get("period_zero_crossing_s")), "", "", "", "", ""])
    for label, m in scores["methods"].items():
        entry = m["gauges"].get(name)
        if not entry:
            continue
        per, err = entry["period"], entry.get("error", {})
        table.rows.append([label, entry.get("source") or "-", fmt(per.get("period_spectrum_s")),
                           fmt(per.get("period_zero_crossing_s")), fmt(err.get("nrms"), 3), fmt(err.get("phase_lag_s"), 3),
                           fmt(err.get("phase_lag_deg"), 3), fmt(err.get("amplitude_ratio"), 3),
                           pct(entry.get("period_relative_error"))])
    return table


def surge_front_table(scores: dict) -> Table | None:
    table = Table("Surge front against the experiment", ["method", "experiment", "points", "RMS difference (m)",
                                                         "relative RMS", "max relative", "release delay (ms)",
                                                         "delayed: relative RMS", "delayed: max relative"],
                  note="Delayed: the method's front started later by the release delay that aligns it best with "
                       "the experiment's points (the experiment's gate or diaphragm and its clock; the simulation "
                       "releases at once).")
    for label, m in scores["methods"].items():
        for name, e in m.get("surge_front", {}).items():
            delay = e.get("release_delay_s")
            table.rows.append([label, e.get("label", name), fmt(e.get("n_points")), fmt(e.get("rms_difference"), 3),
                               pct_abs(e.get("relative_rms")), pct_abs(e.get("max_relative")),
                               fmt(delay * 1e3 if delay is not None else None, 3)
                               + (" (end of range)" if e.get("delayed_at_bound") and delay else ""),
                               pct_abs(e.get("delayed_relative_rms")), pct_abs(e.get("delayed_max_relative"))])
    return table if table.rows else None


def records_table(scores: dict) -> Table | None:
    fitted = any((m.get("records") or {}).get("release") == "fitted" for m in scores["methods"].values())
    table = Table("Records against the reference data on their own clock"
                  + (", after the fitted release time" if fitted else ""),
                  ["method", "release (ms)", "fitted release (ms)", "phase", "record", "points", "RMS difference",
                   "relative RMS", "mean", "reference mean", "mean error", "peak", "reference peak", "peak error",
                   "peak time shift (s)", "rise time shift (s)"],
                  note=("The reference data's clock does not start at the release: one release time, fitted over the "
                        "first phase for all the records together (the RMS of their relative RMS misfits), puts each "
                        "run on that clock. " if fitted else
                        "The reference data's clock starts at the release; the release time fitted as if it did not is "
                        "shown as a check of that clock. ")
                       + "Means are time averages over the span of the reference's points; heights in m, pressures "
                         "in Pa (simulated pressures smoothed as for the impact peaks); rise: the first time a record "
                         "reaches a quarter of the reference's peak, > 0 when the method's comes later.")
    for label, m in scores["methods"].items():
        records = m.get("records") or {}
        delay, check = records.get("release_delay_s"), records.get("fitted_release_delay_s")
        for phase, rows in records.get("phases", {}).items():
            for target, e in rows.items():
                if "error" in e:
                    table.rows.append([label, "-", "-", phase, target, e["error"]] + [""] * 10)
                    continue
                table.rows.append([label, fmt(1e3 * delay, 3), fmt(1e3 * check, 3)
                                   + (" (end of range)" if records.get("at_bound") else ""),
                                   phase, target, fmt(e.get("n_points")), fmt(e.get("rms_difference"), 3),
                                   pct_abs(e.get("relative_rms")), fmt(e.get("mean"), 3), fmt(e.get("reference_mean"), 3),
                                   pct(e.get("mean_relative_error")), fmt(e.get("peak"), 3),
                                   fmt(e.get("reference_peak"), 3), pct(e.get("peak_relative_error")),
                                   _signed(e.get("peak_time_shift_s")), _signed(e.get("rise_time_shift_s"))])
    return table if table.rows else None


FORCE_UNITS = {"F": "N", "M": "N m"}


def force_table(scores: dict) -> Table | None:
    """The force and moment on the tank (``forces.csv``) of every run against its
    reference run."""
    table = Table("Force and moment on the tank", ["quantity", "method", "against", "largest magnitude", "its error",
                                                    "NRMS", "forced amplitude", "reference amplitude",
                                                    "amplitude error", "lag (deg)", "free period (s)"],
                  note="Forces in N, moments in N m about the motion's pivot, inertial axes, the weight included; "
                       "every series smoothed over the probes' smoothing window (a load cell). "
                       "Forced: the response at the forcing period, fitted after the ramp and one period with a free "
                       "oscillation at each run's own period beside it (within 10 % of the first natural period, where the forcing "
                       "is more than 20 % from it); "
                       "lag > 0: the method lags behind.")
    names = []
    for m in scores["methods"].values():
        names += [n for n in m.get("forces", {}) if n not in names]
    for name in names:
        for label, m in scores["methods"].items():
            e = m.get("forces", {}).get(name)
            if not e:
                continue
            forced = e.get("forced") or {}
            series = e.get("series") or {}
            table.rows.append([f"{name} ({FORCE_UNITS.get(name[0], '')})", label, e.get("source") or "-",
                               fmt(e.get("max_abs")), pct(e.get("max_abs_relative_error")),
                               fmt(series.get("nrms"), 3), fmt(forced.get("amplitude")),
                               fmt(forced.get("reference_amplitude")), pct(forced.get("amplitude_error")),
                               fmt(forced.get("phase_error_deg"), 3), fmt(forced.get("free_period_s"))])
    return table if table.rows else None


def profile_table(scores: dict) -> Table | None:
    table = Table("Free-surface profiles against the published shapes",
                  ["method", "profile", "frame t (s)", "L2 (m)", "relative L2", "max |difference| (m)"],
                  note="Column heights of the nearest particle frame on 60 stations spanning the published curve.")
    for label, m in scores["methods"].items():
        for name, e in m.get("profiles", {}).items():
            table.rows.append([label, e.get("label", name), fmt(e.get("frame_time_s")), fmt(e.get("l2"), 3),
                               pct_abs(e.get("relative_l2")), fmt(e.get("max_abs"), 3)])
    return table if table.rows else None


def score_tables(scores: dict) -> list[Table]:
    names = {n for m in scores["methods"].values() for n in m["probes"]} | set(scores["reference"]["probes"])
    gauges = {n for m in scores["methods"].values() for n in m["gauges"]} | set(scores["reference"]["gauges"])
    tables = [runs_table(scores)]
    tables += [probe_table(scores, n) for n in sorted(names)]
    tables += [gauge_table(scores, n) for n in sorted(gauges)]
    extra = [force_table(scores), surge_front_table(scores), records_table(scores), profile_table(scores)]
    return tables + [t for t in extra if t is not None]


# --------------------------------------------------------------------------- rendering
def to_text(table: Table) -> str:
    widths = [max(len(h), *(len(r[k]) for r in table.rows)) if table.rows else len(h)
              for k, h in enumerate(table.header)]
    line = "  ".join(h.ljust(w) for h, w in zip(table.header, widths))
    out = [table.title, line, "-" * len(line)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in table.rows]
    if table.note:
        out.append(table.note)
    return "\n".join(out)


def to_markdown(table: Table) -> str:
    def cell(text):
        return text.replace("|", "\\|")
    out = [f"### {table.title}", "", "| " + " | ".join(cell(h) for h in table.header) + " |",
           "|" + "|".join("---" for _ in table.header) + "|"]
    out += ["| " + " | ".join(cell(c) for c in r) + " |" for r in table.rows]
    if table.note:
        out += ["", table.note]
    return "\n".join(out)


def to_html(table: Table) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in table.header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in table.rows)
    note = f"<p class='note'>{html.escape(table.note)}</p>" if table.note else ""
    return (f"<h3>{html.escape(table.title)}</h3><table class='scores'><thead><tr>{head}</tr></thead>"
            f"<tbody>{body}</tbody></table>{note}")
