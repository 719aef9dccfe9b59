"""Each metric of comparisons.metrics on synthetic signals whose answer is known."""
import math

import numpy as np
import pytest

from comparisons import metrics


def sine(t, period, amplitude=1.0, phase=0.0):
    return amplitude * np.sin(2 * np.pi * t / period + phase)


# --------------------------------------------------------------------------- dominant_period
def test_dominant_period_of_a_sine_by_both_estimates():
    t = np.arange(0, 20, 0.01)
    out = metrics.dominant_period(t, 0.3 + sine(t, 1.3, 0.02, phase=0.7))
    # 15 periods with a Hann window and a log-parabola peak fit: the fit's bias on a pure
    # tone is well below 1e-3 relative; zero crossings interpolated linearly at 130
    # samples per period are exact to about 1e-6.  1e-3 is 0.1 %, ten times tighter than
    # the 1 % the sloshing cases need, and far from any wrong answer (the next FFT bin
    # without padding is 6 % away).
    assert out["period_spectrum_s"] == pytest.approx(1.3, rel=1e-3)
    assert out["period_zero_crossing_s"] == pytest.approx(1.3, rel=1e-5)
    assert out["relative_difference"] < 1e-3
    assert out["n_crossings"] in (15, 16)


def test_dominant_period_window_skips_two_excitation_periods_and_resists_noise():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 30, 6000))  # irregular sampling
    y = sine(t, 2.1) + 0.05 * rng.standard_normal(t.size)
    y[t < 3.0] += 5 * np.exp(-t[t < 3.0])  # a start-up transient that must be skipped
    out = metrics.dominant_period(t, y, excitation_period=1.5)
    assert out["window_s"][0] == pytest.approx(t[0] + 3.0, abs=0.02)
    # 5 % noise: the hysteresis keeps noise from adding crossings; 0.5 % is about the
    # jitter of 12 interpolated crossings at this noise level (sigma/slope / T ~ 1e-3).
    assert out["period_zero_crossing_s"] == pytest.approx(2.1, rel=5e-3)
    assert out["period_spectrum_s"] == pytest.approx(2.1, rel=5e-3)
    assert out["n_crossings"] == pytest.approx(27 / 2.1, abs=1.5)


def test_dominant_period_of_a_still_signal_is_undefined():
    out = metrics.dominant_period(np.linspace(0, 5, 500), np.full(500, 0.093))
    assert math.isnan(out["period_spectrum_s"]) and out["n_crossings"] == 0


# --------------------------------------------------------------------------- impact_peaks
PERIOD = 1.6
IMPACTS = [(2.37, 3600.0), (4.0, 3900.0), (5.55, 2700.0), (7.25, 7100.0)]  # (time s, Pa)


def impact_signal(dt=1e-4, duration=8.3):
    t = np.arange(0, duration, dt)
    p = 150 * np.sin(2 * np.pi * t / PERIOD)  # sloshing background, below the threshold
    for t0, amplitude in IMPACTS:
        p += amplitude * np.exp(-0.5 * ((t - t0) / 0.004) ** 2)
    p += 500 * np.exp(-0.5 * ((t - 0.9) / 0.01) ** 2)  # a small bump in the first cycle
    return t, p


def test_impact_peaks_finds_each_impact_with_its_time_and_value():
    t, p = impact_signal()
    out = metrics.impact_peaks(t, p, PERIOD, threshold=1000.0)
    values = [a for _, a in IMPACTS]
    assert out["count"] == 4
    # the background adds at most 150 Pa at the peak time; peaks are sampled at 0.1 ms on a
    # 4 ms-wide pulse, so each time is exact to a sample and each value within 150 Pa.
    np.testing.assert_allclose(out["times_s"], [t0 for t0, _ in IMPACTS], atol=2e-4)
    np.testing.assert_allclose(out["peaks"], values, atol=151)
    assert out["mean"] == pytest.approx(np.mean(out["peaks"]), rel=1e-12)
    assert out["median"] == pytest.approx(np.median(out["peaks"]), rel=1e-12)
    assert out["std"] == pytest.approx(np.std(out["peaks"], ddof=1), rel=1e-12)
    assert out["max"] == max(out["peaks"]) and out["min"] == min(out["peaks"])
    assert out["first"] == out["peaks"][:4]
    assert len(set(out["cycle_index"])) == 4  # one per cycle: no impact split by a boundary
    # the default threshold (10 % of the maximum, 710 Pa) also drops the 500 Pa bump
    assert metrics.impact_peaks(t, p, PERIOD)["count"] == 4
    assert metrics.impact_peaks(t, p, PERIOD, threshold=400.0)["count"] == 5


def test_impact_peaks_on_a_min_max_envelope_equals_the_signal():
    t, p = impact_signal()
    per = 50  # 5 ms windows, as in the SPHERIC Test 10 envelope
    n = len(t) // per * per
    tw, pw = t[:n].reshape(-1, per), p[:n].reshape(-1, per)
    rows = np.arange(len(tw))
    hi, lo = pw.argmax(axis=1), pw.argmin(axis=1)
    env_t = np.column_stack([tw[rows, hi], tw[rows, lo]]).ravel()  # time not monotonic in a pair
    env_p = np.column_stack([pw[rows, hi], pw[rows, lo]]).ravel()
    raw = metrics.impact_peaks(t[:n], p[:n], PERIOD, threshold=1000.0)
    env = metrics.impact_peaks(env_t, env_p, PERIOD, threshold=1000.0, cycle_origin=raw["cycle_origin_s"])
    assert env["peaks"] == raw["peaks"] and env["times_s"] == raw["times_s"]  # maxima are kept exactly


def test_impact_peak_smoothing_mimics_a_sensor_and_is_recorded():
    dt = 1e-4
    t = np.arange(0, 3.2, dt)
    p = np.where(np.abs(t - 2.0) < 1e-3 + dt / 2, 4000.0, 0.0)  # a 2 ms rectangular spike
    out = metrics.impact_peaks(t, p, PERIOD, smoothing_ms=4.0)
    # a 4 ms moving average of a spike of 4000 Pa peaks at 4000 * w / 4 ms, w its width;
    # the trapezoidal rule sees 2 ms plus half a sample (0.05 ms) of ramp at each edge, so
    # w = 2.1 ms and the peak is 2100 Pa, exact to rounding.
    assert out["peaks"][0] == pytest.approx(2100.0, rel=1e-9)
    assert out["smoothing_ms"] == 4.0
    assert metrics.impact_peaks(t, p, PERIOD)["peaks"][0] == 4000.0


def test_impact_peaks_with_nothing_above_threshold():
    t = np.linspace(0, 5, 500)
    out = metrics.impact_peaks(t, np.zeros_like(t), 1.0, threshold=1.0)
    assert out["count"] == 0 and math.isnan(out["mean"])


# --------------------------------------------------------------------------- gauge_error
@pytest.mark.parametrize("lag", [0.1, -0.07])
def test_gauge_error_of_a_lagged_scaled_copy(lag):
    period, dt = 1.3, 0.005
    t = np.arange(0, 26, dt)
    reference = 0.093 + sine(t, period, 0.02)
    copy = 0.093 + sine(t - lag, period, 0.016)  # 0.8 of the amplitude, delayed by `lag`
    out = metrics.gauge_error(t, copy, t, reference)
    omega_tau = 2 * np.pi * lag / period
    # RMS of a - b for two sines: (A^2/2)(r^2 + 1 - 2 r cos(omega tau)), normalised by A^2/2
    expected = math.sqrt(0.64 + 1 - 1.6 * math.cos(omega_tau))
    # the Pearson correlation over the overlap is exactly 1 at the true lag and a parabola
    # through the sampled peak (dt = 5 ms, omega dt = 0.024) is biased by about
    # (omega dt)^2 dt ~ 3e-6 s; 1e-5 s is 1e-4 of the lag.  The amplitude ratio and NRMS are
    # exact up to the ends of the record, which are not whole periods (about 1e-3).
    assert out["phase_lag_s"] == pytest.approx(lag, abs=1e-5)
    assert out["phase_lag_deg"] == pytest.approx(360 * lag / period, abs=0.5)
    assert out["amplitude_ratio"] == pytest.approx(0.8, rel=2e-3)
    assert out["nrms"] == pytest.approx(expected, rel=2e-3)
    assert out["correlation"] == pytest.approx(1.0, abs=1e-3)


def test_gauge_error_on_different_time_grids_and_identity():
    t_a = np.arange(0, 10, 0.003)
    t_b = np.arange(0.5, 12, 0.01)
    out = metrics.gauge_error(t_a, sine(t_a, 2.0), t_b, sine(t_b, 2.0))
    assert out["overlap_s"] == pytest.approx(9.5, abs=0.01)
    assert out["nrms"] < 1e-3 and abs(out["phase_lag_s"]) < 1e-3  # interpolation error only
    with pytest.raises(ValueError, match="do not overlap"):
        metrics.gauge_error(t_a, t_a, t_a + 100, t_a)


# --------------------------------------------------------------------------- profile / series
def test_profile_error_offset_and_sine():
    x = np.linspace(0, 0.9, 181)
    flat = np.full_like(x, 0.093)
    out = metrics.profile_error(x, flat + 0.004, flat)
    assert out["l2"] == pytest.approx(0.004, rel=1e-12) and out["max_abs"] == pytest.approx(0.004)
    assert out["relative_l2"] == pytest.approx(0.004 / 0.093, rel=1e-12)
    wavy = flat + 0.01 * np.sin(2 * np.pi * x / 0.45)  # two whole wavelengths
    both = metrics.profile_error(x, np.vstack([flat, wavy]), np.vstack([flat, flat]))
    # RMS of a sine over whole periods is A/sqrt(2); the trapezoidal rule with 90 intervals
    # per wavelength is exact for it to about 1e-4.
    assert both["l2"][0] == 0.0
    assert both["l2"][1] == pytest.approx(0.01 / math.sqrt(2), rel=1e-3)
    coarse = np.linspace(0, 0.9, 10)
    on_other = metrics.profile_error(x, flat + 0.002, np.full_like(coarse, 0.093), x_b=coarse)
    assert on_other["l2"] == pytest.approx(0.002, rel=1e-12)


def test_series_error_against_sparse_points():
    t = np.linspace(0, 1, 1001)
    out = metrics.series_error(t, 2 * t + 0.01, [0.2, 0.5, 0.8, 1.5], [0.4, 1.0, 1.6, 3.0])
    assert out["n_points"] == 3  # 1.5 s is outside the curve's record
    assert out["rms_difference"] == pytest.approx(0.01, rel=1e-9)
    assert out["max_relative"] == pytest.approx(0.01 / 0.4, rel=1e-9)


# --------------------------------------------------------------------------- release_delay
def front(t, release=0.0):
    """A front at rest at 1 until ``release``, then accelerating: 1 + (t - release)^2."""
    return 1 + np.clip(t - release, 0, None) ** 2


def test_release_delay_recovers_a_delayed_release():
    t = np.linspace(0, 2, 2001)                       # the simulation: released at t = 0
    tb = np.linspace(0.1, 1.9, 12)                    # the experiment: released 0.237 later
    out = metrics.release_delay(t, front(t), tb, front(tb, 0.237), max_delay=0.5)
    # the curve is sampled every 1 ms and interpolated linearly: its error on 1 + t^2 is
    # below dt^2 / 4 = 2.5e-7, so the delay comes back to well below 1e-4 s
    assert out["delay"] == pytest.approx(0.237, abs=1e-4)
    assert not out["at_bound"]
    assert out["max_relative"] < 1e-5
    raw = metrics.series_error(t, front(t), tb, front(tb, 0.237))
    assert raw["max_relative"] > 0.2                  # the undelayed comparison sees the lead (0.27)


def test_release_delay_cannot_absorb_a_wrong_speed():
    t = np.linspace(0, 2, 2001)
    tb = np.linspace(0.1, 1.9, 12)
    fast = 1 + 1.5 * t ** 2                           # 1.5 times the acceleration
    out = metrics.release_delay(t, fast, tb, front(tb), max_delay=0.5)
    # no clock offset turns 1.5 t^2 into t^2 over 0.1-1.9 s: the best leaves over 10 %
    assert out["max_relative"] > 0.1
    assert out["delay"] > 0


def test_release_delay_reports_its_bounds():
    t = np.linspace(0, 2, 2001)
    tb = np.linspace(0.1, 1.9, 12)
    assert metrics.release_delay(t, front(t), tb, front(tb), max_delay=0.5)["at_bound"]        # no delay: 0
    late = metrics.release_delay(t, front(t), tb, front(tb, 0.4), max_delay=0.2)
    assert late["at_bound"] and late["delay"] == pytest.approx(0.2, abs=1e-3)
    with pytest.raises(ValueError, match="max_delay must be positive"):
        metrics.release_delay(t, front(t), tb, front(tb), max_delay=0.0)


# --------------------------------------------------------------------------- shared_release_delay
def surge(t, release=0.0, arrival=0.4, level=0.1):
    """A gauge height: dry until the surge arrives ``arrival`` after ``release``, then
    rising to ``level`` over 0.2 s."""
    return level * np.clip((t - release - arrival) / 0.2, 0, 1)


def test_shared_release_delay_recovers_one_clock_for_all_records():
    t = np.linspace(0, 3, 3001)                        # the simulation, released at t = 0
    tb = np.linspace(0, 3, 61)                         # the experiment's clock, released 0.083 later
    records = {"near": (t, surge(t), tb, surge(tb, 0.083)),
               "far": (t, surge(t, arrival=0.9, level=0.2), tb, surge(tb, 0.083, arrival=0.9, level=0.2)),
               "wall": (t, 3000 * surge(t, arrival=1.2, level=1.0), tb, 3000 * surge(tb, 0.083, arrival=1.2, level=1.0))}
    out = metrics.shared_release_delay(records, max_delay=0.5)
    # piecewise-linear records sampled every 1 ms: the ramp's kinks are placed to 1 ms
    assert out["delay"] == pytest.approx(0.083, abs=1e-3)
    assert not out["at_bound"] and out["misfit"] < 0.01
    for name, e in out["records"].items():
        assert e["relative_rms"] < 0.01, name
        assert e["mean_relative_error"] == pytest.approx(0.0, abs=0.01), name
        assert e["peak_relative_error"] == pytest.approx(0.0, abs=1e-9), name
        # the experiment's points every 50 ms place its rise to one interval
        assert abs(e["rise_time_shift_s"]) <= 0.05 + 1e-9, name
    # a record in Pa weighs as much as one in m: scaling one by 1000 leaves the delay
    scaled = {**records, "near": (t, 1000 * surge(t), tb, 1000 * surge(tb, 0.083))}
    assert metrics.shared_release_delay(scaled, max_delay=0.5)["delay"] == pytest.approx(out["delay"], abs=1e-6)


def test_shared_release_delay_window_and_what_it_leaves():
    t = np.linspace(0, 3, 3001)
    tb = np.linspace(0, 3, 61)
    # after 1.5 s the simulated record goes wrong (a bore that comes back early): fitted
    # over the first 1.5 s, the delay is the release's and the misfit there is nil,
    # while the whole record after the same delay shows the error
    wrong = surge(t) + 0.1 * (t > 1.5)
    out = metrics.shared_release_delay({"g": (t, wrong, tb, surge(tb, 0.05))}, max_delay=0.5, window=(0.0, 1.4))
    assert out["delay"] == pytest.approx(0.05, abs=1e-3)
    assert out["records"]["g"]["relative_rms"] < 0.01
    whole = metrics.delayed_figures(t, wrong, tb, surge(tb, 0.05), out["delay"])
    assert whole["relative_rms"] > 0.5 and whole["mean_relative_error"] > 0.5
    # a record that arrives 0.2 s late, fitted without a delay (the release known): the
    # rise says when
    late = metrics.delayed_figures(t, surge(t, 0.2), tb, surge(tb), 0.0)
    assert late["rise_time_shift_s"] == pytest.approx(0.2, abs=0.05 + 1e-9)
    # a simulated level 20 % high: no delay can hide it, the mean says it
    high = metrics.shared_release_delay({"g": (t, 1.2 * surge(t), tb, surge(tb, 0.05))}, max_delay=0.5)
    assert high["records"]["g"]["mean_relative_error"] == pytest.approx(0.2, abs=0.02)
    with pytest.raises(ValueError, match="fewer than two non-zero points"):
        metrics.shared_release_delay({"g": (t, surge(t), tb, surge(tb))}, max_delay=0.5, window=(0.0, 0.3))


# --------------------------------------------------------------------------- harmonics
def test_harmonics_separates_the_forced_response_from_a_free_oscillation():
    # a forced response at 1.128 s beside a free one at 0.868 s (forced-surge's periods),
    # over three forcing periods, with noise of a tenth of the amplitude: a least-squares
    # fit at known periods is unbiased, and its error on the amplitude is about
    # noise / sqrt(samples / 2) = 0.1 / 19 = 0.5 %; 2 % and 1 degree are four times that.
    rng = np.random.default_rng(3)
    t = np.arange(3.4, 6.8, 0.005)
    y = 0.2 + 1.5 * np.cos(2 * np.pi * t / 1.128 - 0.6) + 0.4 * np.cos(2 * np.pi * t / 0.868 + 1.0)
    out = metrics.harmonics(t, y + rng.normal(0, 0.15, t.size), [1.128, 0.868])
    forced, free = out["harmonics"]
    assert forced["amplitude"] == pytest.approx(1.5, rel=0.02)
    assert forced["phase_deg"] == pytest.approx(math.degrees(0.6), abs=1.0)
    assert free["amplitude"] == pytest.approx(0.4, rel=0.1)
    assert out["offset"] == pytest.approx(0.2, abs=0.02)
    assert out["residual_rms"] == pytest.approx(0.15, rel=0.1)


def test_harmonic_error_reports_amplitude_and_lag_and_fails_a_wrong_signal():
    t = np.arange(0, 10, 0.01)
    ref = np.cos(2 * np.pi * t / 1.1)
    late = 1.1 * np.cos(2 * np.pi * t / 1.1 - math.radians(20))
    out = metrics.harmonic_error(t, late, t, ref, 1.1)
    assert out["amplitude_error"] == pytest.approx(0.1, abs=1e-9)
    assert out["phase_error_deg"] == pytest.approx(20.0, abs=1e-6)
    # a response at another period has next to nothing at the forcing period
    other = metrics.harmonic_error(t, np.cos(2 * np.pi * t / 0.7), t, ref, 1.1)
    assert other["amplitude_error"] < -0.9
    with pytest.raises(ValueError, match="no response"):
        metrics.harmonic_error(t, ref, t, 0 * ref, 1.1)
