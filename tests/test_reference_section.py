"""Linear response of any 2D section on its finite-element modes (reference.section)."""
import dataclasses

import numpy as np
import pytest

from comparisons.metrics import damped_cosine
from reference.linear import run_case
from reference.section import SectionTank
from slosh.case import Baffle, first_natural_period, load_case
from slosh.errors import CaseError
from slosh.results import load_run


@pytest.mark.parametrize("name, overrides", [
    ("forced-surge", []),                                             # surge, ramped in over a period
    ("akyildiz-unal-2d", ["motion.ramp=1", "run.duration=4"]),       # roll about its pivot, probes on both walls
])
def test_finite_element_modes_give_the_closed_form_response_of_a_rectangle(tmp_path, name, overrides):
    """On a rectangle the two linear models solve the same problem: the closed-form
    cosines (100 of them) and the section's 60 finite-element modes, each with the same
    quasi-static remainder of the modes it leaves out.  Every gauge, probe and force
    column agrees within 2e-4 of its largest value.  Measured 2026-12-25: at most 3.9e-5
    (forced-surge's gauges, 7.3e-7 m of 18.7 mm) and 3.1e-6 (Akyildiz & Unal's gauge),
    the probes and forces to the 7 digits written.  Without the ramp the sudden start
    leaves every mode ringing and the models differ by the modes one keeps and the other
    does not: 1.4 % in Akyildiz & Unal's gauge next to the wall."""
    case = load_case(name, overrides)
    runs = {}
    for kind in ("closed-form", "finite-element"):
        manifest = run_case(case, tmp_path / kind, model=kind)
        assert manifest["modes"] == kind
        runs[kind] = load_run(tmp_path / kind)
    a, b = runs["closed-form"], runs["finite-element"]
    for group in ("gauges", "probes", "forces"):
        for column, ref in getattr(a, group).items():
            other = getattr(b, group)[column]
            scale = np.abs(ref - case.depth if group == "gauges" else ref).max()
            assert np.abs(other - ref).max() <= 2e-4 * scale, (group, column, np.abs(other - ref).max(), scale)


def _asymmetric(period: float, amplitude: float):
    """spheric10-roof-water (0.9 m tank, 0.3556 m deep, pivot at the bottom centre) with a
    30 mm bottom block 0.2 m high off the centre (x = 0.3 m), rolled at ``period``,
    ramped in over one period, for two periods."""
    base = load_case("spheric10-roof-water")
    tank = dataclasses.replace(base.tank, baffles=(Baffle("bottom", 0.3, 0.2, thickness=0.03),))
    motion = dataclasses.replace(base.motion, kind="roll", amplitude=amplitude, period=period, ramp=1.0)
    run = dataclasses.replace(base.run, duration=2 * period)
    return dataclasses.replace(base, tank=tank, motion=motion, run=run)


def test_quasi_static_roll_loads_the_tank_with_the_tilted_liquids_weight():
    """Rolled 17 times slower than its first period, the liquid stays level and loads the
    tank with its weight, at the inertial position of its centroid: the tank's tilt moves
    the centroid by -theta (y_G - y_p) and the liquid running downhill by -theta I / V (I
    the second moment of the free surface about its centre), so that

        Fx = 0,  Fy = -rho g V W,  Mz = -rho g W [V (x_G - x_p) - theta (I + V (y_G - y_p))]

    (the free-surface effect of naval architecture).  The section is asymmetric (a block
    off the centre), so x_bar is not L / 2 and the block's faces carry load.  Tolerance
    1 % of the moment's change with theta: the sloshing part of the response at
    (T1 / T)^2 = 0.34 % (measured 2026-12-25: 0.27 %).  The force: the weight within
    1e-3 of itself, linear theory being right to first order in theta (theta^2 = 4e-4;
    measured 7.8e-5 in Fx, 2.0e-4 in Fy)."""
    case = _asymmetric(period=20.0, amplitude=0.02)
    L, h, W = case.tank.length, case.depth, case.tank.width
    rho, g = case.liquid.density, case.liquid.gravity
    xp, yp = case.pivot
    x0, x1, b = 0.285, 0.315, 0.2                 # the block
    V = L * h - (x1 - x0) * b
    xG = (L * h * L / 2 - (x1 - x0) * b * 0.3) / V
    yG = (L * h * h / 2 - (x1 - x0) * b * b / 2) / V
    I_surface = L ** 3 / 12                       # the block is submerged: the whole surface is free
    model = SectionTank(case)
    times = np.linspace(0.0, 2 * 20.0, 801)
    sol = model.solve(times, substeps=10)
    F = model.forces(sol, times)
    theta = sol["x"]["theta"]
    weight = rho * g * V * W
    assert np.abs(F[:, 0]).max() < 1e-3 * weight
    assert np.abs(F[:, 1] + weight).max() < 1e-3 * weight
    expected = -rho * g * W * (V * (xG - xp) - theta * (I_surface + V * (yG - yp)))
    late = times > 20.0                           # after the ramp
    swing = np.ptp(expected[late])
    assert np.abs(F[late, 2] - expected[late]).max() < 0.01 * swing


def test_surface_pressure_is_rho_g_eta():
    """On the mean surface the linear pressure is rho g eta at every time, which holds only
    with the right constant of the dynamic condition (the means of x and Psi over the
    surface) and the quasi-static remainder of the modes left out; the asymmetric section
    rolled near its first period (strong sloshing).  Tolerance 1e-3 of rho g max|eta|:
    the finite-element fields interpolated at points (measured 2026-12-25: 1.4e-15)."""
    case = _asymmetric(period=1.4, amplitude=0.01)
    model = SectionTank(case)
    times = np.linspace(0.0, 2.8, 561)
    sol = model.solve(times, substeps=10)
    x = np.array([0.01, 0.2, 0.3, 0.45, 0.7, 0.89])
    eta = model.eta(sol, x)
    p = model.pressure(sol, x, np.full(x.size, case.depth))
    scale = case.liquid.density * case.liquid.gravity * np.abs(eta).max()
    wet = eta >= 0                                   # where the surface dips below y = h the point is dry
    assert np.abs(p - case.liquid.density * case.liquid.gravity * eta)[wet].max() < 1e-3 * scale


def test_free_sloshing_over_the_baffle_oscillates_at_the_first_mode(tmp_path):
    """`slosh run free-sloshing-baffle --method linear`: the finite-element model, its first
    period the section's (1.015 s), and the wall gauges' antisymmetric part oscillating
    at it (the damped-cosine fit of the MPS and VOF checks).  0.5 %: the initial cosine is
    4.5 % the third mode, which the single-period fit has to absorb (measured 2026-12-25:
    -0.008 %, a decay time of 285 s: none, as the model has no damping)."""
    case = load_case("free-sloshing-baffle")
    manifest = run_case(case, tmp_path)
    assert manifest["modes"] == "finite-element" and "reference.section" in manifest["model"]
    t1 = first_natural_period(case.tank, case.depth, case.liquid.gravity)
    assert manifest["natural_periods_s"][0] == pytest.approx(t1, rel=1e-9)
    run = load_run(tmp_path)
    fit = damped_cosine(run.gauge_t, (run.gauges["left"] - run.gauges["right"]) / 2, t1)
    assert fit["period_s"] == pytest.approx(t1, rel=5e-3)
    assert fit["decay_time_s"] > 100 * t1 or fit["decay_time_s"] < 0     # undamped: no decay fitted
    # at the start the probe 20 mm up the left wall reads the hydrostatic 1766 Pa plus the
    # initial wave's, at most rho g a = 98 Pa (less at depth; measured 1829.5 Pa)
    rho_g = case.liquid.density * case.liquid.gravity
    hydrostatic = rho_g * (case.depth - 0.02)
    assert hydrostatic < run.probes["left_bottom"][0] < hydrostatic + rho_g * case.initial.amplitude


def test_three_dimensional_baffled_tank_is_refused():
    case = load_case("thesis-surge", ["tank.baffles=[{orientation='bottom', position=1.0, size=0.06}]"])
    with pytest.raises(CaseError, match=r"tank\.dimension = 3.*2D variant"):
        SectionTank(case)


def test_gauge_under_a_plate_is_refused():
    case = load_case("free-sloshing-baffle", [
        "tank.baffles=[{orientation='horizontal', position=0.2, size=0.1, start=0.0}]",
        "probes=[{name='p', x=0.0, y=0.02}]"])
    with pytest.raises(CaseError, match=r"gauges\[0\]\.x = 0\.03.*no free surface"):
        SectionTank(case)
