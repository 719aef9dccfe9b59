"""Bad input is refused before any work, with a message naming key, value and what is allowed."""
import re

import pytest

from slosh.case import load_case
from slosh.cli import main
from slosh.errors import CaseError


def refused(overrides, *fragments, case="spheric10-roof"):
    with pytest.raises(CaseError) as info:
        load_case(case, overrides)
    message = str(info.value)
    for fragment in fragments:
        assert re.search(fragment, message), message
    return message


def test_unknown_key():
    refused(["mps.spacng=0.01"], r"mps\.spacng", r"unknown key", r"allowed keys: .*spacing")


def test_unknown_top_level_table():
    refused(["solver.x=1"], r"solver", r"unknown key")


@pytest.mark.parametrize("key,registry_member", [
    ("weight", "zhang-wan-2011"), ("gradient", "tanaka-masunaga-2010"),
    ("free_surface", "asymmetry"), ("ppe_source", "mixed"), ("wall_pressure", "adami-2012"),
    ("pressure_equation", "first-order-consistent")])
def test_unknown_variant_lists_valid_names(key, registry_member):
    refused([f"mps.{key}='nonsense'"], rf"mps\.{key} = 'nonsense'", r"valid names", registry_member)


def test_fill_outside_unit_interval():
    refused(["liquid.fill_ratio=1.2", "liquid.depth=nan"], r"liquid")
    with pytest.raises(CaseError, match=r"liquid\.fill_ratio = 1\.2.*\(0, 1\)"):
        load_case("thesis-surge-2d", ["liquid.fill_ratio=1.2"])
    with pytest.raises(CaseError, match=r"liquid\.fill_ratio = 0\.0"):
        load_case("thesis-surge-2d", ["liquid.fill_ratio=0.0"])


def test_probe_not_on_a_wall():
    refused(["probes=[{name='p', x=0.3, y=0.2}]"], r"probes\[0\]", r"must lie on a wall")


def test_gauge_outside_tank():
    refused(["gauges=[{name='g', x=1.5}]"], r"gauges\[0\]\.x = 1\.5", r"inside the tank")


def test_spacing_too_coarse():
    refused(["mps.spacing=0.05"], r"mps\.spacing = 0\.05", r"too coarse", r"at least 8")


@pytest.mark.parametrize("value", ["0.0", "-1.0"])
def test_non_positive_duration(value):
    refused([f"run.duration={value}"], r"run\.duration", r"must be > 0")


def test_table_file_missing(tmp_path):
    refused(["motion.kind='table'", "motion.file='nowhere.csv'", "motion.period=1.0"],
            r"motion\.file = 'nowhere\.csv'", r"file not found")


def test_table_file_unsorted(tmp_path):
    table = tmp_path / "m.csv"
    table.write_text("t,roll\n0,0\n0.2,0.01\n0.1,0.02\n0.3,0.0\n")
    refused(["motion.kind='table'", f"motion.file='{table}'"], r"motion\.file", r"strictly increasing")


def test_period_and_ratio_both_given():
    refused(["motion.period_ratio=1.0"], r"motion\.period", r"exactly one")


def test_cli_reports_error_and_exit_code(capsys, tmp_path):
    code = main(["run", "spheric10-roof", "--set", "mps.weight='gauss'", "--out", str(tmp_path / "r")])
    assert code == 2
    err = capsys.readouterr().err
    assert "mps.weight = 'gauss'" in err and "koshizuka-1996" in err
    assert not (tmp_path / "r").exists()  # refused before any work


@pytest.mark.parametrize("overrides,key,value", [
    (["mps.pressure_equation='first-order-consistent'", "mps.pressure_solver='direct'"], "wall_pressure", "koshizuka-1996"),
    (["mps.pressure_equation='first-order-consistent'", "mps.wall_pressure='adami-2012'"], "pressure_solver", "amg-cg"),
    (["mps.scheme='consistent'", "mps.pressure_solver='jacobi-cg'"], "pressure_solver", "jacobi-cg")])
def test_consistent_equation_refuses_what_it_cannot_use(overrides, key, value):
    # its rigid pressures are the fluid's extrapolated, and its matrix is not symmetric (no CG)
    allowed = {"wall_pressure": "adami-2012", "pressure_solver": "amg-bicgstab or direct"}[key]
    refused(overrides, rf"mps\.{key} = '?{value}'?", r"first-order-consistent needs", allowed)


@pytest.mark.parametrize("value", ["-0.1", "1.0"])
def test_preconditioner_drop_outside_range(value):
    refused([f"mps.preconditioner_drop={value}"], r"mps\.preconditioner_drop", r"\[0, 1\)")


def test_run_longer_than_the_motion_table(tmp_path):
    table = tmp_path / "m.csv"
    table.write_text("t,roll\n0,0\n0.1,0.01\n0.2,0.02\n0.3,0.0\n")
    # the tank would stop dead at the table's end: refused before any work
    refused(["motion.kind='table'", f"motion.file='{table}'", "run.duration=0.5"], r"run\.duration", r"covers 0 to 0\.3 s")


@pytest.mark.parametrize("value", ["-0.1", "1.5"])
def test_courant_advection_outside_range(value):
    refused([f"mps.courant_advection={value}"], r"mps\.courant_advection", r"\[0\.0, 1\.0\]")


def test_count_asymmetry_outside_range():
    refused(["mps.count_asymmetry=1.5"], r"mps\.count_asymmetry", r"\[0\.0, 1\.0\]")


def test_neighbour_prefetch_needs_a_skin():
    refused(["mps.neighbour_prefetch=true", "mps.verlet_skin=0"], r"mps\.neighbour_prefetch = True",
            r"needs mps\.verlet_skin > 0")


def test_preconditioner_refresh_needs_a_multigrid_solver():
    refused(["mps.preconditioner_refresh=true", "mps.pressure_solver='jacobi-cg'"], r"mps\.preconditioner_refresh = True",
            r"amg-cg and amg-bicgstab only, not mps\.pressure_solver = 'jacobi-cg'")


def test_correction_displacement_limit_outside_its_range_is_refused():
    refused(["mps.max_correction_displacement=-1"], r"mps\.max_correction_displacement = -1",
            r"0 \(off\) or a positive number of spacings up to 10")
    refused(["mps.max_correction_displacement=20"], r"mps\.max_correction_displacement = 20", r"up to 10")


# --------------------------------------------------------------------------- obstacles
def test_obstacle_outside_the_tank_or_inverted():
    refused(["tank.obstacles=[{x=[0.5, 1.2], y=[0.0, 0.1]}]"], r"tank\.obstacles\[0\]\.x = \[0\.5, 1\.2\]",
            r"0 <= low < high <= 0\.9 m")
    refused(["tank.obstacles=[{x=[0.5, 0.4], y=[0.0, 0.1]}]"], r"tank\.obstacles\[0\]\.x", r"low < high")
    refused(["tank.obstacles=[{x=[0.5], y=[0.0, 0.1]}]"], r"tank\.obstacles\[0\]\.x = \[0\.5\]", r"\[low, high\]")


def test_obstacle_across_the_width_of_a_2d_tank():
    refused(["tank.obstacles=[{x=[0.4, 0.5], y=[0.0, 0.1], z=[0.0, 0.1]}]"], r"tank\.obstacles\[0\]\.z",
            r"2D tank has no width")


def test_obstacle_too_thin_for_the_spacing():
    # 0.02 m between liquid on both sides, at 5 mm and a 4.01-spacing Laplacian radius
    refused(["tank.obstacles=[{x=[0.40, 0.42], y=[0.0, 0.1]}]"], r"tank\.obstacles\[0\]\.x = \[0\.4, 0\.42\]",
            r"at least mps\.re_laplacian spacings \(0\.02005 m\)")
    load_case("spheric10-roof", ["tank.obstacles=[{x=[0.40, 0.421], y=[0.0, 0.1]}]"])   # thick enough


def test_probe_on_an_obstacle_face_is_accepted_and_inside_it_refused():
    box = "tank.obstacles=[{x=[0.40, 0.45], y=[0.0, 0.1]}]"
    case = load_case("spheric10-roof", [box, "probes=[{name='face', x=0.40, y=0.05}]"])
    assert case.probes[0].name == "face"
    refused([box, "probes=[{name='in', x=0.425, y=0.04}]"], r"probes\[0\]", r"wall, baffle or obstacle face",
            r"0\.025 m from the nearest")


def test_natural_period_of_a_tank_with_obstacles_is_refused():
    refused(["tank.obstacles=[{x=[0.40, 0.45], y=[0.0, 0.1]}]"], r"tank\.obstacles", r"give motion\.period",
            case="spheric10-roof-water")


@pytest.mark.parametrize("baffle, allowed", [
    ("{orientation='bottom', position=0.01, size=0.1, thickness=0.04}", r"x = 0\.01 \+- thickness / 2.*\[0, 0\.9\]"),
    ("{orientation='horizontal', position=0.5, size=0.2, thickness=0.03}", r"y = 0\.5 \+- thickness / 2.*\[0, 0\.508\]"),
])
def test_baffle_thicker_than_the_room_beside_it(baffle, allowed):
    # a plate's thickness reaching through the tank's wall: refused by its thickness
    refused([f"tank.baffles=[{baffle}]"], r"tank\.baffles\[0\]\.thickness = 0\.0[34]", allowed)
