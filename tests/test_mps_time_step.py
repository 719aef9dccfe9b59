"""The adaptive step: one Courant number on sqrt(g h), another (optionally) on the flow's speed."""
import math

import pytest

from mps.step import MpsSolver
from slosh.case import load_case


def _solver(*overrides):
    # 10 mm still tank, 0.1 m deep: sqrt(g h) = 0.990 m/s, l0 / sqrt(g h) = 10.1 ms, so the
    # Courant floors below sit under the 1 ms cap only once dt_max is raised
    return MpsSolver(load_case("hydrostatic", ["mps.spacing=0.01", "mps.dt_max=1.0", *overrides]))


@pytest.mark.parametrize("speed", [0.5, 3.0])
def test_default_step_is_one_courant_number_on_the_larger_speed(speed):
    s = _solver("mps.courant=0.2")
    s.velocity[:s.n_fluid] = 0.0
    s.velocity[0, 0] = speed
    wave = math.sqrt(s.case.liquid.gravity * s.case.depth)
    assert s.time_step() == pytest.approx(0.2 * s.l0 / max(speed, wave), rel=1e-12)


def test_courant_advection_limits_only_the_flow_speed():
    """With ``courant_advection`` 0.4 the flow's speed gets 0.4 and sqrt(g h) keeps 0.2:
    a particle at 3 sqrt(g h) gives a step 2/3 of sqrt(g h)'s (not 1/3 as with one number),
    and a slow flow keeps sqrt(g h)'s step."""
    s = _solver("mps.courant=0.2", "mps.courant_advection=0.4")
    wave = math.sqrt(s.case.liquid.gravity * s.case.depth)
    s.velocity[:s.n_fluid] = 0.0
    s.velocity[0, 0] = 3 * wave
    assert s.time_step() == pytest.approx(0.4 * s.l0 / (3 * wave), rel=1e-12)
    s.velocity[0, 0] = 1.5 * wave
    assert s.time_step() == pytest.approx(0.2 * s.l0 / wave, rel=1e-12)
