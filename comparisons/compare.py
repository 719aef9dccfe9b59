"""Scores of stored runs against a reference: the library behind ``slosh compare``.

:func:`score` reads nothing but the :class:`~slosh.results.RunResult` objects and the
reference it is given, and returns one plain dict (the ``--json`` output)::

    {"case": ..., "references": [{"label", "kind", "detail"}, ...],
     "settings": {"smoothing_ms", "threshold_fraction"},
     "reference": {"probes": {NAME: {"source", "peaks"}}, "gauges": {NAME: {"source", "period"}}},
     "methods": {LABEL: {"method", "path", "status", "wall_time_s", "resolution",
                         "probes": {NAME: {"peaks", "source", "relative_error", "series"}},
                         "gauges": {NAME: {"period", "source", "error", "period_relative_error"}},
                         "forces": {NAME: {"source", "max_abs", "max_abs_relative_error", "series",
                                           "forced"}},
                         "surge_front": {SERIES: {...}},
                         "records": {"release", "release_delay_s", "phases": {PHASE: {TARGET: {...}}}, ...},
                         "summary": {"error", "error_name"}}},
     "warnings": [...]}

Each probe and gauge is scored against the best reference that has it, in the order
given (``slosh verify``: the experiment, then linear theory for small amplitudes,
then the finest VOF run), and the entry names its ``source``.  An experiment with named
phases (a dam break's records) is also scored record by record on its own clock
(``records``), after one fitted release time where that clock does not start at the
release (``Experiment.release_known``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reference.experiments import Experiment, Series
from slosh.results import RunResult

from . import metrics
from .frames import column_heights, nearest_surfaces, surge_front_history

SMOOTHING_MS = 5.0  # sensor-like moving average on simulated pressures: the experiment's envelope window
THRESHOLD_FRACTION = 0.1  # an impact peak exceeds 10 % of the reference's largest pressure


@dataclass
class Reference:
    """A run or an experiment to score against, with why it was chosen."""

    label: str
    run: RunResult | None = None
    experiment: Experiment | None = None
    detail: str = ""

    @property
    def kind(self) -> str:
        if self.experiment is None:
            return "run"
        return "published simulation" if self.experiment.is_simulation else "experiment"

    @property
    def on_own_clock(self) -> bool:
        """An experiment whose clock does not start at the release: its records are
        scored after a fitted release time (``records``), not as probes and gauges
        on the simulation's clock."""
        return self.experiment is not None and not self.experiment.release_known

    def probe(self, name: str):
        """``(t, p, is_envelope)`` at probe ``name``, or None."""
        if self.on_own_clock:
            return None
        if self.experiment is not None:
            found = self.experiment.for_probe(name)
            return (found[0].x, found[0].y, found[0].is_envelope) if found else None
        if name in self.run.probes and self.run.probe_t.size:
            return self.run.probe_t, self.run.probes[name], False
        return None

    def gauge(self, name: str):
        if self.on_own_clock:
            return None
        if self.experiment is not None:
            found = self.experiment.for_gauge(name)
            return (found[0].x, found[0].y) if found else None
        if name in self.run.gauges and self.run.gauge_t.size:
            return self.run.gauge_t, self.run.gauges[name]
        return None

    def force(self, name: str):
        """``(t, F)`` of ``forces.csv`` column ``name`` (a run reference only), or None."""
        if self.run is None or name not in self.run.forces or self.run.force_t.size < 2:
            return None
        return self.run.force_t, self.run.forces[name]

    def surge_fronts(self) -> list[Series]:
        return self.experiment.of("surge_front", kind="experiment") if self.experiment is not None else []

    def profiles(self) -> list[Series]:
        return self.experiment.of("profile") if self.experiment is not None else []


# --------------------------------------------------------------------------- case facts
def case_dict(run: RunResult) -> dict:
    return run.manifest.get("case") or {}


def excitation_period(case: dict) -> float | None:
    """The forcing period (s): the motion's, the longest component's, a table's
    (:func:`slosh.motion.table_period`, unless the case gives ``motion.period``), else None."""
    motion = case.get("motion", {})
    if motion.get("kind") in ("surge", "sway", "heave", "roll", "pitch"):
        return motion.get("period")
    if motion.get("kind") == "combined" and motion.get("components"):
        return max(c["period"] for c in motion["components"])
    if motion.get("kind") == "table" and motion.get("file"):
        from slosh.motion import table_period  # noqa: PLC0415
        return motion.get("period") or table_period(motion["file"])
    return None


def cycle_period(case: dict) -> float:
    """The period that splits a record into impact cycles: the forcing period, else the
    first natural period (free sloshing), else the whole duration (a dam break)."""
    period = excitation_period(case)
    if period:
        return period
    if case.get("initial", {}).get("surface", "flat") != "flat" and "column" not in case.get("liquid", {}):
        from slosh.case import first_natural_period_of  # noqa: PLC0415
        return first_natural_period_of(case)
    return float(case.get("run", {}).get("duration", 1.0)) * 1.000001


def normalised_case(data: dict) -> dict:
    """A resolved case as stored in run.json, comparable across runs (JSON types, no
    source path)."""
    import json  # noqa: PLC0415
    data = json.loads(json.dumps(data, default=str))
    data.pop("source", None)
    return data


def resolution(run: RunResult) -> dict:
    """What sets the run's resolution, from its manifest."""
    case, m = case_dict(run), run.manifest
    out = {}
    if run.method == "mps":
        out["spacing_m"] = case.get("mps", {}).get("spacing")
    elif run.method == "vof":
        # the mesh's largest cell as planned (its cells are near, not at, the size asked
        # for: comparisons.openfoam.mesh.common_cell), else the size asked for
        planned = (m.get("openfoam") or {}).get("cell_size") or {}
        vof = case.get("vof", {})
        out["cell_size_m"] = (planned.get("max") or vof.get("cell_size") or m.get("cell_size")
                              or case.get("mps", {}).get("spacing"))
    stated = {**m.get("resolution", {}), **m} if isinstance(m.get("resolution"), dict) else m
    for key in ("particles", "n_particles", "cells", "n_cells", "modes", "n_modes"):
        value = stated.get(key)
        if isinstance(value, dict):  # counts by kind: keep the fluid and the total
            value = value.get("fluid", value.get("total"))
            key = f"fluid_{key}" if "fluid" in stated[key] else key
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out[key] = value
    return out


def resolution_size(run: RunResult) -> float:
    r = resolution(run)
    return r.get("cell_size_m") or r.get("spacing_m") or math.inf


def front_spacing(run: RunResult) -> float:
    """The length a surge front is measured with: the run's own particle spacing or
    cell size (the case's MPS spacing for a run that states neither)."""
    size = resolution_size(run)
    return size if math.isfinite(size) else case_dict(run).get("mps", {}).get("spacing", 0.01)


def run_labels(runs: list[RunResult]) -> list[str]:
    """``label`` of each run, made unique with the directory name where needed."""
    labels = [r.label for r in runs]
    return [f"{lab} ({Path(r.path).name})" if labels.count(lab) > 1 else lab for lab, r in zip(labels, runs)]


# --------------------------------------------------------------------------- scoring
def score(runs: list[RunResult], references: list[Reference], smoothing_ms: float = SMOOTHING_MS,
          threshold_fraction: float = THRESHOLD_FRACTION) -> dict:
    """Score every run against the first reference (in order) that has each quantity."""
    case = case_dict(runs[0]) if runs else {}
    warnings = [f"{r.path}: run of case {case_dict(r).get('name')!r}, not {case.get('name')!r}"
                for r in runs if case_dict(r).get("name") != case.get("name")]
    period = cycle_period(case) if case else 1.0
    probes = [p["name"] for p in case.get("probes", [])] or sorted({k for r in runs for k in r.probes})
    gauges = [g["name"] for g in case.get("gauges", [])] or sorted({k for r in runs for k in r.gauges})
    ref_probes = {name: _reference_peaks(name, references, period, smoothing_ms, threshold_fraction) for name in probes}
    ref_gauges = {name: _reference_gauge(name, references, case) for name in gauges}
    methods = {}
    for label, run in zip(run_labels(runs), runs):
        methods[label] = _score_run(run, references, ref_probes, ref_gauges, period, smoothing_ms, case)
    return {"case": case.get("name"), "references": [{"label": r.label, "kind": r.kind, "detail": r.detail}
                                                     for r in references],
            "settings": {"smoothing_ms": smoothing_ms, "threshold_fraction": threshold_fraction, "cycle_period_s": period},
            "reference": {"probes": {k: {"source": v[0].label, "peaks": v[1]} for k, v in ref_probes.items() if v},
                          "gauges": {k: {"source": v[0].label, "period": v[1]} for k, v in ref_gauges.items() if v}},
            "methods": methods, "warnings": warnings}


def _reference_peaks(name, references, period, smoothing_ms, threshold_fraction):
    for ref in references:
        found = ref.probe(name)
        if found is None or len(found[0]) < 2:
            continue
        t, p, envelope = found
        peaks = metrics.impact_peaks(t, p, period, threshold_fraction=threshold_fraction,
                                     smoothing_ms=0.0 if envelope else smoothing_ms)
        return ref, peaks
    return None


def _reference_gauge(name, references, case):
    for ref in references:
        found = ref.gauge(name)
        if found is not None and len(found[0]) > 4:
            return ref, _period(found[0], found[1], case)
    return None


def _period(t, eta, case) -> dict:
    try:
        return metrics.dominant_period(t, eta, excitation_period=excitation_period(case))
    except ValueError as exc:
        return {"error": str(exc)}


def _score_run(run, references, ref_probes, ref_gauges, period, smoothing_ms, case) -> dict:
    out = {"method": run.method, "path": str(run.path), "status": run.manifest.get("status"),
           "wall_time_s": run.manifest.get("wall_time_s"), "resolution": resolution(run),
           # MPS: the lowest mean n*/n0 where the kernel is whole (run.json), the liquid's volume
           "interior_number_density_min": (run.manifest.get("interior_number_density") or {}).get("min"),
           "probes": {}, "gauges": {}, "surge_front": {}}
    for name, ref in ref_probes.items():
        if name in run.probes and run.probe_t.size > 1:
            out["probes"][name] = _score_probe(run, name, ref, period, smoothing_ms)
    for name, ref in ref_gauges.items():
        if name in run.gauges and run.gauge_t.size > 4:
            out["gauges"][name] = _score_gauge(run, name, ref, case)
    out["forces"] = _score_forces(run, references, case, smoothing_ms)
    fronts = [s for r in references for s in r.surge_fronts()]
    if fronts:
        out["surge_front"] = _score_surge_front(run, fronts, case)
    shapes = [s for r in references for s in r.profiles()]
    if shapes:
        out["profiles"] = _score_profiles(run, shapes, case)
    phased = next((r.experiment for r in references if r.experiment is not None and r.experiment.phases), None)
    if phased is not None:
        out["records"] = _safe(_score_records, run, phased, smoothing_ms)
    out["summary"] = _summary(out)
    if not np.isfinite(out["summary"]["error"]) and any(_is_self(run, r) for r in references):
        out["summary"]["error_name"] = "the reference"
    return out


def _is_self(run, ref) -> bool:
    return ref.run is not None and Path(ref.run.path).resolve() == Path(run.path).resolve()


def _score_probe(run, name, ref, period, smoothing_ms) -> dict:
    t, p = run.probe_t, run.probes[name]
    if ref is None:
        return {"peaks": metrics.impact_peaks(t, p, period, smoothing_ms=smoothing_ms), "source": None}
    source, ref_peaks = ref
    peaks = metrics.impact_peaks(t, p, period, threshold=ref_peaks["threshold"], smoothing_ms=smoothing_ms,
                                 cycle_origin=ref_peaks["cycle_origin_s"])
    entry = {"peaks": peaks, "source": None if _is_self(run, source) else source.label}
    if entry["source"] is None:
        return entry
    entry["relative_error"] = _peak_errors(peaks, ref_peaks, float(np.max(t)))
    if source.kind == "run":
        rt, rp, _ = source.probe(name)
        entry["series"] = _safe(metrics.gauge_error, t, p, rt, rp, period)
    return entry


def _peak_errors(peaks: dict, ref: dict, t_end: float) -> dict:
    """Relative errors ``(method - reference) / reference`` of the peak statistics (and
    the time shift of each first impact, s, > 0 when the method's comes later) over
    the cycles that the run covers (entirely, or at least up to a tenth of a period past
    the reference's peak in that cycle), so that a run shorter than the experiment is
    compared on its own cycles only; and per cycle for the reference's first peaks."""
    def rel(a, b):
        return (a - b) / b if (b and np.isfinite(a) and np.isfinite(b)) else math.nan
    period, origin = ref["period_s"], ref["cycle_origin_s"]
    ref_time = dict(zip(ref["cycle_index"], ref["times_s"]))
    covered = {k for k in ref["cycle_index"] + peaks["cycle_index"]
               if origin + k * period <= t_end + 1e-9 or ref_time.get(k, math.inf) + 0.1 * period <= t_end}
    mine = dict(zip(peaks["cycle_index"], peaks["peaks"]))
    theirs = dict(zip(ref["cycle_index"], ref["peaks"]))
    a = metrics.peak_statistics([v for k, v in mine.items() if k in covered])
    b = metrics.peak_statistics([v for k, v in theirs.items() if k in covered])
    mine_time = dict(zip(peaks["cycle_index"], peaks["times_s"]))
    firsts = [k for k in ref["cycle_index"][:len(ref["first"])] if k in covered]
    return {"mean": rel(a["mean"], b["mean"]), "median": rel(a["median"], b["median"]), "max": rel(a["max"], b["max"]),
            "count": sum(k in covered for k in mine) - sum(k in covered for k in theirs),
            "first": [rel(mine.get(k, math.nan), theirs[k]) for k in firsts],
            "first_time_shift_s": [mine_time.get(k, math.nan) - ref_time[k] for k in firsts],
            "cycles": sorted(covered)}


def _score_gauge(run, name, ref, case) -> dict:
    t, eta = run.gauge_t, run.gauges[name]
    entry = {"period": _period(t, eta, case), "source": None}
    if ref is None or _is_self(run, ref[0]):
        return entry
    source, ref_period = ref
    rt, reta = source.gauge(name)
    entry["source"] = source.label
    entry["error"] = _safe(metrics.gauge_error, t, eta, rt, reta, excitation_period(case))
    mine, theirs = entry["period"].get("period_zero_crossing_s"), ref_period.get("period_zero_crossing_s")
    entry["period_relative_error"] = (mine - theirs) / theirs if mine and theirs and np.isfinite(mine * theirs) else math.nan
    return entry


def _score_forces(run, references, case, smoothing_ms: float = SMOOTHING_MS) -> dict:
    """Each ``forces.csv`` column against the first run reference that has it: the
    largest magnitude and its relative error, the series error
    (:func:`metrics.gauge_error`) and, under periodic forcing, the response at the
    forcing period (:func:`metrics.harmonic_error`: amplitude and lag) after the ramp
    and one period, with a free oscillation fitted beside it within 10 % of the first
    natural period where that is known and the forcing is more than 20 % from it.
    Both signals are first smoothed over ``smoothing_ms``, as the probe pressures are for their impact peaks (a load cell's
    bandwidth: an MPS run's per-step momentum changes spike by ten times the force
    around impacts)."""
    def smooth(t, f):          # a copy unsmoothed for smoothing_ms = 0 (moving_average)
        return metrics.moving_average(t, f, smoothing_ms / 1000.0)
    out = {}
    period = excitation_period(case)
    window = free = None
    if period:
        ramp = float(case.get("motion", {}).get("ramp", 0.0) or 0.0)
        window = (max(ramp, 1.0) * period, float(case.get("run", {}).get("duration", math.inf)))
        try:
            from slosh.case import first_natural_period_of  # noqa: PLC0415
            natural = first_natural_period_of(case)
            # a free period searched within 10 % of the natural one, unless the forcing
            # lies within 20 % of it: the two terms would then be nearly the same
            # function over a few periods, and the fit ill-posed
            free = None if 0.8 < period / natural < 1.2 else (0.9 * natural, 1.1 * natural)
        except Exception:  # noqa: BLE001  (obstacles, no depth: no free period to fit)
            free = None
    length = float(case.get("tank", {}).get("length", 1.0))
    for name in run.forces:
        t = run.force_t
        if t.size < 2:
            continue
        f = smooth(t, run.forces[name])
        entry = {"source": None, "max_abs": float(np.max(np.abs(f))), "smoothing_ms": smoothing_ms}
        ref = next((r for r in references if r.force(name) is not None), None)
        if ref is not None and not _is_self(run, ref):
            rt, rf = ref.force(name)
            rf = smooth(rt, rf)
            entry["source"] = ref.label
            ref_max = float(np.max(np.abs(rf)))
            # the reference's largest force (the weight, where it is included), and
            # times the tank's length for a moment: a column below 1e-6 of that is
            # round-off (a tank at rest's Fx), with no magnitude to relate to
            scale = max(float(np.max(np.abs(ref.run.forces[n]))) for n in ref.run.forces if n.startswith("F"))
            scale *= length if name.startswith("M") else 1.0
            significant = ref_max > 1e-6 * scale
            entry["max_abs_relative_error"] = entry["max_abs"] / ref_max - 1 if significant else math.nan
            series = _safe(metrics.gauge_error, t, f, rt, rf, period)
            if not significant or series.get("reference_rms_amplitude", 1.0) <= 1e-6 * scale:
                # a constant reference (the weight at rest) or a vanishing one: no
                # fluctuation to relate to
                series = {"error": "the reference does not vary"}
            entry["series"] = series
            if period and window[1] - window[0] >= 2 * period:
                entry["forced"] = _safe(metrics.harmonic_error, t, f, rt, rf, period, free, window)
        out[name] = entry
    return out


def _score_surge_front(run, fronts: list[Series], case) -> dict:
    t, z = surge_front_history(run.path, front_spacing(run))
    if t.size < 2:
        return {}
    length = case.get("tank", {}).get("length", math.inf)
    out = {}
    for series in fronts:
        before_wall = series.y < 0.95 * length  # the front stops at the far wall
        tb, zb = series.x[before_wall], series.y[before_wall]
        result = metrics.series_error(t, z, tb, zb)
        # the experiment's clock against the instant release: the delay that aligns the
        # fronts best, searched up to half the last point's time, and the error after it
        delayed = metrics.release_delay(t, z, tb, zb, max_delay=0.5 * float(tb.max())) if tb.size else {}
        out[series.name] = {**result, "label": series.label,
                            **{f"delayed_{k}": v for k, v in delayed.items() if k != "delay"},
                            "release_delay_s": delayed.get("delay", math.nan)}
    return out


def _score_records(run, experiment: Experiment, smoothing_ms: float) -> dict:
    """Transient records (a dam break's heights and wall pressures) of an experiment
    with named phases, each on the experiment's clock: the figures of every gauge and
    probe the run has (:func:`metrics.delayed_figures`; simulated pressures smoothed as
    for the impact peaks) over every phase and the whole record.

    One release time puts the run on that clock.  Where the clock does not start at the
    release (``release_known`` False: Zhou et al.) it is fitted to all the records
    together over the first phase (:func:`metrics.shared_release_delay`, up to half that
    phase's end); where it does (Buchner), it is 0, and the fitted one is reported
    beside it (``fitted_release_delay_s``) as a check of that clock."""
    records = {}
    for series in experiment.series.values():
        if series.quantity == "gauge" and series.target in run.gauges and run.gauge_t.size > 4:
            records[series.target] = (run.gauge_t, run.gauges[series.target], series.x, series.y)
        elif series.quantity == "pressure" and series.target in run.probes and run.probe_t.size > 4:
            p = metrics.moving_average(run.probe_t, run.probes[series.target], smoothing_ms / 1000.0)
            records[series.target] = (run.probe_t, p, series.x, series.y)
    if not records:
        return {}
    name, start, end = experiment.phases[0] if experiment.phases else ("whole record", 0.0, math.inf)
    window = None if math.isinf(end) else (start, end)
    max_delay = 0.5 * (end if window else max(float(s[2].max()) for s in records.values()))
    fit = metrics.shared_release_delay(records, max_delay=max_delay, window=window)
    delay = 0.0 if experiment.release_known else fit["delay"]
    phases = {}
    for phase, lo, hi in list(experiment.phases) + [("whole record", 0.0, math.inf)]:
        phases[phase] = {target: _safe(metrics.delayed_figures, *record, delay, None if math.isinf(hi) else (lo, hi))
                         for target, record in records.items()}
    first = [e["relative_rms"] for e in phases[name].values() if "relative_rms" in e]
    return {"release": "known" if experiment.release_known else "fitted", "release_delay_s": delay,
            "fitted_release_delay_s": fit["delay"], "at_bound": fit["at_bound"], "fitted_over": name,
            "misfit": float(np.sqrt(np.mean(np.square(first)))) if first else math.nan, "max_delay_s": max_delay,
            "phases": phases}


def _score_profiles(run, shapes: list[Series], case, stations: int = 60) -> dict:
    """Column heights of the particle frame nearest each published profile's instant
    against that profile, on ``stations`` points spanning it (empty strips count as
    dry, height 0, so a front that lags shows as an error)."""
    spacing = case.get("mps", {}).get("spacing", 0.01)
    frames = nearest_surfaces(run.path, [s.instant_s for s in shapes], tolerance=0.01)
    out = {}
    for series, frame in zip(shapes, frames):
        if frame is None or not frame.is_particles:
            continue
        x = np.linspace(series.x.min(), series.x.max(), stations)
        heights = np.nan_to_num(column_heights(frame, x, spacing), nan=0.0)
        out[series.name] = {**metrics.profile_error(x, heights, series.y, x_b=series.x), "instant_s": series.instant_s,
                            "frame_time_s": frame.time, "label": series.label}
    return out


def _safe(function, *args):
    try:
        return function(*args)
    except ValueError as exc:
        return {"error": str(exc)}


def _summary(entry: dict) -> dict:
    """One number per run for the wall-time-against-error figure, and what it is."""
    records = entry.get("records") or {}
    if np.isfinite(records.get("misfit", math.nan)):
        return {"error": records["misfit"], "error_name": "RMS over the records of the relative RMS misfit in the "
                f"{records['fitted_over']}" + (", after the fitted release time" if records["release"] == "fitted"
                                               else "")}
    for name, probe in entry["probes"].items():
        value = probe.get("relative_error", {}).get("mean", math.nan)
        if np.isfinite(value):
            return {"error": abs(value), "error_name": f"|rel. error of mean impact peak| at {name}"}
    values = [g["error"]["nrms"] for g in entry["gauges"].values() if "nrms" in g.get("error", {})]
    if values:
        return {"error": float(np.mean(values)), "error_name": "mean gauge NRMS"}
    values = [f["relative_rms"] for f in entry["surge_front"].values() if np.isfinite(f.get("relative_rms", math.nan))]
    if values:
        return {"error": float(np.mean(values)), "error_name": "relative RMS error of the surge front"}
    values = [f["relative_l2"] for f in entry.get("profiles", {}).values() if np.isfinite(f.get("relative_l2", math.nan))]
    if values:
        return {"error": float(np.mean(values)), "error_name": "mean relative L2 error of the surface profiles"}
    return {"error": math.nan, "error_name": "no reference"}


# --------------------------------------------------------------------------- choosing references
LINEAR_LIMIT = 0.1  # linear theory is trusted while the wall elevation it implies is < 10 % of the depth


LINEAR_DOFS = ("surge", "roll")  # the motions the linear forced response covers (and none: free sloshing)


def amplitude_parameter(case: dict) -> float:
    """Forcing strength ``epsilon`` = quasi-static elevation at the wall / depth: roll
    ``theta0 L / (2 h)``, surge ``A omega^2 L / (2 g h)``; for a table of surge and roll,
    the sum of both with the table's largest values and its period; free sloshing (no
    motion) the initial wave's amplitude / depth; inf for other motions."""
    motion, tank, liquid = case.get("motion", {}), case.get("tank", {}), case.get("liquid", {})
    if "column" in liquid:
        return math.inf
    depth = liquid.get("depth") or liquid.get("fill_ratio", 0) * tank.get("height", 0)
    length, amplitude = tank.get("length", 0), abs(motion.get("amplitude", 0))
    if motion.get("kind", "none") == "none":
        initial = case.get("initial", {})
        return abs(initial.get("amplitude", 0.0)) / depth if initial.get("surface", "flat") != "flat" else 0.0
    if motion.get("kind") == "roll":
        return amplitude * length / (2 * depth)
    if motion.get("kind") == "surge":
        omega = 2 * math.pi / motion["period"]
        return amplitude * omega ** 2 * length / (2 * liquid.get("gravity", 9.81) * depth)
    if motion.get("kind") == "table" and motion.get("file"):
        from slosh.motion import read_motion_table  # noqa: PLC0415
        table = read_motion_table(motion["file"])
        if set(table) - {"t", *LINEAR_DOFS}:
            return math.inf
        eps = float(np.abs(table["roll"]).max()) * length / (2 * depth) if "roll" in table else 0.0
        if "surge" in table:
            period = excitation_period(case)
            if not period:
                return math.inf
            eps += float(np.abs(table["surge"]).max()) * (2 * math.pi / period) ** 2 * length / (
                2 * liquid.get("gravity", 9.81) * depth)
        return eps
    return math.inf


def default_references(runs: list[RunResult], experiment: Experiment | None) -> list[Reference]:
    """Experiment, then linear theory for small amplitudes, then the finest VOF run."""
    refs = []
    if experiment is not None:
        refs.append(Reference(f"experiment:{experiment.id}", experiment=experiment, detail=experiment.citation))
    case = case_dict(runs[0]) if runs else {}
    eps = amplitude_parameter(case)
    for run in runs:
        if run.method == "linear" and eps < LINEAR_LIMIT:
            refs.append(Reference(run.label, run=run, detail=f"linear theory, small amplitude (epsilon = {eps:.3g})"))
            break
    vof = sorted((r for r in runs if r.method == "vof"), key=resolution_size)
    if vof:
        refs.append(Reference(run_labels(runs)[runs.index(vof[0])], run=vof[0],
                              detail=f"finest VOF run ({resolution_size(vof[0]):g} m cells)"))
    return refs


def to_jsonable(obj):
    """The score dict with NaN and infinities as None (strict JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
