"""The generated OpenFOAM case: safe dictionaries, mesh layout, probe placement, motion
choice (pure Python), and -- with OpenFOAM -- every shipped case's mesh passing checkMesh."""
import math
import tomllib

import numpy as np
import pytest

from comparisons.openfoam import foamdict
from comparisons.openfoam.checks import check_mesh
from comparisons.openfoam.mesh import COMMON_CELL_JUMP, COMMON_CELL_RANGE, cell_size, common_cell, plan_mesh
from comparisons.openfoam.motion import euler_xyz, representation
from comparisons.openfoam.runner import run_case
from comparisons.openfoam.sampling import plan_sampling
from slosh.case import CASES_DIR, case_from_dict, list_cases, load_case
from slosh.errors import CaseError, MissingDependency

from optional import requires_openfoam


def baffled_case(thin=0.0, thick=0.03, **vof):
    """spheric10-roof with one baffle of every orientation: a zero-thickness bottom plate,
    a thick roof plate and a zero-thickness horizontal shelf from the right wall."""
    data = tomllib.loads((CASES_DIR / "spheric10-roof.toml").read_text())
    data["name"] = "baffled"
    data["tank"]["baffles"] = [
        {"orientation": "bottom", "position": 0.3, "size": 0.15, "thickness": thin},
        {"orientation": "roof", "position": 0.6, "size": 0.1, "thickness": thick},
        {"orientation": "horizontal", "position": 0.2, "start": 0.65, "size": 0.25, "thickness": thin}]
    data["liquid"]["depth"] = 0.25
    data["probes"] += [{"name": "plate_left", "x": 0.3 - thin / 2, "y": 0.05},
                       {"name": "roof_plate", "x": 0.6 + thick / 2, "y": 0.45}]
    data["vof"] = {"cell_size": 0.02, **vof}
    return case_from_dict(data)


# ------------------------------------------------------------------ dictionaries are safe
def test_only_checked_words_and_finite_numbers_reach_a_dictionary():
    for bad in ("a;b", "#include", "$HOME", "x y", "a}", '"a;b"', "", "1abc"):
        with pytest.raises(ValueError):
            foamdict.word(bad)
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError):
            foamdict.number(bad)
    with pytest.raises(ValueError):
        foamdict.fmt(object())
    text = foamdict.body({"a": 1.5, "v": (0.0, -9.81, 0.0), "d": {"b": True}, '"alpha.*"': 2})
    assert "a               1.5;" in text and "(0 -9.81 0)" in text and "b               true;" in text


def test_vof_keys_are_validated():
    for key, value in (("vof.max_co", -1), ("vof.grading", 0.5), ("vof.cell_size", 0.0), ("vof.n_processes", 0),
                       ("vof.min_dt", 0.01), ("vof.nonsense", 1)):
        with pytest.raises(CaseError, match=key.split(".")[1]):
            load_case("hydrostatic", [f"{key}={value}"])


def test_chamfers_are_refused_with_a_reason():
    data = tomllib.loads((CASES_DIR / "hydrostatic.toml").read_text())
    data["tank"]["chamfers"] = [{"corner": "bottom-left", "horizontal": 0.05, "vertical": 0.05}]
    with pytest.raises(CaseError, match="chamfers"):
        plan_mesh(case_from_dict(data))


def test_missing_openfoam_names_the_install_command(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(MissingDependency, match="apt-get install -y openfoam"):
        run_case(load_case("hydrostatic"), tmp_path / "run")


# ------------------------------------------------------------------ mesh layout
def test_fill_level_and_baffles_lie_on_cell_faces():
    case = baffled_case()
    mesh = plan_mesh(case)
    y, x = mesh.y.nodes, mesh.x.nodes
    for value in (case.depth, 0.15, 0.2, 0.408):          # fill level, plate tops, shelf, roof-plate bottom
        assert np.min(np.abs(y - value)) < 1e-12
    for value in (0.3, 0.585, 0.615, 0.65):               # thin plate, thick plate faces, shelf start
        assert np.min(np.abs(x - value)) < 1e-12
    assert len(mesh.baffles.thin) == 2 and len(mesh.baffles.solid) == 1
    assert not mesh.in_solid(0.3, 0.05) and mesh.in_solid(0.6, 0.45)
    # the thick plate's block is left out: fewer cells than the full lattice
    full = mesh.x.n_cells * mesh.y.n_cells
    assert mesh.n_cells == full - 2 * 5    # the 30 mm x 100 mm plate covers 2 x 5 cells of 15 x 20 mm


def test_grading_shrinks_wall_cells_by_the_ratio():
    case = load_case("hydrostatic", ["vof.cell_size=0.01", "vof.grading=4"])
    mesh = plan_mesh(case)
    dx = mesh.x.sizes()
    # blockMesh's expansion ratio is exact per segment; the largest cell is within
    # 15 % of cell_size because the cell count is rounded
    assert dx[-1] / dx[0] == pytest.approx(1.0) and max(dx) / dx[0] == pytest.approx(4.0, rel=1e-9)
    assert max(dx) == pytest.approx(0.01, rel=0.15)
    assert mesh.x.nodes[-1] == pytest.approx(0.4) and mesh.y.nodes[-1] == pytest.approx(0.3)


@pytest.mark.parametrize("name", list_cases())
def test_cells_are_square_within_the_planner_tolerance(name):
    """Every shipped case's mesh at its default cell size: one cell size on every axis
    (square cells in 2D, cubes in 3D; why: mesh.common_cell), within
    COMMON_CELL_RANGE of the requested size, and no segment's cells more than
    COMMON_CELL_JUMP (1 %) from it, so no two cells differ by more than 2 %.  The 3D
    dam break against a box has no such size between 25 and 30.6 mm (its box, 0.16 x
    0.161 x 0.4 m, cuts the axes into eleven segments), so each segment is rounded to
    the requested 30 mm: its cells differ by up to 8.0 %."""
    case = load_case(name)
    mesh = plan_mesh(case)
    cell = cell_size(case)
    axes = [mesh.x, mesh.y] + ([mesh.z] if case.dimension == 3 else [])
    sizes = np.concatenate([a.sizes() for a in axes])
    lo, hi = COMMON_CELL_RANGE
    spread = sizes.max() / sizes.min()
    if name == "dambreak-kleefsman-2005":
        # each segment rounded to 30 mm: 29.8-32.2 mm
        assert spread < 1.081 and sizes.max() < 1.08 * cell
    else:
        assert lo * cell * (1 - COMMON_CELL_JUMP) <= sizes.min() and sizes.max() <= hi * cell * (1 + COMMON_CELL_JUMP)
        assert spread <= math.exp(2 * COMMON_CELL_JUMP)


def test_common_cell_prefers_the_requested_size_then_one_that_divides_every_segment():
    # one segment: its own length over the nearest whole count, as before
    assert common_cell([0.9], 0.005) == pytest.approx(0.005)
    # thesis-roll-2d at 25 mm: 2.0, 0.12 (liquid) and 0.48 m; 25 mm leaves 0.12 m as
    # 4.8 cells (24 mm, 4 % off); 2.0 m / 83 = 24.1 mm splits all three within 0.4 %
    # (0.12 / 5 and 0.48 / 20 = 24 mm) and is the nearest such size to 25 mm
    h = common_cell([2.0, 0.12, 0.48], 0.025)
    assert h == pytest.approx(2.0 / 83)
    case = load_case("thesis-roll-2d", ["vof.cell_size=0.025"])
    mesh = plan_mesh(case)
    assert mesh.x.counts == [83] and mesh.y.counts == [5, 20]
    # none within 1 % (a 30 mm plate beside 20 mm cells): the requested size itself
    assert common_cell([0.3, 0.03, 0.035, 0.25], 0.02) == 0.02


def test_2d_meshes_are_one_metre_thick():
    mesh = plan_mesh(load_case("spheric10-roof"))
    assert mesh.z.breaks == [0.0, 1.0] and mesh.z.counts == [1]
    assert cell_size(load_case("spheric10-roof")) == 0.005          # default: the MPS spacing


@pytest.mark.parametrize("name", list_cases())
def test_probes_sample_the_fluid_cell_next_to_their_wall(name):
    case = load_case(name)
    mesh = plan_mesh(case)
    plan = plan_sampling(case, mesh)
    for probe, point in zip(case.probes, plan.probe_points):
        px = (probe.x, probe.y, probe.z if probe.z is not None else None)
        # the sampled cell contains the probe (on its wall face, closed cell) ...
        for axis, c, q in zip((mesh.x, mesh.y, mesh.z), point, px):
            if q is None:
                continue
            k = axis.cell_index(c)
            assert axis.nodes[k] - 1e-12 <= q <= axis.nodes[k + 1] + 1e-12
        # ... and its centre is half a cell from the nearest wall, inside the tank
        gaps = {0: min(point[0], case.tank.length - point[0]) / mesh.x.size(point[0]),
                1: min(point[1], case.tank.height - point[1]) / mesh.y.size(point[1])}
        # or from the face of a thick baffle (a block left out of the mesh) it sits against
        for x0, x1, y0, y1 in mesh.baffles.solid:
            assert not mesh.in_solid(*point)
            if y0 <= point[1] <= y1:
                gaps[(0, "baffle")] = min(abs(point[0] - x0), abs(point[0] - x1)) / mesh.x.size(point[0])
            if x0 <= point[0] <= x1:
                gaps[(1, "baffle")] = min(abs(point[1] - y0), abs(point[1] - y1)) / mesh.y.size(point[1])
        # or from the obstacle face it sits against, outside the box
        for low, high in mesh.obstacles:
            assert not mesh.in_solid(*point)
            for axis, size in enumerate((mesh.x.size, mesh.y.size, mesh.z.size)):
                others = [k for k in range(3) if k != axis]
                if all(low[k] <= point[k] <= high[k] for k in others):
                    gaps[(axis, "box")] = min(abs(point[axis] - low[axis]), abs(point[axis] - high[axis])) \
                        / size(point[axis])
        assert min(gaps.values()) == pytest.approx(0.5, rel=1e-9)


def test_gauges_cover_the_whole_height():
    case = load_case("thesis-roll-2d")
    plan = plan_sampling(case, plan_mesh(case))
    for weights in plan.gauge_weights:
        assert weights.sum() == pytest.approx(case.tank.height)


def test_baffle_probes_sample_the_fluid_side():
    case = baffled_case()
    mesh = plan_mesh(case)
    plan = plan_sampling(case, mesh)
    points = dict(zip(plan.probe_names, plan.probe_points))
    assert points["plate_left"][0] < 0.3 and 0.3 - points["plate_left"][0] == pytest.approx(mesh.x.size(0.29) / 2)
    assert points["roof_plate"][0] > 0.615 and not mesh.in_solid(*points["roof_plate"][:2])


def test_obstacle_blocks_are_left_out_and_its_probes_sample_the_fluid_side():
    """A 3D box on the floor (tank.obstacles): the mesh is cut at its faces, the blocks
    inside it are not meshed (its faces become walls), and a probe on its upstream face
    samples the fluid cell in front of it."""
    case = load_case("dambreak-kleefsman-2005", ["vof.cell_size=0.04"])
    mesh = plan_mesh(case)
    (low, high), = mesh.obstacles
    assert low == (2.42, 0.0, 0.3) and high == (2.58, 0.161, 0.7)
    for axis, (a, b) in zip((mesh.x, mesh.y, mesh.z), zip(low, high)):
        assert any(abs(v - a) < 1e-12 for v in axis.breaks) and any(abs(v - b) < 1e-12 for v in axis.breaks)
    # the box's cells are the ones missing: 0.16 / 0.04 by 0.161 / 0.04 (4) by 0.4 / 0.04
    assert mesh.x.n_cells * mesh.y.n_cells * mesh.z.n_cells - mesh.n_cells == 4 * 4 * 10
    assert mesh.in_solid(2.5, 0.08, 0.5) and not mesh.in_solid(2.5, 0.08, 0.2) and not mesh.in_solid(2.5, 0.2, 0.5)
    plan = plan_sampling(case, mesh)
    p1 = dict(zip(plan.probe_names, plan.probe_points))["P1"]
    assert p1[0] < 2.42 and 2.42 - p1[0] == pytest.approx(mesh.x.size(2.41) / 2) and 0.3 < p1[2] < 0.7


# ------------------------------------------------------------------ motion choice
def test_motion_representation():
    assert representation(load_case("hydrostatic")) == "static"
    assert representation(load_case("spheric10-roof")) == "analytic"
    assert representation(load_case("spheric10-roof", ["motion.ramp=1.0"])) == "table"
    assert representation(load_case("spheric10-roof", ["motion.phase=0.5"])) == "table"


def test_euler_angles_reproduce_roll_then_pitch():
    roll, pitch = 0.3, -0.2
    ca, sa, cb, sb = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    R = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, cb, -sb], [0, sb, cb]])
    a, b, c = euler_xyz(R)

    def rx(t):
        return np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])

    def ry(t):
        return np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])

    def rz(t):
        return np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])
    assert np.allclose(rx(a) @ ry(b) @ rz(c), R, atol=1e-14)


# ------------------------------------------------------------------ with OpenFOAM: checkMesh
def coarse(name):
    """The shipped case at about 12 cells over its smallest tank dimension (fast to mesh)."""
    case = load_case(name)
    size = min(case.tank.length, case.tank.height, case.tank.width if case.dimension == 3 else 1e9) / 12
    size = min(size, case.depth / 4, cell_size(case) * 10)
    return load_case(name, [f"vof.cell_size={size:.6g}"])


@pytest.mark.openfoam
@requires_openfoam
@pytest.mark.parametrize("name", list_cases())
def test_every_shipped_case_passes_checkmesh(name, tmp_path):
    case = coarse(name)
    report = check_mesh(case, tmp_path / "openfoam", n_processes=2)
    assert report["ok"], report
    assert report["failed_checks"] == 0 and report["cells"] == report["planned_cells"]
    assert report["patches"].get("walls")
    if case.dimension == 2:
        assert "frontAndBack" in report["patches"]


@pytest.mark.openfoam
@requires_openfoam
@pytest.mark.parametrize("thin,thick", [(0.0, 0.03), (0.002, 0.0)])
def test_baffled_mesh_passes_checkmesh(thin, thick, tmp_path):
    case = baffled_case(thin=thin, thick=thick)
    report = check_mesh(case, tmp_path / "openfoam")
    assert report["ok"], report
    n_thin = len(plan_mesh(case).baffles.thin)
    assert sum(1 for p in report["patches"] if p.startswith("baffle") and p.endswith("_master")) == n_thin


@pytest.mark.openfoam
@requires_openfoam
def test_2d_obstacle_mesh_passes_checkmesh(tmp_path):
    """A box on the floor of a 2D section: its cells are left out (5 by 10 at 10 mm), the
    mesh passes checkMesh, and probes on its upstream face and on its top sample the
    fluid cells in front of and above it."""
    case = load_case("spheric10-roof", ["tank.obstacles=[{x=[0.40, 0.45], y=[0.0, 0.1]}]", "vof.cell_size=0.01",
                                        "probes=[{name='face', x=0.40, y=0.05}, {name='top', x=0.425, y=0.1}]"])
    mesh = plan_mesh(case)
    assert mesh.x.n_cells * mesh.y.n_cells - mesh.n_cells == 5 * 10
    face, top = plan_sampling(case, mesh).probe_points
    assert face[0] == pytest.approx(0.395) and top[1] > 0.1 and 0.40 < top[0] < 0.45
    report = check_mesh(case, tmp_path / "openfoam")
    assert report["ok"], report
    assert report["failed_checks"] == 0 and report["cells"] == report["planned_cells"] == mesh.n_cells
