"""Wall pressure models on the still lattice, where the answer is known exactly."""
import numpy as np
import pytest

from mps.particles import FLUID
from mps.step import MpsSolver
from slosh.case import load_case

RHO, G = 1000.0, 9.81


def _still_tank(wall_pressure):
    case = load_case("hydrostatic", ["mps.spacing=0.01", f"mps.wall_pressure={wall_pressure}"])
    solver = MpsSolver(case)
    pairs, small, _ = solver._pairs(0.0)
    y = solver.position[:, 1]
    top = y[solver.kind == FLUID].max()
    return solver, small, RHO * G * (top - y)


def test_adami_extrapolation_continues_the_hydrostatic_field():
    """Adami, Hu & Adams (2012) eq. 27, ``P_w = sum w (P_f + rho (g - a_w).(r_w - r_f)) / sum w``:
    for fluid pressures on the line ``rho g (top - y)`` every rigid particle with fluid
    neighbours gets the same line's value at its own height, to round-off (a rigid
    particle below the fluid higher, one beside it above the surface negative).  The
    sign of the hydrostatic term was reversed before 2026-12-21: a wall particle half a
    spacing under the fluid then read 2 rho g l0 less than this."""
    solver, small, line = _still_tank("adami-2012")
    nf = solver.n_fluid
    pressure = np.zeros(solver.size)
    pressure[:nf] = line[:nf]
    solver.walls.rigid_pressure(small, pressure, 0.0)
    wet = np.zeros(solver.size, dtype=bool)
    wet[small.j[(small.i < nf) & (small.j >= nf)]] = True
    assert wet[nf:].sum() > 100
    np.testing.assert_allclose(pressure[wet], line[wet], atol=1e-9 * RHO * G)


def test_initial_pressure_loads_only_the_walls_the_liquid_touches():
    """At t = 0 the fluid and the wall particles it touches (a fluid particle within the
    number-density radius) hold ``rho g (top - y)``; dummies and dry walls hold 0.  A
    released column's dry floor and far wall held the column's hydrostatic pressure
    before 2026-12-25, so the far-wall probe of a dam break read 4.2 kPa at t = 0 on
    the MARIN case (0 from the first step on), a false first impact."""
    from mps.particles import DUMMY, WALL  # noqa: PLC0415
    from scipy.spatial import cKDTree  # noqa: PLC0415
    case = load_case("dambreak-zhou-1999", ["mps.spacing=0.02"])
    solver = MpsSolver(case)
    y = solver.position[:, 1]
    fluid, walls = solver.kind == FLUID, solver.kind == WALL
    top = y[fluid].max()
    gap, _ = cKDTree(solver.position[fluid]).query(solver.position[walls])
    touched = np.zeros(solver.size, dtype=bool)
    touched[np.flatnonzero(walls)[gap < solver.re_s]] = True
    expected = np.where(fluid | touched, RHO * G * np.maximum(top - y, 0), 0.0)
    assert np.array_equal(solver.pressure, expected)
    assert touched.sum() > 0 and (walls & ~touched & (y < top)).sum() > 0   # both kinds of wall below the top
    assert not solver.pressure[solver.kind == DUMMY].any()
    # the far-wall probe's reading at t = 0, as the run writes it
    from mps.measure import Probes  # noqa: PLC0415
    assert Probes(solver)(0.0)[0] == 0.0


def test_a_box_on_the_floor_carries_the_hydrostatic_load(tmp_path):
    """A still tank with a box on its floor (tank.obstacles, 0.1 m long and 0.04 m high
    under 0.1 m of water, 5 mm spacing, the consistent scheme, whose still tank stays at
    rest): probes on the box's side and top read the tank floor's pressure less rho g
    times their height above the floor, and the gauge over the box reads the water above
    it.  Differences from the floor probe cancel what every probe shares (the surface
    row's centres at P = 0, half a spacing below the surface: -rho g l0 / 2 = -24.5 Pa);
    5 % of the 0.04 m head is 20 Pa, 0.4 rho g l0.  Measured 2026-12-25 over the last
    0.5 s of 1 s: top -0.02 %, side -3.0 % (over the last 0.5 s of 2 s: -0.15 % and -3.1 %,
    and stabilised -0.4 % and -3.0 %); over the box 0.05977 m of water (0.06 m), within the
    0.3 l0 of test_hydrostatic_surface_stays_at_depth."""
    from mps.runner import run_case  # noqa: PLC0415
    from slosh.results import load_run  # noqa: PLC0415
    case = load_case("hydrostatic", [
        "tank.obstacles=[{x=[0.15, 0.25], y=[0.0, 0.04]}]", "mps.scheme=consistent", "run.duration=1.0",
        "run.frame_interval=0", "gauges=[{name='over', x=0.2}]",
        "probes=[{name='floor', x=0.075, y=0.0}, {name='side', x=0.15, y=0.02}, {name='top', x=0.2, y=0.04}]"])
    run_case(case, tmp_path)
    run = load_run(tmp_path)
    late = run.probe_t >= run.probe_t[-1] - 0.5
    mean = {name: run.probes[name][late].mean() for name in ("floor", "side", "top")}
    rho_g = case.liquid.density * case.liquid.gravity
    for name, height in (("side", 0.02), ("top", 0.04)):
        drop = mean["floor"] - mean[name]
        assert abs(drop / (rho_g * height) - 1) < 0.05, f"{name}: {drop:.1f} Pa below the floor, rho g y = {rho_g * height:.1f}"
    over = run.gauges["over"][run.gauge_t >= run.gauge_t[-1] - 0.5].mean()
    assert abs(over - 0.06) < 0.3 * case.mps.spacing, f"water over the box {over:.5f} m"
