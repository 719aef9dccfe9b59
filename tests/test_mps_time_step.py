"""The adaptive step: one Courant number on sqrt(g h), another (optionally) on the flow's speed."""
import math

import numpy as np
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


def _droplet(s, height, speed):
    """The top row's middle particle moved ``height`` above the still surface (10 l0
    and more from the 0.4 m tank's side walls), flying up at ``speed``."""
    x = s.position[:s.n_fluid]
    row = np.flatnonzero(x[:, 1] > x[:, 1].max() - 0.5 * s.l0)
    top = int(row[np.abs(x[row, 0] - 0.2).argmin()])
    s.position[top, 1] = x[:, 1].max() + height
    s.velocity[:s.n_fluid] = 0.0
    s.velocity[top] = (0.0, speed)
    return top


def test_isolated_droplet_takes_its_step_from_its_gap():
    """``courant_isolated``: a droplet 10 l0 above the liquid at 5 sqrt(g h) has 10.05 l0 to
    the nearest particle (diagonally below), so it may move (10 - 2.1) l0 / 2 = 3.95 l0 a step and counts as
    5 sqrt(g h) x 0.4 / 3.95; the still liquid then keeps sqrt(g h)'s step.  Without the
    rule the droplet sets the step, 0.4 l0 / (5 sqrt(g h)).  Exact up to round-off."""
    for on in (False, True):
        s = _solver("mps.courant=0.2", "mps.courant_advection=0.4", f"mps.courant_isolated={str(on).lower()}")
        wave = math.sqrt(s.case.liquid.gravity * s.case.depth)
        top = _droplet(s, 10 * s.l0, 5 * wave)
        others = np.delete(s.position[:s.size], top, axis=0)
        gap = np.linalg.norm(others - s.position[top], axis=1).min()
        assert 10 * s.l0 < gap < 10.1 * s.l0   # its old place is empty: the next is diagonal
        if on:
            speed2 = np.einsum("nd,nd->n", s.velocity[:s.n_fluid], s.velocity[:s.n_fluid])
            assert s._isolated_speed(speed2, 0.4, 2 * wave) == pytest.approx(5 * wave * 0.4 * s.l0 / (0.5 * (gap - s.re_s)),
                                                                     rel=1e-12)
            assert s.time_step() == pytest.approx(0.2 * s.l0 / wave, rel=1e-12)
            assert s.isolated_steps == 1
        else:
            assert s.time_step() == pytest.approx(0.4 * s.l0 / (5 * wave), rel=1e-12)


@pytest.mark.parametrize("height", [1.0, 3.5])
def test_particle_within_the_laplacian_radius_keeps_the_plain_limit(height):
    """A particle within ``re_l`` (4.01 l0) of another is not isolated, whatever the rule:
    at 1 l0 and 3.5 l0 above the surface, at 5 sqrt(g h), it sets the step as without it."""
    s = _solver("mps.courant=0.2", "mps.courant_advection=0.4", "mps.courant_isolated=true")
    wave = math.sqrt(s.case.liquid.gravity * s.case.depth)
    _droplet(s, height * s.l0, 5 * wave)
    assert s.time_step() == pytest.approx(0.4 * s.l0 / (5 * wave), rel=1e-12)
    assert s.isolated_steps == 0


def test_isolated_rule_changes_nothing_where_no_particle_is_isolated():
    """The still tank: the rule is never consulted (sqrt(g h) binds), the steps are the same
    bit for bit over 20 steps."""
    runs = []
    for on in ("false", "true"):
        s = _solver("mps.courant=0.2", "mps.courant_advection=0.4", f"mps.courant_isolated={on}")
        runs.append([s.step().dt for _ in range(20)] + [s.pressure.copy()])
        assert s.isolated_steps == 0
    assert runs[0][:-1] == runs[1][:-1]
    assert np.array_equal(runs[0][-1], runs[1][-1])
