"""Figures of the verify report (matplotlib, Agg backend), each returned as PNG bytes.

Every function draws from stored results only: the case, loaded runs
(:class:`~slosh.results.RunResult`), experiment series and the score dict.
Free-surface snapshots are in :mod:`comparisons.snapshots`.
"""
from __future__ import annotations

import io
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from slosh.geometry import baffle_rectangle  # noqa: E402

from . import metrics  # noqa: E402

COLOURS = {"mps": "tab:blue", "vof": "tab:orange", "linear": "tab:green"}
EXPERIMENT = "0.35"


def colour(method: str, k: int = 0) -> str:
    return COLOURS.get(method, f"C{(k + 3) % 10}")


def png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


# --------------------------------------------------------------------------- the case
def tank_outline(tank) -> np.ndarray:
    """Corners of the tank section (tank frame, m), chamfers cut, counter-clockwise."""
    L, H = tank.length, tank.height
    cut = {c.corner: c for c in tank.chamfers}
    points = []
    for corner, (x, y), (dx, dy) in (("bottom-left", (0, 0), (1, 1)), ("bottom-right", (L, 0), (-1, 1)),
                                     ("top-right", (L, H), (-1, -1)), ("top-left", (0, H), (1, -1))):
        c = cut.get(corner)
        if c is None:
            points.append((x, y))
            continue
        along_x, along_y = (x + dx * c.horizontal, y), (x, y + dy * c.vertical)
        on_floor_or_roof_first = corner in ("bottom-right", "top-left")
        points += [along_x, along_y] if on_floor_or_roof_first else [along_y, along_x]
    return np.array(points, dtype=float)


def _liquid_polygon(case) -> np.ndarray:
    tank = case.tank
    if case.liquid.column is not None:
        w, h = case.liquid.column.width, case.liquid.column.height
        return np.array([(0, 0), (w, 0), (w, h), (0, h)], dtype=float)
    x = np.linspace(0, tank.length, 200)
    a = case.initial.amplitude
    eta = case.depth + (a * np.cos(np.pi * x / tank.length) if case.initial.surface == "cosine" else
                        a * (1 - 2 * x / tank.length) if case.initial.surface == "tilt" else 0 * x)
    return np.vstack([[(tank.length, 0), (0, 0)], np.column_stack([x, eta])])


def case_figure(case) -> bytes:
    """The tank section with its liquid, baffles, obstacles (grey), probes (dots) and
    gauges (dashed)."""
    tank = case.tank
    fig, ax = plt.subplots(figsize=(7.5, 7.5 * min(tank.height / tank.length, 0.9) + 0.6))
    outline = tank_outline(tank)
    (liquid,) = ax.fill(*_liquid_polygon(case).T, color="#9ecae1", alpha=0.8, lw=0, label="liquid at rest")
    liquid.set_clip_path(Polygon(outline, closed=True, transform=ax.transData))  # chamfered corners stay dry
    ax.plot(*np.vstack([outline, outline[:1]]).T, color="k", lw=2)
    for b in tank.baffles:
        x0, x1, y0, y1 = baffle_rectangle(b, tank)
        ax.fill([x0, x1, x1, x0], [y0, y0, y1, y1], color="k") if x1 - x0 > 0 and y1 - y0 > 0 else \
            ax.plot([x0, x1], [y0, y1], color="k", lw=3)
    for o in tank.obstacles:
        (x0, x1), (y0, y1) = o.bounds(tank)[:2]
        ax.fill([x0, x1, x1, x0], [y0, y0, y1, y1], color="0.35", label=None)
    for g in case.gauges:
        ax.axvline(g.x, color="tab:green", ls="--", lw=1)
        ax.annotate(g.name, (g.x, tank.height), xytext=(2, -12), textcoords="offset points", color="tab:green",
                    fontsize=8)
    for p in case.probes:
        ax.plot(p.x, p.y, "o", color="tab:red", ms=7, zorder=5)
        ax.annotate(p.name, (p.x, p.y), xytext=(6, 4), textcoords="offset points", color="tab:red", fontsize=9)
    if case.motion.kind in ("roll", "pitch", "combined"):
        ax.plot(*case.pivot[:2], "+", color="k", ms=12, mew=2)
        ax.annotate("pivot", case.pivot[:2], xytext=(6, 6), textcoords="offset points", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{case.name}: {tank.length:g} x {tank.height:g} m, {motion_text(case)}", fontsize=10)
    ax.margins(0.04)
    return png(fig)


def motion_text(case) -> str:
    m = case.motion
    if m.kind in ("surge", "sway", "heave"):
        return f"{m.kind} {m.amplitude:g} m, T = {m.period:.4g} s"
    if m.kind in ("roll", "pitch"):
        return f"{m.kind} {math.degrees(m.amplitude):.3g} deg, T = {m.period:.4g} s"
    if m.kind == "combined":
        return "combined " + ", ".join(f"{c.kind} T = {c.period:.3g} s" for c in m.components)
    return "no motion" if m.kind == "none" else f"{m.kind} motion"


def modes_figure(modes: list[dict], excitation_period: float | None, source: str) -> bytes:
    """Natural frequencies (stems, filled when the motion excites the mode) with the
    excitation frequency, and the free-surface shapes of the first modes."""
    with_shapes = any(m.get("eta") is not None for m in modes)
    fig, axes = plt.subplots(1, 2 if with_shapes else 1, figsize=(10 if with_shapes else 6, 3.2), squeeze=False)
    ax = axes[0, 0]
    for m in modes:
        filled = m.get("excited") is not False
        ax.vlines(m["omega"], 0, 1, color="tab:blue" if filled else "0.6", lw=2)
        ax.plot(m["omega"], 1, "o", color="tab:blue" if filled else "0.6", mfc=None if filled else "white")
        ax.annotate(f"{m['n']}: T={m['period']:.3g} s", (m["omega"], 1), xytext=(3, 3), textcoords="offset points",
                    fontsize=7, rotation=45)
    if excitation_period:
        omega = 2 * math.pi / excitation_period
        ax.axvline(omega, color="tab:red", lw=2, ls="--")
        ax.annotate(f"excitation\nT={excitation_period:.4g} s", (omega, 0.5), xytext=(4, 0),
                    textcoords="offset points", color="tab:red", fontsize=8)
    ax.set_ylim(0, 1.5)
    ax.set_yticks([])
    ax.set_xlabel("omega (rad/s)")
    ax.set_title(f"natural modes ({source}); hollow: not excited", fontsize=9)
    if with_shapes:
        for m in modes[:4]:
            if m.get("eta") is not None:
                axes[0, 1].plot(m["eta_x"], m["eta"], label=f"mode {m['n']} ({m.get('symmetry', '')})")
        axes[0, 1].set_xlabel("x (m)")
        axes[0, 1].set_ylabel("eta_n / max|eta_n|")
        axes[0, 1].legend(fontsize=7)
    return png(fig)


# --------------------------------------------------------------------------- time series
def probe_figure(name: str, runs: list, labels: list[str], experiment_series, scores: dict) -> bytes:
    """Pressure at probe ``name``: every method and the experiment (its envelope in grey),
    the impact peaks marked, and zooms on the first reference impacts."""
    ref = scores["reference"]["probes"].get(name, {}).get("peaks")
    ends = [float(r.probe_t[-1]) for r in runs if name in r.probes and r.probe_t.size]
    zooms = [t for t in (ref["times_s"] if ref else []) if not ends or t <= max(ends)][:4]
    windows = _zoom_windows(name, ref, zooms, labels, scores)
    fig = plt.figure(figsize=(11, 6.2 if zooms else 3.6))
    grid = fig.add_gridspec(2 if zooms else 1, max(len(zooms), 1), height_ratios=[1.3, 1] if zooms else [1])
    main = fig.add_subplot(grid[0, :])
    axes = [main] + [fig.add_subplot(grid[1, k]) for k in range(len(zooms))]
    smoothing = scores["settings"].get("smoothing_ms", 0.0)
    for ax in axes:
        if experiment_series is not None:
            s = experiment_series
            if s.is_envelope:
                ax.fill_between(*_envelope_band(s), color=EXPERIMENT, alpha=0.45, lw=0, label=f"{s.label}")
            else:
                ax.plot(s.x, s.y, "k.", ms=4, label=s.label)
        for k, (run, label) in enumerate(zip(runs, labels)):
            if name in run.probes and run.probe_t.size:
                shown = metrics.moving_average(run.probe_t, run.probes[name], smoothing / 1000.0)
                ax.plot(run.probe_t, shown, color=colour(run.method, k), lw=0.8, label=f"{label} ({smoothing:g} ms avg)")
                peaks = scores["methods"].get(label, {}).get("probes", {}).get(name, {}).get("peaks")
                if peaks and ax is main:
                    ax.plot(peaks["times_s"], peaks["peaks"], "v", color=colour(run.method, k), ms=6)
    if ref:
        main.plot(ref["times_s"], ref["peaks"], "kv", ms=7, mfc="none", label="reference impacts")
    for ax, t0, (lo, hi) in zip(axes[1:], zooms, windows):
        ax.set_xlim(lo, hi)
        ax.set_title(f"reference impact at {t0:.3f} s", fontsize=8)
        ax.tick_params(labelsize=7)
    main.set_xlabel("t (s)")
    main.set_ylabel("gauge pressure (Pa)")
    main.set_title(f"probe {name}", fontsize=10)
    main.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return png(fig)


def _zoom_windows(name, ref, zooms, labels, scores) -> list[tuple[float, float]]:
    """Time windows around each reference impact that also hold the methods' peaks of
    the same cycle (a method whose impacts come early or late stays in view)."""
    out = []
    for t0 in zooms:
        cycle = ref["cycle_index"][ref["times_s"].index(t0)]
        times = [t0]
        for label in labels:
            peaks = scores["methods"].get(label, {}).get("probes", {}).get(name, {}).get("peaks")
            if peaks and cycle in peaks["cycle_index"]:
                times.append(peaks["times_s"][peaks["cycle_index"].index(cycle)])
        out.append((min(times) - 0.08, max(times) + 0.12))
    return out


def _envelope_band(series):
    """Upper and lower envelope on one common time axis for ``fill_between``."""
    order_u, order_l = np.argsort(series.x, kind="stable"), np.argsort(series.lower_x, kind="stable")
    t = np.union1d(series.x, series.lower_x)
    return t, np.interp(t, series.lower_x[order_l], series.lower_y[order_l]), \
        np.interp(t, series.x[order_u], series.y[order_u])


def gauge_figure(name: str, runs: list, labels: list[str], scores: dict, experiment_series=None) -> bytes:
    fig, ax = plt.subplots(figsize=(11, 3.2))
    source = scores["reference"]["gauges"].get(name, {}).get("source")
    if experiment_series is not None:
        ax.plot(experiment_series.x, experiment_series.y, "k.-", ms=3, lw=0.6, label=experiment_series.label)
    for k, (run, label) in enumerate(zip(runs, labels)):
        if name in run.gauges and run.gauge_t.size:
            ax.plot(run.gauge_t, run.gauges[name], color=colour(run.method, k), lw=1.6 if label == source else 1.0,
                    label=label + (" (reference)" if label == source else ""))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("liquid height (m)")
    ax.set_title(f"gauge {name}", fontsize=10)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return png(fig)


def force_figure(runs: list, labels: list[str], scores: dict) -> bytes:
    """The horizontal force and the moment about the pivot (``forces.csv``) of every
    run that wrote them, one panel each (2D: ``Fx`` and ``Mz``; 3D: ``Fx``, ``Fz``,
    ``Mx``, ``Mz``), smoothed as the probe pressures are."""
    names = [n for n in ("Fx", "Fz", "Mx", "Mz") if any(n in r.forces and r.force_t.size for r in runs)]
    smoothing = scores["settings"].get("smoothing_ms", 0.0)
    fig, axes = plt.subplots(len(names), 1, figsize=(11, 2.6 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        source = next((m.get("forces", {}).get(name, {}).get("source") for m in scores["methods"].values()
                       if m.get("forces", {}).get(name, {}).get("source")), None)
        for k, (run, label) in enumerate(zip(runs, labels)):
            if name in run.forces and run.force_t.size:
                shown = metrics.moving_average(run.force_t, run.forces[name], smoothing / 1000.0)
                ax.plot(run.force_t, shown, color=colour(run.method, k), lw=1.6 if label == source else 0.9,
                        label=label + (" (reference)" if label == source else "") + f" ({smoothing:g} ms avg)")
        ax.set_ylabel(f"{name} ({'N' if name[0] == 'F' else 'N m'})")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("t (s)")
    return png(fig)


def surge_front_figure(histories: dict, fronts: list, delays: dict | None = None) -> bytes:
    """Surge front Z(t) of every run with snapshots (particles or VOF interfaces), against the experiment;
    dashed, a run's front started later by its release delay (``delays``: label -> s)."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for k, (label, (method, t, z)) in enumerate(histories.items()):
        ax.plot(t, z, color=colour(method, k), label=label)
        delay = (delays or {}).get(label)
        if delay:
            ax.plot(np.r_[0.0, t + delay], np.r_[z[0], z], "--", color=colour(method, k), lw=1,
                    label=f"{label}, {1e3 * delay:.1f} ms later")
    for k, s in enumerate(fronts):
        ax.plot(s.x, s.y, "os^"[k % 3], color="k" if s.kind == "experiment" else "0.5", mfc="none", label=s.label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("surge front Z (m)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return png(fig)


def cost_figure(scores: dict) -> bytes:
    """Wall time against error: one point per method, labelled with its resolution."""
    fig, ax = plt.subplots(figsize=(6.5, 4))
    names = set()
    for k, (label, m) in enumerate(scores["methods"].items()):
        wall, error = m.get("wall_time_s"), m.get("summary", {}).get("error")
        if wall and error is not None and math.isfinite(error):
            ax.plot(wall, error, "o", color=colour(m["method"], k), ms=9)
            ax.annotate(label, (wall, error), xytext=(6, 4), textcoords="offset points", fontsize=8)
            names.add(m["summary"]["error_name"])
    ax.set_xscale("log")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("error")
    ax.set_title("; ".join(sorted(names)) or "no method has a reference to be scored against", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return png(fig)
