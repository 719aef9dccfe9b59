"""Every shipped case loads and runs a few MPS steps at coarse spacing."""
import math

import numpy as np
import pytest

from slosh.case import list_cases, load_case, obstacle_spacing_limit
from slosh.results import force_columns, load_run
from mps.runner import run_case


def coarse(case_name):
    case = load_case(case_name)
    smallest = case.depth if case.liquid.column is None else min(case.liquid.column.width, case.depth)
    spacing = smallest / 8.5          # just finer than the coarsest allowed (8 particles over the depth)
    if case.dimension == 3:
        spacing = max(spacing, 0.015)
    spacing = min(spacing, 0.99 * obstacle_spacing_limit(case))   # obstacles thick enough (slosh.case)
    return load_case(case_name, [f"mps.spacing={spacing}", "run.frame_interval=0"])


@pytest.mark.parametrize("name", list_cases())
def test_shipped_case_runs(name, tmp_path):
    case = coarse(name)
    manifest = run_case(case, tmp_path, max_steps=3)
    assert manifest["steps"] == 3
    run = load_run(tmp_path)
    assert list(run.probes) == [p.name for p in case.probes]
    assert list(run.gauges) == [g.name for g in case.gauges]
    assert np.all(np.isfinite(run.probe_t)) and all(np.all(np.isfinite(v)) for v in run.probes.values())
    assert list(run.forces) == force_columns(case.dimension)
    assert all(np.all(np.isfinite(v)) for v in run.forces.values())


def test_period_ratio_resolves_to_closed_form():
    case = load_case("spheric10-roof-water")
    k = math.pi / 0.9
    t1 = 2 * math.pi / math.sqrt(9.81 * k * math.tanh(k * 0.3556))
    assert case.motion.period == pytest.approx(t1, rel=1e-12)


@pytest.mark.parametrize("overrides", [
    [], ["tank.baffles=[{orientation='bottom', position=0.3, size=0.05}]"], ["liquid.depth=0.15"]])
def test_natural_period_from_run_manifest_matches_the_case(overrides):
    """Comparators read the case back from run.json as plain data; the first natural
    period they derive from it is the case's own (baffles included: the baffled section's
    comes from the finite-element modes, not the rectangle's closed form)."""
    from slosh.case import first_natural_period, first_natural_period_of  # noqa: PLC0415
    case = load_case("free-sloshing", overrides)
    expected = first_natural_period(case.tank, case.depth, case.liquid.gravity)
    assert first_natural_period_of(case.to_dict()) == pytest.approx(expected, rel=1e-12)
    if case.tank.baffles:   # the baffle lowers the frequency: not the rectangle's period
        k = math.pi / case.tank.length
        rectangle = 2 * math.pi / math.sqrt(case.liquid.gravity * k * math.tanh(k * case.depth))
        assert expected > 1.001 * rectangle


def test_motion_table_in_degrees_with_source_notes(tmp_path):
    from slosh.motion import TankMotion, table_period
    t = np.arange(0.0, 6.0, 0.01)
    path = tmp_path / "m.csv"
    path.write_text("# measured roll, degrees\n# source: somewhere\nt,roll_deg\n"
                    + "\n".join(f"{a:.2f},{4 * math.sin(2 * math.pi * a / 1.5):.9f}" for a in t) + "\n")
    case = load_case("spheric10-lateral-water", ["motion.kind='table'", f"motion.file='{path}'", "run.duration=5.0"])
    pos, vel = TankMotion(case).dof(0.3)
    # degrees converted to radians; the cubic spline through 0.01 s rows of a 1.5 s
    # sine is exact to ~1e-9 rad in position and ~1e-6 rad/s in rate
    assert pos["roll"] == pytest.approx(math.radians(4) * math.sin(2 * math.pi * 0.3 / 1.5), abs=1e-8)
    assert vel["roll"] == pytest.approx(math.radians(4) * 2 * math.pi / 1.5 * math.cos(2 * math.pi * 0.3 / 1.5), abs=1e-5)
    # the period from the upward zero crossings (4 whole periods in the record)
    assert table_period(path) == pytest.approx(1.5, rel=1e-4)


def test_spheric10_motion_table_matches_its_source_and_sign():
    from comparisons.compare import excitation_period
    from slosh.motion import TankMotion
    case = load_case("spheric10-lateral-water")
    assert case.motion.kind == "table"
    motion = TankMotion(case)
    # rows copied from the source (degrees): 0.5 s -> 3.7748502, 1.4 s -> -4.0530931
    assert motion.dof(0.5)[0]["roll"] == pytest.approx(math.radians(3.7748502), abs=1e-9)
    assert motion.dof(1.4)[0]["roll"] == pytest.approx(math.radians(-4.0530931), abs=1e-9)
    # the tank starts from rest (the measured motion, not a sine at full rate)
    assert abs(motion.dof(0.0)[1]["roll"]) < 0.02
    # the period of the tabulated motion, which the impact cycles use: the mean spacing of
    # the experiment's four impacts is (7.3032 - 2.3749) / 3 = 1.643 s
    assert excitation_period(case.to_dict()) == pytest.approx(1.637, abs=0.005)
