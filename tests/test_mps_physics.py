"""Physics checks every particle code must pass (cases.md D), with the MPS defaults.

Each tolerance is stated and justified where it is used.  Checks the solver does
not meet are marked ``xfail(strict=True)`` with the measured value in the reason:
they are findings, and they turn into failures the day the solver improves (so the
marker must then be removed).
"""
import math

import numpy as np
import pytest

from mps.runner import run_case
from mps.step import MpsSolver
from reference.experiments import load_experiment
from slosh.case import load_case
from slosh.results import load_run

RHO, G = 1000.0, 9.81


@pytest.fixture(scope="module")
def hydrostatic(tmp_path_factory):
    """2 s of the still tank at 5 mm: 20 particles over the 0.1 m depth."""
    out = tmp_path_factory.mktemp("hydrostatic")
    case = load_case("hydrostatic", ["run.frame_interval=0", "run.duration=2.0"])
    run_case(case, out)
    run = load_run(out)
    return case, run


def test_hydrostatic_bottom_pressure(hydrostatic):
    case, run = hydrostatic
    assert case.depth / case.mps.spacing >= 20
    late = run.probe_t >= run.probe_t[-1] - 0.5
    mean = run.probes["bottom"][late].mean()
    expected = RHO * G * case.depth
    # 3 %: the probe averages wall particles (on the wall) and fluid particles up to 2.1 l0
    # above it, whose hydrostatic pressure is lower by up to 2 rho g l0 = 10 % of rho g h,
    # weighted towards the wall; plus the MPS pressure noise, averaged out over 0.5 s
    assert abs(mean / expected - 1) < 0.03, f"bottom pressure {mean:.1f} Pa vs rho g h = {expected:.1f} Pa"


def test_hydrostatic_surface_stays_at_depth(hydrostatic):
    case, run = hydrostatic
    late = run.gauge_t >= run.gauge_t[-1] - 0.5
    mean = run.gauges["centre"][late].mean()
    # the liquid column at the centre, averaged over the last 0.5 s, stays within 0.2 l0 of
    # the depth: the volume is conserved to a few 0.1 % and the gauge counts particles
    # (l0 per particle).  Measured 2026-12-14: +0.06 l0 on average; single samples reach
    # 3 l0 when ejected surface particles pass over the gauge (see the still-tank xfail).
    assert abs(mean - case.depth) < 0.2 * case.mps.spacing, f"mean column {mean:.5f} m vs depth {case.depth} m"


@pytest.mark.xfail(strict=True, reason="measured 2026-12-14: surface particles of the still tank are ejected "
                   "by the one-sided pressure gradient at the free surface; max speed 0.44 sqrt(g h) over 2 s")
def test_still_tank_max_speed():
    case = load_case("hydrostatic", ["run.duration=1.0"])
    solver = MpsSolver(case)
    peak = 0.0
    while solver.t < case.run.duration:
        solver.step()
        peak = max(peak, float(np.abs(solver.velocity[:solver.n_fluid]).max()))
    # 2 % of the long-wave speed sqrt(g h): a still tank must stay still
    assert peak < 0.02 * math.sqrt(G * case.depth), f"max speed {peak:.3f} m/s"


@pytest.fixture(scope="module")
def surge_front():
    """Surge front z(t) of the Martin & Moyce column (a = 2.25 in, 20 particles across)."""
    case = load_case("dambreak-martin-moyce")
    a = case.liquid.column.width
    solver = MpsSolver(case)
    times, fronts = [0.0], [a]
    scale = math.sqrt(2 * G / a)
    while solver.t * scale < 3.2:
        solver.step()
        times.append(solver.t * scale)
        fronts.append(solver.position[:solver.n_fluid, 0].max() / a)
    return np.array(times), np.array(fronts)


def _front_errors(surge_front, t_range):
    times, fronts = surge_front
    errors = []
    a = 0.05715
    scale = math.sqrt(2 * G / a)
    for series in load_experiment("martin-moyce-1952-a2.25in").of("surge_front"):
        t, z = series.x * scale, series.y / a        # back to t sqrt(2g/a), z/a
        keep = (t >= t_range[0]) & (t < t_range[1])
        errors.append(np.interp(t[keep], times, fronts) / z[keep] - 1)
    return np.concatenate(errors)


def test_dambreak_front_regression_guard(surge_front):
    err = _front_errors(surge_front, (0.0, 3.0))
    # Not the 10 % (see the xfail below): a regression guard.  Measured on
    # 2026-12-14: the front leads both digitisations of Martin & Moyce by at most 22 %
    # (t sqrt(2g/a) ~ 1.2) and by 6-12 % for 2 <= t sqrt(2g/a) < 3.  25 % / 15 % leave
    # room for the two digitisations' own spread (up to 0.09 a) and nothing more.
    assert np.abs(err).max() < 0.25, f"relative front errors {np.round(err, 3)}"
    late = _front_errors(surge_front, (2.0, 3.0))
    assert np.abs(late).max() < 0.15, f"relative front errors {np.round(late, 3)}"
    assert np.all(err > -0.05), "the MPS front must not lag the experiment (it has no gate to open)"


@pytest.mark.xfail(strict=True, reason="measured 2026-12-14: the MPS front leads Martin & Moyce by up to 22 % at "
                   "t sqrt(2g/a) = 1.2 (the experiment's gate opening delays the early collapse; every variant "
                   "we have leads by 12-21 % there)")
def test_dambreak_front_whole_range(surge_front):
    err = _front_errors(surge_front, (0.0, 3.0))
    assert np.abs(err).max() < 0.10, f"relative front errors {np.round(err, 3)}"


@pytest.fixture(scope="module")
def free_sloshing(tmp_path_factory):
    """The damped-cosine fit of the antisymmetric gauge signal (left minus right)."""
    from scipy.optimize import curve_fit
    out = tmp_path_factory.mktemp("free-sloshing")
    case = load_case("free-sloshing", ["run.frame_interval=0"])
    run_case(case, out)
    run = load_run(out)
    k = math.pi / case.tank.length
    closed = 2 * math.pi / math.sqrt(G * k * math.tanh(k * case.depth))
    t, signal = run.gauge_t, run.gauges["left"] - run.gauges["right"]

    def model(t, a, tau, period, phase, offset):
        return a * np.exp(-t / tau) * np.cos(2 * np.pi * t / period + phase) + offset

    fit, _ = curve_fit(model, t, signal, p0=[2 * case.initial.amplitude, 1.0, closed, 0.0, 0.0])
    return fit[2], closed, fit[1]


def test_free_sloshing_period_regression_guard(free_sloshing):
    period, closed, decay = free_sloshing
    # A regression guard, not the 3 % (xfail below).  Measured on 2026-12-14:
    # 3.8 % short of the linear period (the walls' half spacing shortens the effective
    # length by l0 / L = 2 %, worth 1.4 % of the period; the rest is the particle
    # discretisation at 20 particles over the depth), decay time 0.8 s.  6 % guards it.
    assert abs(period / closed - 1) < 0.06, f"period {period:.4f} s vs closed form {closed:.4f} s"
    assert decay > 0.3, f"the wave decays in {decay:.2f} s: the scheme is far too dissipative"


@pytest.mark.xfail(strict=True, reason="measured 2026-12-14: the fitted period is 3.8 % short of the linear "
                   "period at 20 particles over the depth")
def test_free_sloshing_period(free_sloshing):
    period, closed, _ = free_sloshing
    # 3 %: the linear period of a wave of 10 % of the depth (ka = 0.13 at kh = 1.26: the
    # third-order shift of Tadjbakhsh & Keller is below 0.1 %, the viscous one far less)
    # from a damped-cosine fit over about 3 periods
    assert abs(period / closed - 1) < 0.03, f"period {period:.4f} s vs closed form {closed:.4f} s"
