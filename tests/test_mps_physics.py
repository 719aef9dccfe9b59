"""Physics checks every particle code must pass (cases.md D), for each shipped MPS scheme.

``mlparticle-sjtu`` is the thesis's scheme (the case-file defaults), ``stabilised``
and ``consistent`` the suite's (``mps.variants.SCHEMES``).  Each tolerance is stated and justified
where it is used.  A check a scheme does not meet is marked ``xfail(strict=True)``
for that scheme with the measured value in the reason: it is a finding, and it
turns into a failure the day the scheme improves (so the marker must then go).
"""
import math

import numpy as np
import pytest

from comparisons.metrics import release_delay
from comparisons.variants_matrix import sloshing_fit
from mps.measure import first_mode_amplitude, interior_unloaded_share
from mps.runner import run_case
from mps.step import MpsSolver
from reference.experiments import load_experiment
from slosh.case import load_case
from slosh.results import load_run

from optional import skip_without_openfoam

RHO, G = 1000.0, 9.81
SCHEMES = ["mlparticle-sjtu", "stabilised", "consistent"]

# (test, scheme) -> measured value that misses the criterion (2026-12-14)
FINDINGS = {
    ("hydrostatic_bottom_pressure", "stabilised"): "the bottom probe reads 3.1 % below rho g h (950 Pa). Measured "
    "2026-12-15 every 0.25 s (mid-tank): the interior pressure is linear with slope 0.995-1.006 rho g and vanishes "
    "at the surface row's centres (0.0970-0.0983 m, fitted zero 0.0950-0.0995 m), half a spacing below the liquid's "
    "top; the wall particles under the probe read 976-1001 Pa (rho g h to 2 %), but the probe's kernel weighs two "
    "fluid rows (935 and 886 Pa) against that one wall row.  The corrected gradient is what makes the interior "
    "exactly hydrostatic from P = 0 at the surface row: without the correction the probe read -0.8 % (one run); "
    "-1.7 % at 2.5 mm (40 particles over the depth): the error halves with the spacing (mlparticle-sjtu: -0.6 %), "
    "and at 40 particles the scheme meets the 3 % (test_hydrostatic_bottom_pressure_converges_stabilised)",
    ("still_tank_max_speed", "mlparticle-sjtu"): "max speed 0.63 sqrt(g h) within 1 s (2026-12-15 at 274e807; 0.49 "
    "before it, 0.73, 0.87 and 0.70 in earlier runs: a single particle's peak, sensitive to round-off): Tanaka's symmetric gradient "
    "gives the free surface half the hydrostatic force and drives the square lattice to shear",
    ("still_tank_max_speed", "stabilised"): "max speed 0.17-0.32 sqrt(g h) within 1 s: a chaotic single-particle "
    "peak (2026-12-15: 0.171 m/s at c26eb46 and 0.269 at 274e807, which changed the pressure matrix's round-off only; "
    "six runs with the fluid moved by 1e-10 m at random, 0.172, 0.181, 0.183, 0.223, 0.267 and 0.314 m/s with either "
    "commit; 0.42 before the surface shifting was mended): the peak is the tangential "
    "velocity of free-surface particles (P = 0, so nothing repels them from one another, and their force "
    "comes from the noisy pressures of the row below); by the speed norm, the median particle stays at "
    "0.005 and the 99th percentile at 0.05 sqrt(g h); the largest speeds sit in a steady circulation beside "
    "each side wall (time-mean surface drift away from the wall 0.057 sqrt(g h), rising along it), the noise "
    "saturates at an rms of 0.017 sqrt(g h) by 1.5 s, and removing the walls above the liquid leaves the "
    "peak at 0.168.  Measured 2026-12-15 (one 1 s run each, stepping the solver): the surface flags flicker "
    "0.17 times a step, half of it in the row below the surface (11 of the lattice's 12 neighbours, against "
    "beta_count 0.85 x 12 = 10.2); beta_count 0.8 and 0.75 cut the flicker to 0.08 and 0.06 and the peak from 0.22 "
    "to 0.13 and 0.10, a test on the smallest eigenvalue of the correction matrix (0.5 on a flat surface, 1 inside) "
    "at 0.75 or 0.65 to 0.16 and 0.12: the flicker is a part of the peak, not all of it.  The peak itself, traced "
    "2026-12-15 (one run): a surface particle 4 l0 from a side wall accelerates downwards at about 0.45 g for 30 "
    "steps, because the neighbour 0.62 l0 below it is a surface particle too (P = 0: the count test calls a "
    "compressed particle surface), so its corrected gradient finds no support beneath it; the collision model stops "
    "it at 0.17 sqrt(g h).  Collision distance 0.7, 0.8 and 0.9 l0 (0.5 shipped) give 0.147, 0.118 and 0.086, and "
    "free_surface = combined (no count test) 0.102: each a factor of 4 or more above the criterion.  The "
    "criterion, 0.0198 m/s, is what a particle short of 0.45 g of support reaches after falling 45 micrometres, "
    "0.009 l0: any surface particle that loses its support for a hundredth of a spacing fails it",
    ("dambreak_front_whole_range", "mlparticle-sjtu"): "the front leads Martin & Moyce by up to 20 % at "
    "t sqrt(2g/a) ~ 1.2 (the experiment's gate opening delays the early collapse): interFoam at the same "
    "resolution leads it by 13-18 % and agrees with this scheme to 2.4 % (test_dambreak_front_agrees_with_vof).  "
    "At a/40 this scheme leads by up to 19.9 % (mean 13.1 %); at a/80 it diverges (2026-12-15: step 580, t = 0.039 s, "
    "a particle at 168 m/s inside the left wall), where the stabilised scheme completes (see its finding).  Before "
    "it diverges the pressure field collapses: in the 25 steps before, the fluid's largest pressure swings between "
    "5,000-18,600 Pa and 0 (every fluid pressure clamped), and in the second half of the first 0.039 s the steps with "
    "no positive fluid pressure number 0 of 73 at a/20 and 2 of 145 at a/40 (stabilised: none at either); later in the "
    "collapse such steps are frequent at every resolution, and unregularised particles are their cause "
    "(test_dambreak_interior_pressure_stays_loaded)",
    ("dambreak_front_whole_range", "stabilised"): "the front leads Martin & Moyce by up to 18 % at t sqrt(2g/a) ~ 1.2 "
    "(14 % for 2 <= t sqrt(2g/a) < 3): interFoam at the same resolution leads it by 13-18 % and agrees with "
    "this scheme to 1.3 % (test_dambreak_front_agrees_with_vof).  Resolution study 2026-12-15 (one run each, this "
    "test's protocol, all Martin & Moyce points with t sqrt(2g/a) < 3): this scheme at a/20, a/40, a/80 leads by up "
    "to 18.0, 21.2, 20.9 % (mean 13.2, 14.2, 15.6 %); interFoam at a/20, a/40, a/80 by up to 18.9, 20.0, 19.6 % (mean "
    "12.5, 12.9, 12.8 %), its front at t sqrt(2g/a) = 2 converged to 0.1 % (2.638, 2.639, 2.637 a): both methods "
    "converge to a front about 13 % ahead of the experiment, so the 10 % measures the experiment's offset from the "
    "incompressible model, not the discretisation.  The published simulations place it so too: this scheme's front "
    "is within 2.4-4.3 % of Koshizuka & Oka's MPS (1996) and Hirt & Nichols' SOLA-VOF (1981) (2026-12-22, "
    "test_dambreak_front_agrees_with_published_simulations).  The lead is a delay of the experiment's release: "
    "started 15.6 / 13.3 ms later (fitted, 2026-12-24), this front is within 1.7 / 8.2 % of the two digitisations "
    "(test_dambreak_front_matches_experiment_after_its_release_delay; docs/findings.md)",
    ("dambreak_interior_pressure", "mlparticle-sjtu"): "in 40 % of the steps of 1 <= t sqrt(2g/a) < 2 (98 of 243, a/20; "
    "a/40: 236 of 483) 90 % or more of the interior fluid particles are at P <= 0, the pressure alternating between "
    "that and overshoots of 2,000-9,000 Pa (rho g 2a = 1,121 Pa).  Measured 2026-12-15 (one run each): the rms of the "
    "interior velocity divergence <div u*> grows step by step, not with time (a/80: 0.04 1/s at step 0, 0.8 at step "
    "290, 15 at step 580; a/40: 1.3 at step 280), and with the source term's rho/dt it outweighs the bottom's "
    "hydrostatic source; at a/80 the run diverges at step 588.  Of single changes from this scheme only Lind's "
    "shifting (mps.shifting = lind-2012) removes it (0 of 230 steps at a/20; a/80 then runs 2,000 steps); the "
    "gradient correction, koshizuka-1998's gradient, the count surface test, Courant 0.2, gamma 0.05 or 0.2, the "
    "koshizuka-1996 weight leave 16-44 % of those steps so; no collision or the koshizuka-1996 source diverge.  The "
    "unregularised particle distribution is the cause; the stabilised scheme, which shifts, has no such step",
    ("dambreak_front_whole_range", "consistent"): "the front leads Martin & Moyce by up to 19.6 % (2026-12-22, one "
    "run; 19.6 % on 2026-12-21), 17.3 % for 2 <= t sqrt(2g/a) < 3; like the other schemes and interFoam (see "
    "stabilised's finding)",
    ("free_sloshing_period", "mlparticle-sjtu"): "the first-mode period is 13 % short of the linear period (0.756 against 0.868 s, "
    "2026-12-15; 0.753 before) and the wave decays in 1.3 s.  Measured 2026-12-15 (one run each): the error does not "
    "fall with the spacing (-12.6 % at 5 mm, 40 particles over the depth), nor with the step (Courant 0.05: -14.8 %) "
    "or the source term (gamma 0: -14.7 %); with the gradient correction -5.0 %, with koshizuka-1998 -5.8 %.  Every "
    "uncorrected gradient gives a free-surface particle exactly half the hydrostatic support, at any spacing "
    "(test_surface_row_gets_half_the_hydrostatic_gradient_until_corrected): in the hydrostatic state each surface "
    "particle is left with a net 0.5 g downward.  The stabilised scheme with Tanaka's gradient (corrected) reads -0.9 %, without its correction -7.9 %",
}


def finding(request, test: str, scheme: str) -> None:
    reason = FINDINGS.get((test, scheme))
    if reason:
        request.applymarker(pytest.mark.xfail(strict=True, reason=f"measured 2026-12-14 ({scheme}): {reason}"))


def scheme_case(name: str, scheme: str, overrides=()):
    return load_case(name, [f"mps.scheme={scheme}", *overrides])


@pytest.fixture(scope="module", params=SCHEMES)
def hydrostatic(request, tmp_path_factory):
    """2 s of the still tank at 5 mm: 20 particles over the 0.1 m depth."""
    out = tmp_path_factory.mktemp("hydrostatic")
    case = scheme_case("hydrostatic", request.param, ["run.frame_interval=0", "run.duration=2.0"])
    run_case(case, out)
    return case, load_run(out)


def test_hydrostatic_bottom_pressure(request, hydrostatic):
    case, run = hydrostatic
    finding(request, "hydrostatic_bottom_pressure", case.mps.scheme)
    assert case.depth / case.mps.spacing >= 20
    late = run.probe_t >= run.probe_t[-1] - 0.5
    mean = run.probes["bottom"][late].mean()
    expected = RHO * G * case.depth
    # 3 %: the probe averages the pressures of the wall particles (half a spacing
    # below the bottom, rho g l0 / 2 = 2.5 % above rho g h) and of the fluid particles
    # up to 2.1 l0 above them (up to 2 rho g l0 = 10 % below), weighted towards the
    # nearest; plus the MPS pressure noise, averaged over 0.5 s.  Measured 2026-12-21: the
    # exact hydrostatic line with P = 0 at the surface row's centres, as this probe reads it
    # here, is -3.09 % (the consistent scheme's first step, which is that line to
    # round-off, tests/test_mps_consistent.py): a scheme meets the 3 % at 20 particles over
    # the depth only by reading above the line (consistent -2.74 % on 2026-12-22, when its
    # density term came to act both ways where the kernel is whole; -1.6 % with that term
    # on compression only, -2.95 % without it: a margin of 0.26 % of rho g h, about the
    # averaged noise, so this check is near its edge for that scheme)
    assert abs(mean / expected - 1) < 0.03, f"bottom pressure {mean:.1f} Pa vs rho g h = {expected:.1f} Pa"


def test_hydrostatic_surface_stays_at_depth(hydrostatic):
    case, run = hydrostatic
    late = run.gauge_t >= run.gauge_t[-1] - 0.5
    mean = run.gauges["centre"][late].mean()
    # the liquid column at the centre, averaged over the last 0.5 s, stays within 0.3 l0
    # of the depth: the volume is conserved and the gauge counts particles (l0 each);
    # single samples jump by l0 when surface particles pass over the gauge.  0.3 l0 covers
    # the spread of runs that differ by round-off alone (re-sorting every 0, 37, 100 and
    # 150 steps, measured 2026-12-14: mlparticle-sjtu, whose still tank moves, 0.0989 to
    # 0.1008 m, up to 0.22 l0 off; stabilised 0.1003 to 0.1008 m); a scheme that loses
    # 1.5 % of its volume, or compresses the column by that much, fails it
    assert abs(mean - case.depth) < 0.3 * case.mps.spacing, f"mean column {mean:.5f} m vs depth {case.depth} m"


def test_hydrostatic_force_is_the_weight(hydrostatic):
    """The force on the tank at rest (forces.csv, the liquid's momentum balance): the
    weight, nothing sideways, no moment about the bottom centre."""
    case, run = hydrostatic
    late = run.force_t >= run.force_t[-1] - 0.5
    weight = run.manifest["outputs"]["liquid_mass_kg"] * G
    # the lattice holds the case's liquid to a particle row: its mass within a spacing
    # of the depth
    assert weight == pytest.approx(RHO * G * case.depth * case.tank.length * case.tank.width,
                                   rel=case.mps.spacing / case.depth)
    # a still tank's momentum stays near 0, so the mean over 0.5 s of -dP/dt + M g is
    # the weight to (P(end) - P(start)) / 0.5 s: particles creeping at 1 mm/s (the still-
    # tank check's bound is 2 % of sqrt(g h), 20 mm/s) would move it by 0.02 % of M g;
    # 0.5 % is what a scheme whose liquid accelerates on average would exceed
    assert np.mean(run.forces["Fy"][late]) == pytest.approx(-weight, rel=5e-3)
    assert abs(np.mean(run.forces["Fx"][late])) < 5e-3 * weight
    assert abs(np.mean(run.forces["Mz"][late])) < 5e-3 * weight * case.tank.length


def _narrow_hydrostatic_error(scheme: str, spacing: float, out) -> float:
    """The bottom probe's relative error, last 0.5 s of 2 s, in a 0.1 m long tank.

    Hydrostatics does not depend on the tank's length, and the probe stays 0.05 m (20
    spacings or more) from the side walls.  Measured 2026-12-15 (stabilised, one run
    each): 0.4 m tank -3.13 % at 5 mm and -1.74 % at 2.5 mm (142 s), 0.1 m tank -2.89 %
    and -1.75 % (36 s): the short tank is the same check at a quarter of the cost."""
    length = 0.1
    case = scheme_case("hydrostatic", scheme, [
        f"tank.length={length}", f'probes=[{{name="bottom", x={length / 2}, y=0.0}}]',
        f'gauges=[{{name="centre", x={length / 2}}}]', f"mps.spacing={spacing}",
        "run.frame_interval=0", "run.duration=2.0"])
    run_case(case, out)
    run = load_run(out)
    late = run.probe_t >= run.probe_t[-1] - 0.5
    return run.probes["bottom"][late].mean() / (RHO * G * case.depth) - 1


def test_hydrostatic_bottom_pressure_converges_stabilised(tmp_path):
    """The stabilised scheme's bottom pressure at 40 particles over the depth.

    The issue asks for 3 % with at least 20 particles; at 20 this scheme reads -3.1 %
    (the finding on test_hydrostatic_bottom_pressure).  Its error is a discretisation
    error: P = 0 sits at the surface row's centres, half a spacing below the liquid's
    top, so the deficit is about rho g l0 / 2 and halves with the spacing.  This test
    holds both halves of that: the 3 % criterion at 2.5 mm, and the error falling by at
    least a fifth from 5 to 2.5 mm (measured -2.89 % and -1.75 %, a ratio of 0.61, and
    -0.97 % at 1.25 mm in 276 s, 0.55 again: first order).  0.8 leaves room for the
    time-averaged noise, about 0.2 % of rho g h in each run, and fails a scheme whose
    error does not converge."""
    coarse = _narrow_hydrostatic_error("stabilised", 0.005, tmp_path / "coarse")
    fine = _narrow_hydrostatic_error("stabilised", 0.0025, tmp_path / "fine")
    assert abs(fine) < 0.03, f"bottom pressure error {fine:+.2%} at 40 particles over the depth"
    assert abs(fine) < 0.8 * abs(coarse), f"error {coarse:+.2%} at 5 mm, {fine:+.2%} at 2.5 mm: not converging"


@pytest.mark.parametrize("scheme", SCHEMES)
def test_still_tank_max_speed(request, scheme):
    finding(request, "still_tank_max_speed", scheme)
    case = scheme_case("hydrostatic", scheme, ["run.duration=1.0"])
    solver = MpsSolver(case)
    peak = 0.0
    while solver.t < case.run.duration:
        solver.step()
        peak = max(peak, float(np.abs(solver.velocity[:solver.n_fluid]).max()))
    # 2 % of the long-wave speed sqrt(g h): a still tank must stay still
    assert peak < 0.02 * math.sqrt(G * case.depth), f"max speed {peak:.3f} m/s"


@pytest.fixture(scope="module")
def vof_surge_front(tmp_path_factory):
    """interFoam's surge front of the same column at the same resolution (cells of a/20),
    from its alpha = 0.5 interfaces every 10 ms: (t sqrt(2g/a), z/a).  Skipped where
    interFoam is absent; SLOSH_REQUIRE_OPENFOAM=1 (CI) turns that into a failure."""
    skip_without_openfoam()
    from comparisons.frames import surge_front_history  # noqa: PLC0415
    from comparisons.openfoam.runner import run_case as run_vof  # noqa: PLC0415
    base = load_case("dambreak-martin-moyce")
    a, cell = base.liquid.column.width, base.liquid.column.width / 20
    case = load_case("dambreak-martin-moyce", [f"vof.cell_size={cell}", "run.duration=0.175",
                                               "run.frame_interval=0.01"])
    out = tmp_path_factory.mktemp("vof-dambreak")
    run_vof(case, out)
    t, z = surge_front_history(out, cell)
    return t * math.sqrt(2 * G / a), z / a


@pytest.fixture(scope="module", params=SCHEMES)
def surge_front(request):
    """Surge front z(t) of the Martin & Moyce column (a = 2.25 in, 20 particles across)."""
    case = scheme_case("dambreak-martin-moyce", request.param)
    a = case.liquid.column.width
    solver = MpsSolver(case)
    times, fronts, unloaded = [0.0], [a], []
    scale = math.sqrt(2 * G / a)
    while solver.t * scale < 3.2:
        solver.step()
        times.append(solver.t * scale)
        # the front is the leading edge of the liquid, half a spacing beyond the
        # foremost particle's centre (particles stand for cells of side l0)
        fronts.append(solver.position[:solver.n_fluid, 0].max() + 0.5 * solver.l0)
        unloaded.append(interior_unloaded_share(solver))
    return request.param, np.array(times), np.array(fronts) / a, np.array(unloaded)


def _front_errors(surge_front, t_range):
    _, times, fronts, _ = surge_front
    errors = []
    a = 0.05715
    scale = math.sqrt(2 * G / a)
    for series in load_experiment("martin-moyce-1952-a2.25in").of("surge_front"):
        t, z = series.x * scale, series.y / a        # back to t sqrt(2g/a), z/a
        keep = (t >= t_range[0]) & (t < t_range[1])
        errors.append(np.interp(t[keep], times, fronts) / z[keep] - 1)
    return np.concatenate(errors)


LATE_FRONT_GUARD = {"mlparticle-sjtu": 0.15, "stabilised": 0.15, "consistent": 0.21}


def test_dambreak_front_regression_guard(surge_front):
    err = _front_errors(surge_front, (0.0, 3.0))
    # Not the 10 % (see the findings): a regression guard.  Measured on
    # 2026-12-14: the schemes lead both digitisations of Martin & Moyce by at most 20 %
    # (mlparticle-sjtu) and 18 % (stabilised) at t sqrt(2g/a) ~ 1.2, and by at most
    # 11 % and 14 % for 2 <= t sqrt(2g/a) < 3 (front = foremost centre + l0 / 2).
    # 22 % / 15 % leave room for the two digitisations' own spread (up to 0.09 a).
    assert np.abs(err).max() < 0.22, f"relative front errors {np.round(err, 3)}"
    late = _front_errors(surge_front, (2.0, 3.0))
    # consistent (one run each): 19.6 % and 17.3 % late (2026-12-22); 19.6 and 16.7 % with its
    # density term on compression only (2026-12-21), 20.3 and 18.1 % with an earlier density
    # term, 19.4 and 16.9 % with gamma = 0
    assert np.abs(late).max() < LATE_FRONT_GUARD[surge_front[0]], f"relative front errors {np.round(late, 3)}"
    assert np.all(err > -0.05), "the MPS front must not lag the experiment (it has no gate to open)"


def _delayed_fronts(times, fronts):
    """Each digitisation of Martin & Moyce (t sqrt(2g/a) < 3) against the front started
    later by the release delay that aligns it best (comparisons.metrics.release_delay,
    searched over 0 <= delay <= 1 in t sqrt(2g/a), about 54 ms)."""
    a = 0.05715
    scale = math.sqrt(2 * G / a)
    out = {}
    for series in load_experiment("martin-moyce-1952-a2.25in").of("surge_front"):
        t, z = series.x * scale, series.y / a
        keep = t < 3.0
        out[series.name] = release_delay(times, fronts, t[keep], z[keep], max_delay=1.0)
    return out


def _check_delayed_fronts(delayed):
    for name, d in delayed.items():
        assert not d["at_bound"], f"{name}: release delay {d['delay']:.3f} at the end of its range"
        # the 10 %, on the front started later by the fitted delay
        assert d["max_relative"] < 0.10, f"{name}: delay {d['delay']:.3f}, front error up to {d['max_relative']:.3f}"
    # the two digitisations of one figure differ by up to 0.09 a; at the front's speed,
    # dz/dt of about 1.3 a per unit of t sqrt(2g/a), that is 0.07 in time
    first, second = (d["delay"] for d in delayed.values())
    assert abs(first - second) < 0.08, f"the digitisations' delays {first:.3f} and {second:.3f}"


def test_dambreak_front_matches_experiment_after_its_release_delay(surge_front):
    """The lead on Martin & Moyce (test_dambreak_front_whole_range) is a delay, not a
    faster front: started later by one fitted delay, the front follows the experiment
    within the issue's 10 % over t sqrt(2g/a) < 3.  A delay shifts the curve in time and
    cannot correct its speed or its shape (tests/test_metrics.py): a front that
    accelerated wrongly would still miss.  Measured 2026-12-24 at a/20 (one run each,
    PySPH / OpenMps digitisation): mlparticle-sjtu delay 0.259 / 0.206 in t sqrt(2g/a)
    (14.0 / 11.1 ms), error up to 2.7 / 7.8 %; stabilised 0.289 / 0.246, 1.7 / 8.2 %;
    consistent 0.329 / 0.295, 5.2 / 9.1 %; interFoam 0.274 / 0.231, 1.8 / 7.9 %
    (test_vof_dambreak_front_matches_experiment_after_its_release_delay).  The largest
    error is the OpenMps digitisation's first point (t sqrt(2g/a) = 0.41, z = 1.109 a),
    which every undelayed front meets to 1 %: the experiment's liquid was moving from its
    clock's start, so the delay is a slower early collapse (a gate or diaphragm freeing
    the column), not a dead time, and at that one point a delayed front, still at rest
    near z = a, is short by up to 1 - 1 / 1.109 = 9.8 %."""
    _, times, fronts, _ = surge_front
    _check_delayed_fronts(_delayed_fronts(times, fronts))


def test_vof_dambreak_front_matches_experiment_after_its_release_delay(vof_surge_front):
    """interFoam's front of the same column (a/20 cells) against Martin & Moyce after its
    fitted release delay: the same check as the MPS schemes', so that the delay is seen
    to be the experiment's, not one method's.  Measured 2026-12-24 (PySPH / OpenMps
    digitisation): delay 0.274 / 0.231 in t sqrt(2g/a) (14.8 / 12.5 ms), error up to 1.8 /
    7.9 %; at a/40 0.280 / 0.234 and at a/80 0.278 / 0.233 (a script with interfaces every
    5 ms, not this test): the converged interFoam front's delay is 0.28 / 0.23, 15.0 / 12.6 ms."""
    times, fronts = vof_surge_front
    if times[0] > 0:                      # the column at rest before the first interface written
        times, fronts = np.r_[0.0, times], np.r_[1.0, fronts]
    _check_delayed_fronts(_delayed_fronts(times, fronts))


def test_dambreak_front_agrees_with_vof(surge_front, vof_surge_front):
    """The same collapse by interFoam, an independent discretisation of the same
    incompressible problem, at the same resolution.  Tolerance 5 %: each method
    places the front to about one spacing (a/20), which is 5 % of the front position
    at its smallest (z = a) and less later.  Measured 2026-12-14: the stabilised
    front within 1.3 % of interFoam's over 0.3 < t sqrt(2g/a) < 3, mlparticle-sjtu
    within 2.4 %, while interFoam itself leads Martin & Moyce by 13-18 % at the four
    experimental points (MPS: 14-17 % and 10-19 %)."""
    _, times, fronts, _ = surge_front
    vt, vz = vof_surge_front
    keep = (vt > 0.3) & (vt < 3.0)
    assert keep.sum() >= 10, f"interFoam wrote {keep.sum()} interfaces in 0.3 < t sqrt(2g/a) < 3"
    err = np.interp(vt[keep], times, fronts) / vz[keep] - 1
    assert np.abs(err).max() < 0.05, f"MPS / interFoam front - 1 at t sqrt(2g/a) = {np.round(vt[keep], 2)}: {np.round(err, 3)}"


def test_dambreak_front_agrees_with_published_simulations(surge_front):
    """The same collapse as published simulations computed it: Koshizuka & Oka's own MPS
    (1996, two digitisations) and Hirt & Nichols' SOLA-VOF (1981), on the axes
    t sqrt(2g/L), Z/L of a column of height 2L (this column's shape; their tank's far wall
    at 4L lies beyond the front for t sqrt(2g/L) < 3).  Tolerance 7 %: this a/20 front is
    placed to about one spacing, 5 % of the front at its smallest (Z = L), and the
    published curves differ from each other by up to 6.1 % (Hirt & Nichols against the
    OpenMps digitisation of Koshizuka & Oka; the two digitisations by up to 1.2 %).
    Measured 2026-12-22 (one run each, 0.3 < t sqrt(2g/L) < 3): stabilised within 2.4 /
    3.5 / 4.3 % of the three curves, mlparticle-sjtu 2.8 / 3.0 / 4.4 %, consistent 4.1 /
    5.1 / 4.2 %, while each scheme leads the experiment of Koshizuka & Oka by up to 18-24 %
    and Martin & Moyce's by up to 17-20 %: the simulations of 1981 and 1996 lead the
    experiments as far as this suite's do (see the findings of test_dambreak_front_whole_range)."""
    _, times, fronts, _ = surge_front
    published = load_experiment("koshizuka-oka-1996").of("surge_front", kind="numerical")
    assert len(published) == 3
    width = load_case("dambreak-koshizuka-oka").liquid.column.width     # L, as the loader scales them
    for series in published:
        t, z = series.x * math.sqrt(2 * G / width), series.y / width      # back to t sqrt(2g/L), Z/L
        keep = (t > 0.3) & (t < 3.0)
        assert keep.sum() >= 10, series.label
        err = np.interp(t[keep], times, fronts) / z[keep] - 1
        assert np.abs(err).max() < 0.07, f"{series.label}: MPS front / published - 1 = {np.round(err, 3)}"


def test_dambreak_interior_pressure_stays_loaded(request, surge_front):
    """The collapsing column keeps a positive pressure inside: gravity loads it from
    rho g 2a at the start, the surge is driven by it, and only the free surface is at
    P = 0.  A step in which 90 % of the interior (non-surface) fluid particles are at
    P <= 0 (negative values are clamped) has lost that load in the pressure solve.
    Measured 2026-12-15 at a/20 (this fixture, one run each): stabilised at most 0.595
    of the interior (five steps at t sqrt(2g/a) = 0.46-0.50 above 0.5, 367 steps in
    all); mlparticle-sjtu in 98 of the 243 steps of 1 <= t sqrt(2g/a) < 2; consistent (2026-12-22)
    at most 0.37 of the interior (0.22 with its density term on compression only)."""
    scheme, times, _, unloaded = surge_front
    finding(request, "dambreak_interior_pressure", scheme)
    lost = np.flatnonzero(unloaded >= 0.9)
    assert len(lost) == 0, (f"{len(lost)} of {len(unloaded)} steps with >= 90 % of the interior at P <= 0, "
                            f"first at t sqrt(2g/a) = {times[1:][lost[:5]].round(3)}")


def test_dambreak_front_whole_range(request, surge_front):
    finding(request, "dambreak_front_whole_range", surge_front[0])
    err = _front_errors(surge_front, (0.0, 3.0))
    assert np.abs(err).max() < 0.10, f"relative front errors {np.round(err, 3)}"


@pytest.fixture(scope="module", params=SCHEMES)
def free_sloshing(request):
    """Period and decay time of the first sloshing mode, from a damped-cosine fit over
    three linear periods (``comparisons.variants_matrix.sloshing_fit``, which the
    variant matrix's sloshing column runs too).

    The mode's amplitude is measured from all particles, not from wave gauges:
    ``a1(t) = 2/L int eta cos(pi x / L) dx = 2/L sum_p l0^2 cos(pi x_p / L)`` (each
    particle carries the area l0^2 and ``int_0^L h cos = 0``).  Gauges 3 l0 from the
    walls also see the higher modes and the particles at the contact line, and their
    fitted period scatters by several per cent between runs that differ in round-off.
    """
    case = scheme_case("free-sloshing", request.param)
    fit = sloshing_fit(case)
    return request.param, fit["period_s"], fit["linear_period_s"], fit["decay_time_s"], case


def test_free_sloshing_starts_at_the_case_amplitude(free_sloshing):
    *_, case = free_sloshing
    solver = MpsSolver(case)
    a1 = first_mode_amplitude(solver.fluid_tank_frame(), case.tank.length, solver.l0)
    # the lattice fills cells whose centre lies under eta = a cos(pi x / L): the filled
    # area's first mode is a to within the staircase of one cell per column (l0 / 2)
    assert abs(a1 - case.initial.amplitude) < 0.5 * case.mps.spacing, f"a1 = {a1:.4f} m"


def test_free_sloshing_period_regression_guard(free_sloshing):
    scheme, period, closed, decay, _ = free_sloshing
    # A regression guard for every scheme.  Measured on 2026-12-14: -13 %, decay 1.2 s
    # (mlparticle-sjtu) and -1.0 %, decay 15 s (stabilised); 15 % and a decay longer
    # than one period guard against a scheme that stops oscillating altogether.
    assert abs(period / closed - 1) < 0.15, f"period {period:.4f} s vs closed form {closed:.4f} s"
    assert decay > closed, f"the wave decays in {decay:.2f} s: the scheme is far too dissipative"


def test_free_sloshing_period(request, free_sloshing):
    scheme, period, closed, _, _ = free_sloshing
    finding(request, "free_sloshing_period", scheme)
    # 3 %: the linear period of a wave of 10 % of the depth (ka = 0.13 at kh = 1.26: the
    # third-order shift of Tadjbakhsh & Keller is below 0.1 %, the viscous one far less)
    # from a damped-cosine fit over 3 periods
    assert abs(period / closed - 1) < 0.03, f"period {period:.4f} s vs closed form {closed:.4f} s"
