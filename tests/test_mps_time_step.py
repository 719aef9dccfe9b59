"""The adaptive step: one Courant number on sqrt(g h), another (optionally) on the flow's speed."""
import math

import numpy as np
import pytest

from mps.step import MpsSolver
from slosh.errors import NumericalFailure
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


@pytest.mark.parametrize("droplet", [False, True])
def test_isolated_speed_from_the_list_is_the_trees(droplet):
    """Where the list in use shows the fastest particle a neighbour within re_l, the
    isolated rule takes its speed without a k-d tree (MpsSolver._connected); the result
    is the tree's to the bit.  A droplet thrown 10 l0 up, fastest and isolated, goes to
    the tree either way."""
    s = _solver("mps.courant=0.2", "mps.courant_advection=0.4", "mps.courant_isolated=true")
    s.step()                                          # a list in use
    wave = math.sqrt(s.case.liquid.gravity * s.case.depth)
    rng = np.random.default_rng(2)
    s.velocity[:s.n_fluid] = rng.normal(0, 2 * wave, size=(s.n_fluid, s.dim))
    if droplet:
        top = _droplet(s, 10 * s.l0, 8 * wave)
        s.velocity[:s.n_fluid] = rng.normal(0, 0.5 * wave, size=(s.n_fluid, s.dim))
        s.velocity[top] = (0.0, 8 * wave)
    speed2 = np.einsum("nd,nd->n", s.velocity[:s.n_fluid], s.velocity[:s.n_fluid])
    fastest = int(np.argmax(speed2))
    assert s._connected(fastest) is (not droplet)
    mine = s._isolated_speed(speed2, 0.4, wave)
    s._connected = lambda k: False                    # the tree alone
    assert mine == s._isolated_speed(speed2, 0.4, wave)
    assert (mine < math.sqrt(speed2.max())) is droplet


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


def _kicked(displacement, *overrides):
    """A still tank whose gradient gets an extra term on one bottom particle, sized so
    that the pressure correction alone moves it ``displacement`` spacings up in a step
    of the Courant step ``dt0`` (the move grows as dt^2).  A skinless list and the
    direct solver make a step a function of the state alone (no list or hierarchy kept
    from an earlier attempt), so the steps below can be compared bit for bit."""
    s = _solver("mps.verlet_skin=0", "mps.pressure_solver=direct", *overrides)
    dt0 = s.time_step()
    x = s.position[:s.n_fluid]
    k = int(np.flatnonzero(x[:, 1] == x[:, 1].min())[len(x) % 7])
    kick = np.zeros((s.size, s.dim))
    kick[k, 1] = -displacement * s.l0 * s.rho / dt0**2   # -dt^2 / rho grad P = displacement l0
    base = s.gradient
    s.gradient = lambda *args: base(*args) + kick
    return s, dt0, k


def test_a_step_that_moves_a_particle_beyond_the_limit_is_taken_again_with_half_the_step():
    """``mps.max_correction_displacement`` (1 l0 by default): a kick that moves a particle 2.5 l0
    in the Courant step moves it 0.625 l0 in half of it, so the step is taken once again,
    with half the step; the result is the step taken directly with that step, to the bit.
    With the limit off the particle moves the 2.5 l0."""
    s, dt0, k = _kicked(2.5)
    start = s.position[k].copy()
    stats = s.step()
    assert stats.dt == 0.5 * dt0 and s.rejected_steps == 1 and s.t == 0.5 * dt0
    assert 0.5 < (s.position[k, 1] - start[1]) / s.l0 < 0.7
    direct, _, _ = _kicked(2.5, "mps.max_correction_displacement=0")
    direct.time_step = lambda: 0.5 * dt0
    direct.step()
    for key in ("position", "velocity", "pressure", "surface"):
        assert np.array_equal(getattr(s, key), getattr(direct, key)), key
    off, _, _ = _kicked(2.5, "mps.max_correction_displacement=0")
    off.step()
    assert off.rejected_steps == 0 and (off.position[k, 1] - start[1]) / off.l0 > 2.4


def test_a_step_halved_as_often_as_allowed_is_taken_as_it_comes():
    """A kick of 100 l0 still moves the particle 100 / 8^2 = 1.56 l0 after the three
    halvings (STEP_RETRIES): that step is taken, and the run's own checks judge it (here
    the particle's 124 m/s, above the tank's physical bound of 48.5 m/s)."""
    s, dt0, k = _kicked(100.0)
    start = s.position[k].copy()
    assert MpsSolver.STEP_RETRIES == 3
    with pytest.raises(NumericalFailure, match="above the physical bound"):
        s.step()
    assert s.t == dt0 / 8 and s.rejected_steps == 3
    assert 1.4 < (s.position[k, 1] - start[1]) / s.l0 < 1.7


def test_a_droplet_that_the_isolated_rule_lets_cross_more_than_a_spacing_is_not_held_back():
    """The limit is on the move beyond ``r + dt u``, not on the whole move: a droplet 10 l0
    above the liquid at 8 sqrt(g h), which ``courant_isolated`` lets take the liquid's
    step (it counts as 8 x 0.4 / 3.97 sqrt(g h)), flies 1.6 l0 in it and the step stands."""
    s = _solver("mps.courant=0.2", "mps.courant_advection=0.4", "mps.courant_isolated=true")
    wave = math.sqrt(s.case.liquid.gravity * s.case.depth)
    top = _droplet(s, 10 * s.l0, 8 * wave)
    start = s.position[top].copy()
    stats = s.step()
    assert stats.dt == pytest.approx(0.2 * s.l0 / wave, rel=1e-12) and s.rejected_steps == 0
    assert (s.position[top, 1] - start[1]) / s.l0 == pytest.approx(1.6, abs=0.01)


@pytest.mark.parametrize("fault", ["nan-position", "inf-velocity", "outside", "fine"])
def test_the_state_check_names_the_particle_it_stops_for(fault):
    """MpsSolver._check (whole-array tests first, the per-particle masks only to name
    the failure): a NaN position, an infinite velocity and a particle more than a
    spacing outside the tank each stop the run naming how many and the first; a sound
    state passes and returns the tank-frame positions."""
    s = _solver()
    k = 7
    if fault == "nan-position":
        s.position[k, 1] = np.nan
    elif fault == "inf-velocity":
        s.velocity[k + 1, 0] = np.inf
    elif fault == "outside":
        s.position[k, 0] = -1.5 * s.l0
    if fault == "fine":
        np.testing.assert_array_equal(s._check(s.t), s.fluid_tank_frame())
        return
    message = {"nan-position": f"NaN/Inf in 1 fluid particles \\(first: particle {k}\\)",
               "inf-velocity": f"NaN/Inf in 1 fluid particles \\(first: particle {k + 1}\\)",
               "outside": f"1 fluid particles left the tank \\(first: particle {k} "}[fault]
    with pytest.raises(NumericalFailure, match=message):
        s._check(s.t)


def test_a_step_that_carries_a_particle_out_through_a_wall_is_taken_again_with_half_the_step():
    """A surface particle in the middle of the still tank thrown up at 25 m/s (a fixed
    10 ms step, so the Courant limit does not shorten it) would end 4.5 l0 above the
    roof, beyond the one spacing after which _check stops the run, and beyond every
    rigid particle's reach: nothing acts on it, so the displacement limit (on r + dt u)
    sees nothing.  The step is taken again with half the step, which leaves it in the
    air under the roof.  Without the retries (mps.max_correction_displacement = 0) the
    run stops, naming it."""
    def thrown(*overrides):
        s = _solver("mps.dt=0.01", *overrides)
        x = s.position[:s.n_fluid]
        middle = np.flatnonzero(np.abs(x[:, 0] - 0.2) < s.l0)
        k = int(middle[np.argmax(x[middle, 1])])
        height = s.case.tank.height
        s.velocity[k, 1] = (height - x[k, 1] + 4.5 * s.l0) / 0.01
        return s, k, height

    s, k, height = thrown()
    stats = s.step()
    assert stats.dt == pytest.approx(0.005) and s.rejected_steps == 1 and s.outside_retries == 1
    assert 0.5 * height < s.fluid_tank_frame()[k, 1] < height - 2 * s.l0      # in the air under the roof
    off, k, _ = thrown("mps.max_correction_displacement=0")
    with pytest.raises(NumericalFailure, match=f"1 fluid particles left the tank \\(first: particle {k} "):
        off.step()
