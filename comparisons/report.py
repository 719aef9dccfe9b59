"""The verify report: ``DIR/report.html`` (self-contained: images embedded as base64
PNG, opens in any browser) and ``DIR/report.md`` (figures under ``DIR/figures/``).

:func:`build_report` reads only what is stored in ``DIR`` (one run directory per
method, ``DIR/verify.json`` with the notes of the last verify) and the packaged
experimental data, so a report can be rebuilt without rerunning anything.
"""
from __future__ import annotations

import base64
import dataclasses
import datetime as _dt
import html
import json
import logging
import math
from pathlib import Path

from reference import experiments
from slosh.results import load_run, write_json

from . import compare, figures, tables
from .frames import frame_times, nearest_surfaces, surge_front_history
from .snapshots import choose_instants, snapshot_figure

log = logging.getLogger(__name__)

METHOD_ORDER = ("mps", "vof", "linear")
NOTES = "verify.json"

CSS = """body{font-family:system-ui,sans-serif;max-width:1200px;margin:1em auto;padding:0 1em;color:#222}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;margin-top:1.6em}h3{font-size:1.05em}
img{max-width:100%;height:auto;display:block;margin:.5em 0}
table.scores{border-collapse:collapse;font-size:.85em;margin:.4em 0}
table.scores th,table.scores td{border:1px solid #bbb;padding:3px 7px;text-align:right}
table.scores th{background:#eef}table.scores td:first-child{text-align:left}
.note{color:#555;font-size:.85em}code{background:#f4f4f4;padding:0 3px}"""

# Sets data-images="loaded/total" and data-errors on <body> once the page has loaded,
# so that a headless browser can check the figures decode (tests/test_verify.py).
CHECK_SCRIPT = """<script>
var slosh_errors = 0; window.addEventListener('error', function () { slosh_errors += 1; });
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images', ok + '/' + imgs.length);
  document.body.setAttribute('data-errors', String(slosh_errors));
});
</script>"""


def run_dirs(out: Path) -> list[Path]:
    """The method run directories stored in ``out`` (those with a run.json)."""
    known = [out / m for m in METHOD_ORDER if (out / m / "run.json").exists()]
    others = sorted(p.parent for p in out.glob("*/run.json") if p.parent not in known)
    return known + others


class Report:
    """Sections collected once, written as HTML and Markdown."""

    def __init__(self, out: Path):
        self.out, self.html, self.md = out, [], []
        (out / "figures").mkdir(parents=True, exist_ok=True)

    def heading(self, text: str, level: int = 2) -> None:
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")
        self.md += ["", "#" * level + " " + text, ""]

    def para(self, text: str, css: str = "") -> None:
        self.html.append(f"<p{' class=' + repr(css) if css else ''}>{html.escape(text)}</p>")
        self.md += [text, ""]

    def items(self, lines: list[str]) -> None:
        self.html.append("<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in lines) + "</ul>")
        self.md += [f"- {s}" for s in lines] + [""]

    def figure(self, name: str, data: bytes, caption: str) -> None:
        (self.out / "figures" / f"{name}.png").write_bytes(data)
        encoded = base64.b64encode(data).decode()
        self.html.append(f"<figure><img alt='{html.escape(caption, quote=True)}' "
                         f"src='data:image/png;base64,{encoded}'><figcaption class='note'>"
                         f"{html.escape(caption)}</figcaption></figure>")
        self.md += [f"![{caption}](figures/{name}.png)", "", f"*{caption}*", ""]

    def table(self, table: tables.Table) -> None:
        self.html.append(tables.to_html(table))
        self.md += [tables.to_markdown(table), ""]

    def write(self, title: str) -> tuple[Path, Path]:
        page = (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
                f"<style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>{''.join(self.html)}"
                f"{CHECK_SCRIPT}</body></html>")
        html_path, md_path = self.out / "report.html", self.out / "report.md"
        html_path.write_text(page)
        md_path.write_text(f"# {title}\n" + "\n".join(self.md) + "\n")
        return html_path, md_path


def build_report(out: str | Path, case, prefer_pyvista: bool = True) -> dict:
    """Score the runs stored in ``out`` and write the report; returns the scores."""
    out = Path(out)
    notes = json.loads((out / NOTES).read_text()) if (out / NOTES).exists() else {}
    stored = [load_run(p) for p in run_dirs(out)]
    wanted = compare.normalised_case(case.to_dict())
    runs = [r for r in stored if compare.normalised_case(compare.case_dict(r)) == wanted]
    notes = {**notes, "stale": [str(r.path) for r in stored if r not in runs]}
    experiment = experiments.resolve(case.reference)
    scores = compare.score(runs, compare.default_references(runs, experiment)) if runs else _empty(case)
    write_json(out / "scores.json", compare.to_jsonable(scores))
    labels = compare.run_labels(runs)
    rep = Report(out)
    rep.para(case.description)
    _runs_section(rep, case, runs, labels, notes, scores)
    rep.heading("The case")
    rep.figure("case", figures.case_figure(case), "Tank section (tank frame) with liquid at rest, probes (red) "
               "and gauges (green dashed).")
    _modes_section(rep, case)
    rep.heading("Scores")
    for table in tables.score_tables(scores):
        rep.table(table)
    _series_sections(rep, case, runs, labels, experiment, scores)
    _snapshot_section(rep, case, runs, labels, scores, prefer_pyvista)
    rep.heading("Wall time against error")
    rep.figure("cost", figures.cost_figure(scores), "Each method's wall time (log scale) against its error "
               "(the measure named in the title).")
    _provenance(rep, runs, labels)
    rep.write(f"slosh verify: {case.name}")
    return scores


def _empty(case) -> dict:
    return {"case": case.name, "references": [], "settings": {}, "reference": {"probes": {}, "gauges": {}},
            "methods": {}, "warnings": []}


def _runs_section(rep, case, runs, labels, notes, scores) -> None:
    rep.heading("Methods")
    lines = [f"{m}: {text}" for m, text in notes.get("methods", {}).items()]
    lines += [f"{lab}: status {r.manifest.get('status')}, wall time {tables.fmt(r.manifest.get('wall_time_s'))} s, "
              f"{r.path}" for lab, r in zip(labels, runs) if lab not in notes.get("methods", {})]
    rep.items(lines or ["no runs stored"])
    refs = [f"{r['label']} ({r['detail']})" for r in scores["references"]]
    rep.para("References, in order of preference for each probe and gauge: " + ("; ".join(refs) or
             "none (statistics only)") + ".")
    if notes.get("overrides"):
        rep.para("Case overrides: " + ", ".join(notes["overrides"]) + (" (--quick)" if notes.get("quick") else ""))
    for warning in scores.get("warnings", []):
        rep.para(f"Warning: {warning}", "note")
    if notes.get("stale"):
        rep.para("Not shown (runs of another setup of the case): " + ", ".join(notes["stale"]), "note")


def mode_list(case) -> tuple[list[dict], str]:
    """Natural modes from :mod:`reference.modes` when importable, else the closed form
    for rectangles ``omega_n^2 = g k_n tanh(k_n h)``, ``k_n = n pi / L``."""
    if case.liquid.column is not None:
        return [], "a dam break has no still-water level, so no natural modes"
    try:
        from reference import modes as modes_module  # noqa: PLC0415  (written alongside)
        ms = modes_module.case_modes(case, n=6)
        out = [{**m.summary(), "eta_x": m.eta_x if getattr(m.eta_x, "ndim", 2) == 1 else None,
                "eta": m.eta if getattr(m.eta_x, "ndim", 2) == 1 else None} for m in ms.modes]
        return out, "reference.modes, finite elements"
    except Exception as exc:  # noqa: BLE001  (absent or failing module: fall back, and say why)
        reason = f"reference.modes unavailable ({type(exc).__name__}: {exc})"
    if case.tank.baffles or case.tank.chamfers or case.tank.obstacles:
        return [], reason + "; no closed form for a tank with baffles, chamfers or obstacles"
    g, h, L = case.liquid.gravity, case.depth, case.tank.length
    out = []
    for n in range(1, 7):
        k = n * math.pi / L
        omega = math.sqrt(g * k * math.tanh(k * h))
        out.append({"n": n, "omega": omega, "period": 2 * math.pi / omega,
                    "symmetry": "antisymmetric" if n % 2 else "symmetric",
                    "excited": bool(n % 2) if case.motion.kind in ("surge", "roll") else None})
    return out, reason + "; closed form for a rectangle"


def _modes_section(rep, case) -> None:
    rep.heading("Natural modes and the excitation")
    modes, source = mode_list(case)
    if not modes:
        rep.para(source.capitalize() + ".")
        return
    period = compare.excitation_period(case.to_dict())
    rep.figure("modes", figures.modes_figure(modes, period, source.split(";")[-1].strip()),
               f"Natural frequencies ({source}) and the excitation frequency.")
    table = tables.Table("Natural modes", ["mode", "omega (rad/s)", "period (s)", "symmetry", "excited", "T_exc / T_n"])
    for m in modes:
        table.rows.append([str(m["n"]), tables.fmt(m["omega"]), tables.fmt(m["period"]), str(m.get("symmetry")),
                           str(m.get("excited")), tables.fmt(period / m["period"], 3) if period else "-"])
    rep.table(table)
    if period:
        below = [m for m in modes if m["period"] > period]
        where = (f"between mode {below[-1]['n']} (T = {below[-1]['period']:.4g} s) and the next" if below
                 else "above the first natural frequency")
        rep.para(f"The excitation period {period:.4g} s is {period / modes[0]['period']:.3g} T1; its frequency lies "
                 f"{where}.")


def _release_shift(experiment, labels, scores) -> tuple[float, str]:
    """For an experiment whose clock does not start at the release: the first run's
    fitted release time (s), by which its records are drawn earlier, and a caption
    phrase; else (0, "")."""
    if experiment is None or experiment.release_known:
        return 0.0, ""
    for label in labels:
        delay = (scores["methods"].get(label, {}).get("records") or {}).get("release_delay_s")
        if delay is not None and math.isfinite(delay):
            return delay, (f"; the experiment drawn {1e3 * delay:.1f} ms earlier, on {label}'s clock (its fitted "
                           "release time: the experiment's clock does not start at the release)")
    return 0.0, ""


def _series_sections(rep, case, runs, labels, experiment, scores) -> None:
    shift, shifted = _release_shift(experiment, labels, scores)

    def drawn(series):
        return dataclasses.replace(series, x=series.x - shift) if shift else series
    if case.probes:
        rep.heading("Pressure at the probes")
    for probe in case.probes:
        found = experiment.for_probe(probe.name) if experiment else []
        rep.figure(f"probe_{probe.name}", figures.probe_figure(probe.name, runs, labels,
                                                               drawn(found[0]) if found else None, scores),
                   f"Pressure at {probe.name} (x = {probe.x:g}, y = {probe.y:g} m): methods"
                   + ((" and the experiment (grey band: its min/max envelope)" if found[0].is_envelope
                       else " and the experiment (dots)") if found else "")
                   + "; triangles: impact peaks per cycle" + (shifted if found else "") + ".")
    if case.gauges:
        rep.heading("Wave gauges")
    for gauge in case.gauges:
        found = experiment.for_gauge(gauge.name) if experiment else []
        rep.figure(f"gauge_{gauge.name}", figures.gauge_figure(gauge.name, runs, labels, scores,
                                                               drawn(found[0]) if found else None),
                   f"Liquid column height at {gauge.name} (x = {gauge.x:g} m)"
                   + ("; dots: the experiment" + shifted if found else "") + ".")
    if any(run.force_t.size for run in runs):
        rep.heading("Force and moment on the tank")
        rep.figure("forces", figures.force_figure(runs, labels, scores),
                   "The force and the moment about the pivot that the tank's contents exert on the tank (inertial "
                   "axes; MPS: the liquid's momentum balance, each sample the mean over its interval; VOF: pressure "
                   "and viscous stress over the walls; linear: the linear pressure over the mean wetted walls), "
                   "smoothed as the probe pressures are.")
    fronts = experiment.of("surge_front") if experiment else []
    if fronts:
        histories, delays = {}, {}
        first = next((s.name for s in fronts if s.kind == "experiment"), None)
        for label, run in zip(labels, runs):
            t, z = surge_front_history(run.path, compare.front_spacing(run))
            if t.size:
                histories[label] = (run.method, t, z)
                delay = scores["methods"].get(label, {}).get("surge_front", {}).get(first, {}).get("release_delay_s")
                if delay is not None and math.isfinite(delay) and delay > 0:
                    delays[label] = delay
        rep.heading("Surge front")
        rep.figure("surge_front", figures.surge_front_figure(histories, fronts, delays),
                   "Leading edge of the surge on the floor: particle frames and VOF interfaces against the published data"
                   + ("; dashed: each front started later by its fitted release delay against the first experiment "
                      "series (the surge-front table)" if delays else "") + ".")


def _snapshot_section(rep, case, runs, labels, scores, prefer_pyvista) -> None:
    rep.heading("Free-surface snapshots")
    with_frames = [(lab, r) for lab, r in zip(labels, runs) if r.method in ("mps", "vof")]
    mps = [r for _, r in with_frames if r.method == "mps"]
    if not with_frames:
        rep.para("No MPS or VOF snapshots to show.")
        return
    ref = next(iter(scores["reference"]["probes"].values()), {}).get("peaks", {})
    times = frame_times(mps[0].path) if mps else frame_times(with_frames[0][1].path)
    instants = choose_instants(case.run.duration, ref.get("times_s", []), times)
    columns = {lab: nearest_surfaces(r.path, instants) for lab, r in with_frames}
    if all(f is None for frames in columns.values() for f in frames):
        rep.para("The runs stored no frames (frames.pvd) or interfaces to show.")
        return
    # 3D: each run's slice at mid-width, 0.6 of its own spacing or cell size either side
    sizes = {lab: compare.resolution(r) for lab, r in with_frames}
    slabs = {lab: 0.6 * (size.get("spacing_m") or size.get("cell_size_m") or case.mps.spacing)
             for lab, size in sizes.items()}
    data, note = snapshot_figure(case, instants, columns, prefer_pyvista=prefer_pyvista, slabs=slabs)
    where = (f" 3D: the slice at mid-width (z = {case.tank.width / 2:g} m), the points within 0.6 of each run's "
             "spacing or cell size of it." if case.dimension == 3 else "")
    rep.figure("snapshots", data, "MPS particles (coloured by pressure) and the VOF alpha = 0.5 interface at the "
               "same instants, inertial frame." + where + " " + note + ".")
    rep.para(f"Renderer: {note}.", "note")


def _provenance(rep, runs, labels) -> None:
    rep.heading("Provenance")
    lines = []
    for lab, r in zip(labels, runs):
        v = r.manifest.get("versions", {})
        lines.append(f"{lab}: {r.path}; " + ", ".join(f"{k} {val}" for k, val in v.items() if k != "platform"))
    lines.append(f"report written {_dt.datetime.now().isoformat(timespec='seconds')} from stored results only")
    rep.items(lines)
