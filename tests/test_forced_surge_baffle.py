"""Small-amplitude forced surge of the baffled tank (``cases/forced-surge-baffle.toml``):
where linear theory on the section's finite-element modes (reference.section) holds for a
baffled tank, and where it does not.

The free-sloshing-baffle tank (a 30 mm plate 60 % of the depth high at its centre, T1 =
1.015 s) surged 5 mm at 1.3 T1, ramped in over one period, each signal fitted after the
ramp at the forcing period beside a free oscillation at its own period
(tests/forced_response.py, as tests/test_forced_surge.py does).  The plate raises linear
theory's forced wave at the walls by 25 %, its moment by 25 % and its force by 8 % over the
plain tank's at the same forcing.  The flow separating at the plate's corners damps the
response, which potential flow cannot: the simulations lag linear theory by 6-16 degrees
(the plate's face by 20-54), where in the plain tank they lag by under 5 (a strict-xfail
finding below).  What linear theory still gives, and what is tested against it: the force
and moment on the tank at the forcing period and the free period.  The two methods, which
both model the separation, are tested against each other on the same loads; MPS's reading
of the 5.8 mm forced wave at the gauges changes by up to 18 % between runs whose forcing
period differed in its last bits, and is measured, not held.  (Those runs: the period is an
ARPACK eigenvalue, whose start vector SciPy drew from the operating system's entropy until
reference.modes seeded it on 2026-12-25; tests/test_reproducible.py.  Each run now repeats
bit for bit.)
"""
import dataclasses

import numpy as np
import pytest

from comparisons.metrics import forced_and_free, harmonic_error
from reference.linear import run_case as run_linear
from slosh.case import load_case
from slosh.results import load_run

from forced_response import Forcing, check_free_period, run_linear_of, run_mps_and_vof, series
from optional import skip_without_openfoam

CASE = load_case("forced-surge-baffle")
FORCING = Forcing(CASE)
#: Fx and Mz at the forcing period against linear theory: the forced-surge check's 5 % for a
#: potential flow, plus the separated flow's load on the plate's faces, which linear theory
#: lacks (the plate's face pressure differs from it by 13-19 %); under a third of the
#: plate's own 25 % on the moment
LOAD_TOLERANCE = 0.08


@pytest.fixture(scope="module")
def linear(tmp_path_factory):
    return run_linear_of(CASE, tmp_path_factory)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return run_mps_and_vof("forced-surge-baffle", tmp_path_factory)


def test_the_plate_changes_the_linear_response(tmp_path, linear):
    """The finite-element model of the baffled section (60 modes) against the closed form
    of the same tank without the plate, at the same forcing: the plate raises the forced
    wave at the wall by 25 % (5.80 against 4.33 mm), the moment by 25 % (0.440 against
    0.332 N m) and the force by 8 % (1.753 against 1.612 N).  Each is larger than what
    the checks below allow, so that they see the plate.  1 %: the fits' own spread."""
    assert linear.manifest["modes"] == "finite-element"
    plain_case = dataclasses.replace(CASE, tank=dataclasses.replace(CASE.tank, baffles=()), probes=CASE.probes[:2])
    run_linear(plain_case, tmp_path)
    plain = load_run(tmp_path)
    free_plain = (0.9 * 0.868, 1.1 * 0.868)          # the plain tank's first period, 0.868 s

    def amplitude(run, get, free):
        t, y = get(run)
        return forced_and_free(t, y, FORCING.period, free, FORCING.window)["harmonics"][0]["amplitude"]
    for get, ours, theirs in (
            (lambda r: (r.gauge_t, r.gauges["left"] - CASE.depth), 0.00580, 0.00433),
            (lambda r: (r.force_t, r.forces["Mz"]), 0.440, 0.332),
            (lambda r: (r.force_t, r.forces["Fx"]), 1.753, 1.612)):
        assert amplitude(linear, get, FORCING.free) == pytest.approx(ours, rel=0.01)
        assert amplitude(plain, get, free_plain) == pytest.approx(theirs, rel=0.01)


def check_loads(run, linear):
    assert run.complete
    for column in ("Fx", "Mz"):
        e = harmonic_error(run.force_t, run.forces[column], linear.force_t, linear.forces[column],
                           FORCING.period, FORCING.free, FORCING.window)
        assert abs(e["amplitude_error"]) < LOAD_TOLERANCE, (column, e)
    check_free_period(run, linear, FORCING)


def test_mps_loads_follow_linear_theory(runs, linear):
    """Stabilised MPS, 5 mm.  Measured 2026-12-25: Fx +2.7 %, Mz +3.1 % at the forcing
    period (two more runs, their periods apart in the last bits: +2.3 / +2.0 % and +2.7 /
    +2.9 %; the seeded period's run +2.9 / +3.1 %); free period 1.0146 s against 1.0150 s."""
    check_loads(runs["mps"], linear)


@pytest.mark.openfoam
def test_vof_loads_follow_linear_theory(runs, linear):
    """interFoam, 5 mm cells.  Measured 2026-12-25: Fx +3.3 %, Mz +5.7 %; free period
    1.0231 s against 1.0150 s."""
    skip_without_openfoam()
    check_loads(runs["vof"], linear)


@pytest.mark.openfoam
def test_mps_and_vof_agree_on_the_damped_loads(runs):
    """Both methods model the separated flow that linear theory lacks: their force and
    moment at the forcing period agree within 5 % in amplitude and 8 degrees in phase.
    Measured 2026-12-25 (MPS against interFoam, four runs of the same code: the working
    tree's and two clean checkouts', whose periods differed in the last bits, then the
    seeded period's): Fx -0.6, -0.9, -0.6, -0.4 %, 1.7-3.3 deg; Mz -2.4, -3.5, -2.6,
    -2.4 %, 3.9-6.4 deg.  The MPS runs differ by 1.1 % in the loads (interFoam's are
    identical; docs/findings.md).  5 %: the forced-surge check's; 8 degrees: the 10 it
    allows each method against linear theory less the 2-5 degrees by which its two
    methods agreed there.  The gauges are measured, not held: the forced wave is 5.8 mm,
    1.2 particle spacings, and the four MPS runs read its first harmonic -3.0 / -0.3,
    -6.5 / +4.8, -10.7 / -18.1 and -5.6 / -11.3 % from interFoam's (left / right); the
    wall pressures -7.3 to -0.8 %, the plate's face -26.8 to +21.3 %."""
    skip_without_openfoam()
    mps, vof = runs["mps"], runs["vof"]
    failures = []
    for column in ("Fx", "Mz"):
        e = harmonic_error(mps.force_t, mps.forces[column], vof.force_t, vof.forces[column],
                           FORCING.period, FORCING.free, FORCING.window)
        line = f"{column}: {100 * e['amplitude_error']:+.1f} %, {e['phase_error_deg']:+.1f} deg"
        print(line)
        if abs(e["amplitude_error"]) > 0.05 or abs(e["phase_error_deg"]) > 8.0:
            failures.append(line)
    assert not failures, failures


@pytest.mark.xfail(strict=True, reason="measured 2026-12-25: the plate's separated flow damps the response, which "
                   "potential flow cannot: MPS lags linear theory by 8-16 degrees in the gauges, wall pressures, force "
                   "and moment and by 54 at the plate's face (two more runs, their periods apart in the last bits: "
                   "7.7-13.7 and 14.2, 9.2-20.5 and 1.3; the seeded period's: 8.6-17.6 and 63.3); "
                   "interFoam by 6-11 and 20 (the plain tank's forced surge: under 5 degrees).  A finite-amplitude "
                   "damping: interFoam's gauges lag by 10.0, 6.0 and 3.5 degrees at 5, 2.5 and 1.25 mm (about A^0.75; "
                   "docs/findings.md), so linear theory is the flow's small-amplitude limit")
@pytest.mark.parametrize("method", ["mps", "vof"])
def test_phase_follows_linear_theory(runs, linear, method):
    if method == "vof":
        skip_without_openfoam()
    run = runs[method]
    lags = {}
    for (name, t, y, _), (_, tl, yl, _) in zip(series(run, CASE), series(linear, CASE)):
        lags[name] = harmonic_error(t, y, tl, yl, FORCING.period, FORCING.free, FORCING.window)["phase_error_deg"]
    # 10 degrees: the forced-surge check's
    assert np.all(np.abs(list(lags.values())) < 10.0), lags
