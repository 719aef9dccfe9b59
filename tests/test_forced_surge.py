"""Small-amplitude forced surge (cases.md D): every method follows the linear modal
solution (reference.linear) at the forcing period, in the wave gauges, the wall
pressures and the force and moment on the tank (``forces.csv``).

The case (``cases/forced-surge.toml``) surges the free-sloshing tank at 1.3 times its
first natural period, 5 mm, ramped in over one period.  Starting from rest leaves a free
oscillation at the natural period as large as the forced one (linear theory without
damping keeps it for ever), so each signal is fitted, after the ramp, with the forcing
period and a free period of its own (``comparisons.metrics.forced_and_free``): a
method's natural period may differ from the linear one by a per cent or two, and a fit
at the wrong one would bias the forced amplitude over three periods.

Tolerances, for the response at the forcing period:

- amplitude 5 % for the pressures, the force and the moment: linear theory's own error
  in the first harmonic is of third order at a forcing away from resonance (epsilon^2
  with epsilon = eta / h = 0.09: about 1 %), and 30 particles or cells over the depth
  resolve a wave of 0.5 m; the rigid liquid alone (M x'', no sloshing) is 44 % short
  of the force, a flat surface 100 % short of the gauges;
- amplitude 8 % for the gauges: the forced wave is 8 mm, 1.2 particle spacings, and a
  gauge reads the column height from particles a spacing apart;
- phase 10 degrees: the lag of a first mode with a damping ratio of 4.6 %
  (tan(lag) = 2 zeta r / (1 - r^2), r = 1 / 1.3), several times the damping of these
  methods (stabilised MPS's free sloshing decays in 18 s, zeta = 0.8 %: 3 degrees);
- the free period 3 %: the free-sloshing check's tolerance (issue 2).
"""

import numpy as np
import pytest

from comparisons.metrics import forced_and_free
from slosh.case import load_case

from forced_response import Forcing, check_follows_linear, run_linear_of, run_mps_and_vof
from optional import skip_without_openfoam

CASE = load_case("forced-surge")
FORCING = Forcing(CASE)
T, T1 = FORCING.period, FORCING.natural_period
WINDOW = FORCING.window                   # after the one-period ramp
FREE = FORCING.free
MASS = CASE.liquid.density * CASE.tank.length * CASE.depth * CASE.tank.width


@pytest.fixture(scope="module")
def linear(tmp_path_factory):
    return run_linear_of(CASE, tmp_path_factory)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return run_mps_and_vof("forced-surge", tmp_path_factory)


@pytest.fixture(scope="module")
def mps(runs):
    return runs["mps"]


@pytest.fixture(scope="module")
def vof(runs):
    skip_without_openfoam()     # runs["vof"] is None exactly then
    return runs["vof"]


def test_linear_forced_response_is_the_case_description(linear):
    """The case's description quotes the linear solution after the ramp: 18.7 mm from
    rest at the walls and 5.65 N of force, forced and free together; the forced part
    alone is 8.1 mm and 2.79 N, 1.8 times the rigid liquid's M x'' (1.55 N)."""
    fx = forced_and_free(linear.force_t, linear.forces["Fx"], T, FREE, WINDOW)
    rigid = MASS * CASE.motion.amplitude * (2 * np.pi / T) ** 2
    assert fx["harmonics"][0]["amplitude"] == pytest.approx(2.79, rel=0.01)
    assert fx["harmonics"][0]["amplitude"] / rigid == pytest.approx(1.8, rel=0.01)
    late = linear.force_t > T
    assert np.abs(linear.forces["Fx"][late]).max() == pytest.approx(5.65, rel=0.01)
    eta = np.abs(linear.gauges["left"][linear.gauge_t > T] - CASE.depth).max()
    assert eta == pytest.approx(0.0187, rel=0.01)
    left = forced_and_free(linear.gauge_t, linear.gauges["left"], T, FREE, WINDOW)
    assert left["harmonics"][0]["amplitude"] == pytest.approx(0.0081, rel=0.01)
    assert fx["free_period_s"] == pytest.approx(T1, rel=1e-3)


def test_mps_follows_linear_theory(mps, linear):
    check_follows_linear(mps, linear, FORCING)
    # the weight: the mean of the interval means is -M g less the change of the liquid's
    # vertical momentum over the run divided by its 4.6 s (the sloshing's vertical
    # velocities, mm/s, make that 1e-4 of M g), and the lattice's mass is the case's
    # to the snapped 5e-6 of the tank; 2e-3 is what a wrong mass or gravity would break
    assert np.mean(mps.forces["Fy"]) == pytest.approx(-MASS * CASE.liquid.gravity, rel=2e-3)


@pytest.mark.openfoam
def test_vof_follows_linear_theory(vof, linear):
    check_follows_linear(vof, linear, FORCING)
    # the weight of both phases: the air adds rho_air / rho_water of the ullage's
    # volume, 0.12 % here
    air = CASE.vof.air_density * CASE.tank.length * (CASE.tank.height - CASE.depth) * CASE.tank.width
    assert np.mean(vof.forces["Fy"]) == pytest.approx(-(MASS + air) * CASE.liquid.gravity, rel=2e-3)
