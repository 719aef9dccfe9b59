"""Scores of one signal against another: pure functions of arrays.

Nothing here reads files, plots, prints or logs.  Every function returns a dict of
plain Python numbers (and lists of numbers), so that results go straight into
JSON.  Keys carry their unit as a suffix (``_s`` seconds, ``_deg`` degrees,
``_ms`` milliseconds); quantities in the unit of the input signal (Pa for probe
pressures, m for gauge heights and profiles) are named in the docstrings and, for
:func:`impact_peaks`, in the ``unit`` entry.  Dimensionless ratios have no suffix.

Times need not be uniform.  Where a function needs a uniform grid it resamples by
linear interpolation at the median sample interval of the input.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import signal as sps
from scipy.optimize import minimize_scalar

_MAX_GRID = 400_000  # cap on resampled grid sizes (memory/time), about 7 min at 1 ms


# --------------------------------------------------------------------------- helpers
def _sorted(t, y) -> tuple[np.ndarray, np.ndarray]:
    """Finite samples sorted by time (stable, so repeated times keep their order)."""
    t, y = np.asarray(t, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    if t.shape != y.shape:
        raise ValueError(f"time and value arrays differ in length ({t.size} and {y.size})")
    keep = np.isfinite(t) & np.isfinite(y)
    order = np.argsort(t[keep], kind="stable")
    return t[keep][order], y[keep][order]


def _step(t: np.ndarray) -> float:
    steps = np.diff(t)
    steps = steps[steps > 0]
    if steps.size == 0:
        raise ValueError("need at least two distinct sample times")
    return float(np.median(steps))


def _grid(start: float, end: float, dt: float) -> np.ndarray:
    n = int(math.floor((end - start) / dt + 1e-9)) + 1
    if n > _MAX_GRID:
        n = _MAX_GRID
    return start + dt * np.arange(n) if n > 1 else np.array([start])


def _window(t, y, window):
    if window is None:
        return t, y
    lo, hi = window
    keep = (t >= lo) & (t <= hi)
    return t[keep], y[keep]


def _upward_crossings(t: np.ndarray, y: np.ndarray, hysteresis: float) -> np.ndarray:
    """Times where ``y`` crosses 0 upwards, linearly interpolated, counting a crossing
    only after the signal has been below ``-hysteresis`` (a Schmitt trigger, so that
    noise riding on the zero line does not add crossings)."""
    state = np.where(y > hysteresis, 1, np.where(y < -hysteresis, -1, 0))
    nonzero = np.flatnonzero(state)
    if nonzero.size < 2:
        return np.zeros(0)
    filled = state[nonzero]
    arms = nonzero[1:][(filled[1:] == 1) & (filled[:-1] == -1)]  # first sample above +h
    raw = np.flatnonzero((y[:-1] <= 0) & (y[1:] > 0))  # every upward zero crossing j -> j+1
    if raw.size == 0 or arms.size == 0:
        return np.zeros(0)
    j = raw[np.clip(np.searchsorted(raw, arms, side="left") - 1, 0, None)]
    j = j[j < arms]
    frac = -y[j] / (y[j + 1] - y[j])
    return t[j] + frac * (t[j + 1] - t[j])


# --------------------------------------------------------------------------- period
def dominant_period(t, y, excitation_period: float | None = None, window=None,
                    padding: int = 8) -> dict:
    """Dominant period of ``y(t)`` by two independent estimates, and their agreement.

    *Spectrum*: the mean-removed signal on a uniform grid, times a Hann window,
    zero-padded to ``padding`` times its length; the peak ``k`` of ``|Y_k|`` is
    refined by a parabola through ``ln|Y|`` at ``k-1, k, k+1``,
    ``f = (k + d) / (N dt)`` with ``d = (a - c) / (2 (a - 2b + c))``.
    *Zero crossings*: upward crossings of ``y - mean(y)`` (with a hysteresis of
    0.1 standard deviations), ``T = (t_last - t_first) / (n - 1)``.

    The window ``(t0, t1)`` in s defaults to the record after the first two
    excitation periods when ``excitation_period`` (s) is given (the start-up
    transient), else the whole record.

    Returns ``period_spectrum_s``, ``period_zero_crossing_s`` (NaN with fewer than
    two crossings), ``relative_difference`` = ``|T_s - T_z| / T_z`` (the agreement),
    ``n_crossings`` and ``window_s``.
    """
    t, y = _sorted(t, y)
    if window is None and excitation_period:
        window = (t[0] + 2 * excitation_period, t[-1])
        if window[1] - window[0] < 2 * excitation_period:  # too short: keep everything
            window = (t[0], t[-1])
    t, y = _window(t, y, window)
    dt = _step(t)
    grid = _grid(t[0], t[-1], dt)
    yu = np.interp(grid, t, y)
    yu = yu - yu.mean()
    if not np.std(yu) > 1e-12 * max(1.0, float(np.max(np.abs(y)))):  # a still signal has no period
        return {"period_spectrum_s": math.nan, "period_zero_crossing_s": math.nan, "relative_difference": math.nan,
                "n_crossings": 0, "window_s": [float(t[0]), float(t[-1])]}
    n_fft = 1 << int(math.ceil(math.log2(max(len(yu) * padding, 16))))
    spectrum = np.abs(np.fft.rfft(yu * np.hanning(len(yu)), n_fft))
    k = int(np.argmax(spectrum[1:-1])) + 1
    a, b, c = np.log(spectrum[k - 1: k + 2] + 1e-300)
    denom = a - 2 * b + c
    shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
    period_spec = n_fft * dt / (k + shift)
    crossings = _upward_crossings(grid, yu, 0.1 * float(np.std(yu)))
    period_zero = (crossings[-1] - crossings[0]) / (len(crossings) - 1) if len(crossings) >= 2 else math.nan
    return {
        "period_spectrum_s": float(period_spec),
        "period_zero_crossing_s": float(period_zero),
        "relative_difference": float(abs(period_spec - period_zero) / period_zero) if period_zero == period_zero else math.nan,
        "n_crossings": int(len(crossings)),
        "window_s": [float(t[0]), float(t[-1])],
    }


def damped_cosine(t, y, period_guess: float, decay_guess: float = 5.0) -> dict:
    """Least-squares fit of ``y = A exp(-t / tau) cos(2 pi t / T + phi) + c``.

    For a free oscillation recorded over a few periods (the free-sloshing checks):
    unlike :func:`dominant_period`, the fit uses every sample and the decay, so three
    periods of a damped wave give its period to a fraction of a per cent.  Starts
    from ``A = y[0]``, ``tau = decay_guess`` (s), ``T = period_guess`` (s).  Returns
    ``period_s``, ``decay_time_s``, ``amplitude`` and ``offset`` (in the unit of
    ``y``) and ``phase``; raises ``RuntimeError`` (scipy's) if the fit does not
    converge.
    """
    from scipy.optimize import curve_fit  # noqa: PLC0415
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)

    def model(t, amp, tau, period, phase, offset):
        return amp * np.exp(-t / tau) * np.cos(2 * np.pi * t / period + phase) + offset

    fit, _ = curve_fit(model, t, y, p0=[y[0], decay_guess, period_guess, 0.0, 0.0], maxfev=5000)
    return {"period_s": float(fit[2]), "decay_time_s": float(fit[1]), "amplitude": float(fit[0]),
            "phase": float(fit[3]), "offset": float(fit[4])}


def harmonics(t, y, periods, window=None) -> dict:
    """Least-squares fit of ``y = c + sum_k A_k cos(2 pi t / T_k - phi_k)`` at the given
    periods ``T_k`` (s): the steady response of a forced signal at its forcing period,
    beside a free oscillation at a natural period whose presence would otherwise bias
    it.  Returns per period ``amplitude`` (in the unit of ``y``) and ``phase_deg`` (the
    lag of the maximum after ``t = 0`` in degrees of that period, in (-180, 180]), and
    ``offset``, ``residual_rms`` (what the periods leave unexplained) and ``samples``.
    Raises ``ValueError`` with fewer samples than ``2 len(periods) + 2``."""
    t, y = _window(*_sorted(t, y), window)
    periods = [float(p) for p in np.atleast_1d(periods)]
    if t.size < 2 * len(periods) + 2:
        raise ValueError(f"{t.size} samples cannot fit {len(periods)} harmonics")
    cols = [np.ones_like(t)]
    for period in periods:
        w = 2 * math.pi / period
        cols += [np.cos(w * t), np.sin(w * t)]
    A = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    out = {"offset": float(coef[0]), "samples": int(t.size),
           "residual_rms": float(np.sqrt(np.mean((y - A @ coef) ** 2))), "harmonics": []}
    for k, period in enumerate(periods):
        a, b = coef[1 + 2 * k], coef[2 + 2 * k]
        out["harmonics"].append({"period_s": period, "amplitude": float(math.hypot(a, b)),
                                 "phase_deg": float(math.degrees(math.atan2(b, a)))})
    return out


def forced_and_free(t, y, period: float, free_range: tuple[float, float], window=None) -> dict:
    """:func:`harmonics` at the forcing ``period`` and at the free period within
    ``free_range`` (s) that leaves the least residual (bounded scalar search): a
    method's free oscillation runs at its own natural period, which may differ from
    the reference's by a per cent or two, and a fit at the wrong one would bias the
    forced amplitude over a few periods.  Adds ``free_period_s``."""
    lo, hi = free_range
    best = minimize_scalar(lambda p: harmonics(t, y, [period, p], window)["residual_rms"],
                           bounds=(lo, hi), method="bounded", options={"xatol": 1e-4 * hi})
    out = harmonics(t, y, [period, float(best.x)], window)
    out["free_period_s"] = float(best.x)
    return out


def harmonic_error(t_a, y_a, t_b, y_b, period: float, free_range=None, window=None) -> dict:
    """Signal ``a`` against reference ``b`` at one forcing ``period``: the amplitude
    ratio less 1 (``amplitude_error``) and the phase lag of ``a`` behind ``b``
    (``phase_error_deg``), each fitted by :func:`harmonics` (``ValueError`` where the
    reference has no response at that period); with ``free_range`` a
    free oscillation is fitted beside it, each signal's at its own period
    (:func:`forced_and_free`), reported as ``free_period_s`` and
    ``reference_free_period_s``."""
    def fit(t, y):
        return harmonics(t, y, [period], window) if free_range is None else \
            forced_and_free(t, y, period, free_range, window)
    fa, fb = fit(t_a, y_a), fit(t_b, y_b)
    ha, hb = fa["harmonics"][0], fb["harmonics"][0]
    # a response below 1e-6 of the reference's largest value (the weight, in a vertical
    # force under surge) is round-off: no amplitude to relate to
    if hb["amplitude"] <= 1e-6 * float(np.max(np.abs(np.asarray(y_b, dtype=float)), initial=0.0)) \
            or hb["amplitude"] == 0:
        raise ValueError("the reference has no response at the forcing period")
    lag = (ha["phase_deg"] - hb["phase_deg"] + 180.0) % 360.0 - 180.0
    return {"amplitude": ha["amplitude"], "reference_amplitude": hb["amplitude"],
            "amplitude_error": ha["amplitude"] / hb["amplitude"] - 1.0, "phase_error_deg": lag,
            "offset": fa["offset"], "reference_offset": fb["offset"],
            "free_period_s": fa.get("free_period_s"), "reference_free_period_s": fb.get("free_period_s")}


# --------------------------------------------------------------------------- impact peaks
def moving_average(t, y, width: float) -> np.ndarray:
    """Centred moving average over ``width`` seconds on any (sorted) time grid:
    ``ybar(t) = (Y(t + w/2) - Y(t - w/2)) / w_eff`` with ``Y`` the running trapezoidal
    integral of ``y`` and ``w_eff`` the part of the window inside the record.
    This is what a sensor of finite size or response time sees, to first order."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if width <= 0 or len(t) < 2:
        return y.copy()
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    lo = np.clip(t - width / 2, t[0], t[-1])
    hi = np.clip(t + width / 2, t[0], t[-1])
    span = hi - lo
    out = y.copy()
    ok = span > 0
    out[ok] = (np.interp(hi[ok], t, integral) - np.interp(lo[ok], t, integral)) / span[ok]
    return out


def quiet_phase(t, p, period: float, bins: int = 64) -> float:
    """The time in ``[0, period)`` s where the signal, folded over the period, is
    lowest: the maximum of ``p`` in each of ``bins`` phase bins is smoothed over
    three bins (circularly) and the quietest bin's centre is returned.  Cycle
    boundaries placed there never split an impact."""
    t, p = _sorted(t, p)
    phase_bin = np.floor((t % period) / period * bins).astype(int) % bins
    folded = np.full(bins, np.nan)
    np.fmax.at(folded, phase_bin, p)
    filled = np.where(np.isnan(folded), np.nanmin(folded) if np.isfinite(folded).any() else 0.0, folded)
    smooth = (np.roll(filled, 1) + filled + np.roll(filled, -1)) / 3
    return float((np.argmin(smooth) + 0.5) * period / bins)


def impact_peaks(t, p, period: float, threshold: float | None = None, threshold_fraction: float = 0.1,
                 smoothing_ms: float = 0.0, cycle_origin: float | None = None, t_start: float | None = None,
                 n_first: int = 4, unit: str = "Pa") -> dict:
    """The largest value of ``p`` in each excitation cycle, where it exceeds a threshold.

    Cycle ``k >= 1`` spans ``[origin + (k-1) T, origin + k T)`` with ``T = period`` (s)
    and ``origin`` in ``[0, T)`` (default: :func:`quiet_phase`, so that no impact sits on
    a boundary; pass the reference's ``cycle_origin_s`` to line up the cycles of
    several signals); cycle 0 is ``[0, origin)``.  A peak counts when it exceeds
    ``threshold`` (unit of ``p``; default ``threshold_fraction`` times the largest
    value of the smoothed signal).  ``smoothing_ms`` > 0 first applies
    :func:`moving_average` over that many milliseconds, mimicking a sensor.

    The samples need not be sorted or unique: a min/max envelope (pairs of window
    maxima and minima, as published for SPHERIC Test 10) gives the same peaks as the
    signal it was made from, because only maxima matter.  Do not smooth an envelope.

    Returns ``count``, ``cycle_index``, ``times_s``, ``peaks``, ``mean``, ``median``,
    ``std`` (sample standard deviation, ddof = 1; 0 for one peak), ``min``, ``max``,
    ``first`` (the first ``n_first`` peaks), ``threshold``, ``smoothing_ms``,
    ``period_s``, ``cycle_origin_s``, ``n_cycles`` and ``unit``.  Statistics are NaN
    when no cycle has a peak above the threshold.
    """
    if period <= 0:
        raise ValueError(f"period must be > 0 s, got {period}")
    t, p = _sorted(t, p)
    if smoothing_ms > 0:
        p = moving_average(t, p, smoothing_ms / 1000.0)
    if t_start is not None:
        t, p = t[t >= t_start], p[t >= t_start]
    if t.size == 0:
        raise ValueError("no samples in the record")
    origin = (quiet_phase(t, p, period) if cycle_origin is None else cycle_origin) % period
    cycle = np.floor((t - origin) / period).astype(int) + 1
    level = threshold if threshold is not None else threshold_fraction * float(np.max(p))
    order = np.lexsort((-p, cycle))  # per cycle, the largest value first
    first_of_cycle = np.concatenate([[True], cycle[order][1:] != cycle[order][:-1]])
    best = order[first_of_cycle]
    best = best[p[best] > level]
    peaks = p[best]
    stats = peak_statistics(peaks)
    return {"count": int(peaks.size), "cycle_index": cycle[best].tolist(), "times_s": t[best].tolist(),
            "peaks": peaks.tolist(), **stats, "first": peaks[:n_first].tolist(), "threshold": float(level),
            "smoothing_ms": float(smoothing_ms), "period_s": float(period), "cycle_origin_s": float(origin),
            "n_cycles": int(np.unique(cycle).size), "unit": unit}


def peak_statistics(values) -> dict:
    """``mean``, ``median``, ``std`` (ddof = 1; 0 for one value), ``min`` and ``max`` of
    a set of peaks (their unit); NaN for an empty set."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return dict.fromkeys(("mean", "median", "std", "min", "max"), math.nan)
    return {"mean": float(np.mean(values)), "median": float(np.median(values)),
            "std": float(np.std(values, ddof=1)) if values.size > 1 else 0.0,
            "min": float(np.min(values)), "max": float(np.max(values))}


# --------------------------------------------------------------------------- time series
def _common_grid(t_a, y_a, t_b, y_b, window):
    t_a, y_a = _sorted(t_a, y_a)
    t_b, y_b = _sorted(t_b, y_b)
    lo, hi = max(t_a[0], t_b[0]), min(t_a[-1], t_b[-1])
    if window is not None:
        lo, hi = max(lo, window[0]), min(hi, window[1])
    if hi <= lo:
        raise ValueError(f"the records do not overlap in time ({t_a[0]:g}-{t_a[-1]:g} s and {t_b[0]:g}-{t_b[-1]:g} s)")
    dt = min(_step(t_a), _step(t_b))
    grid = _grid(lo, hi, max(dt, (hi - lo) / (_MAX_GRID - 1)))
    return grid, np.interp(grid, t_a, y_a), np.interp(grid, t_b, y_b)


def gauge_error(t_a, eta_a, t_b, eta_b, period: float | None = None, max_lag: float | None = None,
                window=None) -> dict:
    """Signal ``a`` (e.g. a gauge height in m) scored against the reference ``b``.

    On a common uniform grid over the overlap of the records (and ``window``):

    - ``nrms = sqrt(mean((a - b)^2)) / sqrt(mean((b - mean b)^2))``: the RMS
      difference normalised by the reference's RMS amplitude (0 = identical, about
      1.41 for two unrelated sines of equal amplitude);
    - ``phase_lag_s``: the lag ``tau`` maximising the normalised cross-correlation
      ``sum a'(t + tau) b'(t) / ((n - |k|) s_a s_b)`` of the mean-removed signals,
      refined by a parabola; positive when ``a`` lags behind ``b``
      (``a(t) = b(t - tau)``); searched within ``|tau| <= max_lag`` (default half of
      ``period``, else half of the reference's zero-crossing period, else a quarter of
      the overlap), so periodic signals give the lag nearest zero;
    - ``amplitude_ratio = std(a) / std(b)``.

    Also ``rms_difference`` and ``reference_rms_amplitude`` (unit of the input),
    ``correlation`` at the lag, ``phase_lag_deg = 360 tau / T`` (NaN without a period)
    and ``overlap_s``.
    """
    grid, a, b = _common_grid(t_a, eta_a, t_b, eta_b, window)
    dt = grid[1] - grid[0] if len(grid) > 1 else 1.0
    a0, b0 = a - a.mean(), b - b.mean()
    sa, sb = float(np.std(a)), float(np.std(b))
    rms_diff = float(np.sqrt(np.mean((a - b) ** 2)))
    if period is None:
        crossings = _upward_crossings(grid, b0, 0.1 * sb)
        period = (crossings[-1] - crossings[0]) / (len(crossings) - 1) if len(crossings) >= 2 else None
    if max_lag is None:
        max_lag = period / 2 if period else 0.25 * (grid[-1] - grid[0])
    lag, corr = _lag(a0, b0, dt, max_lag, sa, sb)
    return {"nrms": rms_diff / sb if sb > 0 else math.nan, "rms_difference": rms_diff,
            "reference_rms_amplitude": sb, "amplitude_ratio": sa / sb if sb > 0 else math.nan,
            "phase_lag_s": lag, "phase_lag_deg": 360.0 * lag / period if period else math.nan,
            "correlation": corr, "period_s": float(period) if period else math.nan,
            "overlap_s": float(grid[-1] - grid[0])}


def _lag(a0, b0, dt, max_lag, sa, sb) -> tuple[float, float]:
    """Lag of the largest Pearson correlation between the overlapping parts of ``a0``
    and ``b0`` (lags in samples ``k``: ``a0[i + k]`` against ``b0[i]``), then a parabola
    through the peak.  Using the means and deviations of the overlapping segments
    (from running sums) keeps the peak exactly at the true lag for a shifted copy;
    normalising by the whole records would bias it by about ``1 / (2 T_w omega^2)``."""
    n = len(a0)
    if n < 3 or sa == 0 or sb == 0:
        return math.nan, math.nan
    cross = sps.correlate(a0, b0, mode="full", method="fft")
    lags = sps.correlation_lags(n, n, mode="full")
    count = n - np.abs(lags)
    ca = np.concatenate([[0.0], np.cumsum(a0)])
    cb = np.concatenate([[0.0], np.cumsum(b0)])
    ca2 = np.concatenate([[0.0], np.cumsum(a0 ** 2)])
    cb2 = np.concatenate([[0.0], np.cumsum(b0 ** 2)])
    a_lo, a_hi = np.maximum(lags, 0), n + np.minimum(lags, 0)  # a0[a_lo:a_hi]
    b_lo, b_hi = np.maximum(-lags, 0), n - np.maximum(lags, 0)  # b0[b_lo:b_hi]
    sum_a, sum_b = ca[a_hi] - ca[a_lo], cb[b_hi] - cb[b_lo]
    var_a = ca2[a_hi] - ca2[a_lo] - sum_a ** 2 / count
    var_b = cb2[b_hi] - cb2[b_lo] - sum_b ** 2 / count
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = (cross - sum_a * sum_b / count) / np.sqrt(var_a * var_b)
    inside = (np.abs(lags) * dt <= max_lag) & (count >= n // 2) & np.isfinite(corr)
    idx = np.flatnonzero(inside)
    k = idx[np.argmax(corr[idx])]
    shift = 0.0
    if 0 < k < len(corr) - 1 and inside[k - 1] and inside[k + 1]:
        y0, y1, y2 = corr[k - 1], corr[k], corr[k + 1]
        denom = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return float((lags[k] + shift) * dt), float(corr[k])


def series_error(t_a, y_a, t_b, y_b) -> dict:
    """A curve ``a`` (e.g. a simulated surge front, m) against sparse reference points
    ``b`` (e.g. digitised experiment points): ``a`` is interpolated at the times of
    ``b`` that lie inside its record.  Returns ``rms_difference`` and
    ``max_abs_difference`` (unit of ``y``), ``relative_rms = rms(a - b) / rms(b)``,
    ``max_relative = max |a - b| / |b|`` and ``n_points``."""
    t_a, y_a = _sorted(t_a, y_a)
    t_b, y_b = _sorted(t_b, y_b)
    inside = (t_b >= t_a[0]) & (t_b <= t_a[-1])
    if not inside.any():
        nan = math.nan
        return {"rms_difference": nan, "max_abs_difference": nan, "relative_rms": nan, "max_relative": nan, "n_points": 0}
    return _difference_figures(np.interp(t_b[inside], t_a, y_a) - y_b[inside], y_b[inside])


def _difference_figures(diff: np.ndarray, ref: np.ndarray) -> dict:
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(diff) / np.abs(ref)
    return {"rms_difference": float(np.sqrt(np.mean(diff ** 2))), "max_abs_difference": float(np.max(np.abs(diff))),
            "relative_rms": float(np.sqrt(np.mean(diff ** 2)) / np.sqrt(np.mean(ref ** 2))),
            "max_relative": float(np.nanmax(rel)) if np.isfinite(rel).any() else math.nan,
            "n_points": int(diff.size)}


def release_delay(t_a, y_a, t_b, y_b, max_delay: float, samples: int = 801) -> dict:
    """The delay ``d`` in ``[0, max_delay]`` (unit of ``t``) by which the reference's clock
    leads the release that curve ``a`` starts from: the ``d`` that minimises the
    relative RMS of ``a(t_b - d)`` against the points ``b``.

    A released-column experiment (a dam break) starts its clock at a trigger, and its
    gate or diaphragm takes a while to free the liquid; a simulation starts from the
    instant release.  Before its record starts, ``a`` keeps its first value (the
    liquid at rest).  The reference points used are those inside ``a``'s record.  The
    delay is found on a grid of ``samples`` values, then refined by a bounded scalar
    search in the grid cell either side.  Returns ``delay``, ``at_bound`` (the best
    delay lies within a grid cell of an end of the range: at 0 the curves need no
    delay; at ``max_delay`` the range, not the data, stopped it), and
    :func:`series_error`'s figures of the delayed curve (``relative_rms``,
    ``max_relative``, ``rms_difference``, ``max_abs_difference``, ``n_points``)."""
    if not (max_delay > 0 and math.isfinite(max_delay)):
        raise ValueError(f"max_delay must be positive and finite, got {max_delay}")
    t_a, y_a = _sorted(t_a, y_a)
    t_b, y_b = _sorted(t_b, y_b)
    inside = (t_b >= t_a[0]) & (t_b <= t_a[-1])
    if not inside.any():
        return {"delay": math.nan, "at_bound": False, **series_error(t_a, y_a, t_b, y_b)}
    tb, ref = t_b[inside], y_b[inside]
    scale = np.sqrt(np.mean(ref ** 2))

    def misfit(d: float) -> float:
        return float(np.sqrt(np.mean((np.interp(tb - d, t_a, y_a) - ref) ** 2)) / scale)

    delay, at_bound = _best_delay(misfit, max_delay, samples)
    return {"delay": delay, "at_bound": bool(at_bound), **_difference_figures(np.interp(tb - delay, t_a, y_a) - ref, ref)}


def _best_delay(misfit, max_delay: float, samples: int) -> tuple[float, bool]:
    """The ``d`` in ``[0, max_delay]`` minimising ``misfit(d)``: a grid of ``samples``
    values, then a bounded scalar search in the grid cell either side.  Returns the
    delay and whether it lies within a grid cell of an end of the range."""
    grid = np.linspace(0.0, max_delay, samples)
    values = np.array([misfit(d) for d in grid])
    best = int(np.argmin(values))
    lo, hi = grid[max(best - 1, 0)], grid[min(best + 1, samples - 1)]
    refined = minimize_scalar(misfit, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6 * max_delay})
    delay = float(refined.x) if refined.fun <= values[best] else float(grid[best])
    return delay, bool(delay <= grid[1] or delay >= grid[-2])


def shared_release_delay(records: dict, max_delay: float, window=None, samples: int = 801) -> dict:
    """One release delay for several records of one experiment on one clock.

    ``records`` maps a name to ``(t_a, y_a, t_b, y_b)``: a simulated record ``a``
    (released at its ``t = 0``) and the experiment's record ``b`` of the same quantity
    (a gauge height, a wall pressure) on the experiment's clock, which starts an
    unknown ``d`` before the release.  The ``d`` in ``[0, max_delay]`` that minimises
    the root mean square over the records of each one's relative RMS misfit
    ``rms(a(t_b - d) - b) / rms(b)`` (so that a pressure in Pa and a height in m
    weigh alike), found as :func:`release_delay` finds its delay.  Before its record
    starts, ``a`` keeps its first value (the liquid at rest).  The experiment's points
    used are those in ``window`` (on its clock; default all) up to the end of ``a``'s
    record, the same points at every candidate delay, so the misfits compare like with
    like.

    Returns ``delay``, ``at_bound``, ``misfit`` and, per record, :func:`delayed_figures`
    of the delayed record over the same points."""
    if not (max_delay > 0 and math.isfinite(max_delay)):
        raise ValueError(f"max_delay must be positive and finite, got {max_delay}")
    if not records:
        raise ValueError("no records to align")
    prepared = {name: _delay_points(name, *record, window) for name, record in records.items()}

    def misfit(d: float) -> float:
        terms = [np.mean((np.interp(tb - d, ta, ya) - yb) ** 2) / np.mean(yb ** 2)
                 for ta, ya, tb, yb in prepared.values()]
        return float(np.sqrt(np.mean(terms)))

    delay, at_bound = _best_delay(misfit, max_delay, samples)
    return {"delay": delay, "at_bound": at_bound, "misfit": misfit(delay),
            "records": {name: delayed_figures(*records[name], delay, window) for name in records}}


def _integral(t: np.ndarray, y: np.ndarray) -> float:
    """Trapezoidal integral of ``y`` over sorted ``t`` (``np.trapezoid`` needs NumPy 2)."""
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _delay_points(name, t_a, y_a, t_b, y_b, window):
    t_a, y_a = _sorted(t_a, y_a)
    t_b, y_b = _sorted(t_b, y_b)
    keep = t_b <= t_a[-1]
    if window is not None:
        keep &= (t_b >= window[0]) & (t_b <= window[1])
    if keep.sum() < 2 or not np.any(y_b[keep]):
        where = f" in {window[0]:g}-{window[1]:g} s" if window is not None else ""
        raise ValueError(f"{name}: fewer than two non-zero points of the experiment{where} lie within the "
                         f"simulated record (up to {t_a[-1]:g} s)")
    return t_a, y_a, t_b[keep], y_b[keep]


def delayed_figures(t_a, y_a, t_b, y_b, delay: float, window=None) -> dict:
    """A simulated record ``a`` started ``delay`` later against the experiment's record
    ``b`` on its own clock, over ``b``'s points in ``window`` (default all) up to the
    end of ``a``: :func:`series_error`'s figures (``relative_rms``, ``max_relative``,
    ``rms_difference``, ``max_abs_difference``, ``n_points``), the time averages over
    the span of those points (``mean``, ``reference_mean``: trapezoidal, ``a``'s over its
    own samples in that span, ``b``'s over its points, so that a densely digitised
    stretch weighs no more than its duration) and
    ``mean_relative_error``, ``peak`` and
    ``reference_peak`` (the largest values, ``a``'s over the same span of its own
    record), ``peak_relative_error``, ``peak_time_shift_s`` (> 0: ``a``'s peak
    comes later) and ``rise_time_shift_s``: the same for the first time each record
    reaches a quarter of the experiment's peak (a surge's arrival at a gauge, an
    impact's rise at a probe)."""
    ta, ya, tb, yb = _delay_points("record", t_a, y_a, t_b, y_b, window)
    figures = _difference_figures(np.interp(tb - delay, ta, ya) - yb, yb)
    own = (ta >= tb[0] - delay) & (ta <= tb[-1] - delay)
    k = int(np.argmax(yb))
    peak, peak_time = (float(np.max(ya[own])), float(ta[own][np.argmax(ya[own])] + delay)) if own.any() \
        else (math.nan, math.nan)
    span = float(tb[-1] - tb[0])
    if span > 0:
        # a's average over its own samples in the span (its record is dense and noisy: at
        # the experiment's few points it would be a sample of its noise), the span's ends
        # interpolated; b's over its points, the curve the digitisation draws
        inner = (ta > tb[0] - delay) & (ta < tb[-1] - delay)
        ends = np.array([tb[0], tb[-1]]) - delay
        tt = np.concatenate([[ends[0]], ta[inner], [ends[1]]])
        yy = np.concatenate([[np.interp(ends[0], ta, ya)], ya[inner], [np.interp(ends[1], ta, ya)]])
        mean, reference_mean = _integral(tt, yy) / span, _integral(tb, yb) / span
    else:
        mean, reference_mean = math.nan, math.nan
    figures.update(mean=mean, reference_mean=reference_mean,
                   mean_relative_error=(mean - reference_mean) / reference_mean if reference_mean else math.nan)
    # the rise: the first time each record reaches a quarter of the experiment's peak
    level = 0.25 * float(yb[k])
    reached_b, reached_a = np.flatnonzero(yb >= level), np.flatnonzero(ya[own] >= level)
    figures["rise_time_shift_s"] = (float(ta[own][reached_a[0]] + delay - tb[reached_b[0]])
                                    if reached_a.size and reached_b.size and level > 0 else math.nan)
    figures.update(peak=peak, reference_peak=float(yb[k]),
                   peak_relative_error=(peak - yb[k]) / yb[k] if yb[k] else math.nan,
                   peak_time_shift_s=peak_time - float(tb[k]))
    return figures

# --------------------------------------------------------------------------- profiles
def profile_error(x, eta_a, eta_b, x_b=None) -> dict:
    """L2 difference of free-surface profiles ``eta(x)`` (m) at one or more instants.

    ``eta_a`` and ``eta_b`` are 1D (one instant) or 2D (one row per instant) on the
    stations ``x`` (m); a reference given on other stations ``x_b`` is interpolated
    onto ``x`` (inside its range).  Stations where either profile is NaN (no liquid
    found) are left out.  Per instant,

        l2 = sqrt( int (a - b)^2 dx / int dx )     (m, trapezoidal rule)

    ``relative_l2 = l2 / sqrt(int b^2 dx / int dx)`` and ``max_abs`` (m).  Returns
    lists when the input is 2D, plain numbers when it is 1D.
    """
    x = np.asarray(x, dtype=float)
    a = np.atleast_2d(np.asarray(eta_a, dtype=float))
    b = np.atleast_2d(np.asarray(eta_b, dtype=float))
    if x_b is not None:
        xb = np.asarray(x_b, dtype=float)
        order = np.argsort(xb)
        b = np.array([np.where((x >= xb.min()) & (x <= xb.max()), np.interp(x, xb[order], row[order]), np.nan)
                      for row in b])
    if a.shape != b.shape or a.shape[1] != x.size:
        raise ValueError(f"profiles must match the stations: x {x.shape}, a {a.shape}, b {b.shape}")
    rows = [_profile_row(x, ra, rb) for ra, rb in zip(a, b)]
    out = {key: [r[key] for r in rows] for key in ("l2", "relative_l2", "max_abs", "n_stations")}
    if np.ndim(eta_a) == 1:
        out = {key: value[0] for key, value in out.items()}
    return out


def _profile_row(x, a, b) -> dict:
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 2:
        return {"l2": math.nan, "relative_l2": math.nan, "max_abs": math.nan, "n_stations": int(ok.sum())}
    xs, d, ref = x[ok], (a - b)[ok], b[ok]
    length = xs[-1] - xs[0]
    l2 = math.sqrt(np.trapezoid(d ** 2, xs) / length)
    norm = math.sqrt(np.trapezoid(ref ** 2, xs) / length)
    return {"l2": l2, "relative_l2": l2 / norm if norm > 0 else math.nan,
            "max_abs": float(np.max(np.abs(d))), "n_stations": int(ok.sum())}
