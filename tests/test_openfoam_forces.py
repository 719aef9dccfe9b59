"""forces.csv of the VOF method: OpenFOAM's ``forces`` function object on every wall patch.

The function object and the reading of its files need no OpenFOAM; the runs check a
tank at rest against its weight and a surging tank against the momentum balance of
its contents computed from the written fields.
"""
import math
import os
import re

import numpy as np
import pytest

from comparisons.openfoam import tools
from comparisons.openfoam.dictionaries import forces_origin
from comparisons.openfoam.foamdict import read_field_values
from comparisons.openfoam.mesh import plan_mesh
from comparisons.openfoam.runner import build_mesh, run_case
from comparisons.openfoam.sampling import force_table
from comparisons.openfoam.writer import write_case
from slosh.case import case_from_dict, load_case
from slosh.motion import TankMotion
from slosh.results import FORCES, force_columns, load_run

from optional import requires_openfoam
from shared_cases import baffled_spheric_roof


def baffled_case(**sets):
    """:func:`shared_cases.baffled_spheric_roof` with ``{"section.key": value}`` set."""
    data = baffled_spheric_roof()
    for key, value in sets.items():
        section, name = key.split(".")
        data.setdefault(section, {})[name] = value
    return case_from_dict(data)


def function_objects(control_dict: str) -> dict[str, str]:
    """The body of each function object of a generated controlDict, by name."""
    functions = control_dict[control_dict.index("functions"):]
    return dict(re.findall(r"^    (\w+)\n    \{\n(.*?)^    \}", functions, flags=re.M | re.S))


def entry(block: str, key: str) -> str:
    return re.search(rf"^\s*{key}\s+(.*);$", block, flags=re.M).group(1)


# ------------------------------------------------------------------ the function object
@pytest.mark.parametrize("interval", [0.0, 0.01])
def test_control_dict_has_forces_on_every_wall_patch(interval, tmp_path):
    case = baffled_case(**{"run.probe_interval": interval})
    write_case(case, tmp_path)
    fos = function_objects((tmp_path / "system" / "controlDict").read_text())
    forces = fos["forces"]
    assert entry(forces, "type") == "forces" and entry(forces, "libs") == '("libforces.so")'
    assert (entry(forces, "rho"), entry(forces, "p"), entry(forces, "U")) == ("rho", "p", "U")
    # the same schedule as the probes (every step, or every 10 ms); forces writes a row
    # each time it executes (v1912), so it executes on that schedule too
    for key in ("writeControl", "writeInterval"):
        assert entry(forces, key) == entry(fos["pressure"], key)
    assert entry(forces, "executeControl") == entry(fos["pressure"], "writeControl")
    assert entry(forces, "executeInterval") == entry(fos["pressure"], "writeInterval")
    # one regular expression (OpenFOAM matches it against the whole name) covering the
    # tank walls and both sides of every createBaffles plate, not the empty 2D sides
    patches = re.fullmatch(r'\("(.*)"\)', entry(forces, "patches")).group(1)
    for name in ("walls", "baffle0_master", "baffle0_slave", "baffle1_master", "baffle11_slave"):
        assert re.fullmatch(patches, name), name
    assert not re.fullmatch(patches, "frontAndBack")
    # CofR: the pivot (bottom centre) at t = 0, at mid-thickness of the 1 m thick 2D mesh
    assert entry(forces, "CofR") == "(0.45 0 0.5)"


def test_cofr_is_where_the_pivot_is_at_t0():
    # a phased surge starts displaced: d(0) = A sin(phase) (tabulated6DoFMotion moves the
    # mesh there at t = 0), a tank at rest or a zero-phase surge does not
    still = load_case("hydrostatic")
    assert forces_origin(still) == (0.2, 0.0, 0.5)
    assert np.allclose(TankMotion(still).frame(0.0)[1], 0.0)
    moved = load_case("thesis-surge-2d", ["motion.phase=0.5"])
    _, d, _, _ = TankMotion(moved).frame(0.0)
    assert d[0] == pytest.approx(0.06 * math.sin(0.5))
    assert forces_origin(moved) == pytest.approx((1.0 + d[0], 0.0, 0.5))
    case3 = load_case("thesis-roll")
    assert forces_origin(case3) == pytest.approx(tuple(case3.pivot))


@requires_openfoam
@pytest.mark.openfoam
def test_the_patch_expression_covers_the_meshed_wall_patches(tmp_path):
    # the patch names as blockMesh + createBaffles really write them
    case = baffled_case()
    layout = write_case(case, tmp_path)
    build_mesh(layout)
    boundary = (tmp_path / "constant" / "polyMesh" / "boundary").read_text()
    kinds = dict(re.findall(r"^\s*(\w+)\s*\{\s*type\s+(\w+);", boundary, flags=re.M))
    assert kinds["frontAndBack"] == "empty" and list(kinds.values()).count("wall") == 5, kinds
    patches = layout.describe()["forces"]["patches"]
    for name, kind in kinds.items():
        assert bool(re.fullmatch(patches, name)) == (kind == "wall"), name


# ------------------------------------------------------------------ reading the files
def write_dat(path, rows):
    """A force.dat / moment.dat as v1912 writes it: header, then t (total) (pressure) (viscous)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["# Force", "# CofR            : (1 0 0.5)", "#",
             "# Time            \t(total_x total_y total_z)\t(pressure_x pressure_y pressure_z)\t"
             "(viscous_x viscous_y viscous_z)"]
    for t, v in rows:
        lines.append(f"{t:<18.10g}\t({v[0]:.10e} {v[1]:.10e} {v[2]:.10e})\t(0 0 0)\t(0 0 0)")
    path.write_text("\n".join(lines) + "\n")


def test_force_files_are_merged_over_restarts_and_moved_to_the_pivot(tmp_path):
    # a surging 2D tank (zero phase: CofR = the tank-frame pivot (1, 0, 0.5)); the run
    # started at 0, was resumed from 0.2 (rows of the first file from the restart's first
    # row, 0.3, on are dropped, as for the probes) and resumed from 0.2 once more (OpenFOAM wrote force_0.2.dat beside
    # the first file of that start: the newer one holds the rows)
    case = load_case("thesis-surge-2d")
    cofr = forces_origin(case)
    assert cofr == (1.0, 0.0, 0.5)
    base = tmp_path / "postProcessing" / "forces"

    def force(t):
        return (10 * t, -400.0 - t, 0.0)

    def moment(t):
        return (0.0, 0.0, 3.0 + t)

    first = [0.1, 0.15, 0.2, 0.3]
    write_dat(base / "0" / "force.dat", [(t, force(t)) for t in first])
    write_dat(base / "0" / "moment.dat", [(t, moment(t)) for t in first])
    stale = [0.3, 0.4]
    write_dat(base / "0.2" / "force.dat", [(t, (9e9, 9e9, 0)) for t in stale])
    write_dat(base / "0.2" / "moment.dat", [(t, (0, 0, 9e9)) for t in stale])
    later = [0.3, 0.4, 0.5]
    write_dat(base / "0.2" / "force_0.2.dat", [(t, force(t)) for t in later])
    write_dat(base / "0.2" / "moment_0.2.dat", [(t, moment(t)) for t in later])
    for f in ("force_0.2.dat", "moment_0.2.dat"):       # newer than the stale files
        os.utime(base / "0.2" / f, ns=(2 * 10**18, 2 * 10**18))
    with open(base / "0.2" / "force_0.2.dat", "a") as fh:
        fh.write("0.6   (1.0 2")                        # torn last line of a killed run
    t, cols = force_table(tmp_path, case, cofr)
    assert np.allclose(t, [0.1, 0.15, 0.2, 0.3, 0.4, 0.5]) and list(cols) == force_columns(2)
    scale = case.tank.width / case.vof.empty_thickness
    motion = TankMotion(case)
    for k, tk in enumerate(t):
        F, M = np.array(force(tk)), np.array(moment(tk))
        d = motion.frame(tk)[1]
        # M_p = M_CofR - (r_p - CofR) x F with r_p - CofR = (d_x, d_y, 0)
        mz = M[2] - (d[0] * F[1] - d[1] * F[0])
        assert cols["Fx"][k] == pytest.approx(scale * F[0])
        assert cols["Fy"][k] == pytest.approx(scale * F[1])
        assert cols["Mz"][k] == pytest.approx(scale * mz)
    # nothing written yet: the columns, no rows
    t, cols = force_table(tmp_path / "none", case, cofr)
    assert len(t) == 0 and list(cols) == ["Fx", "Fy", "Mz"]


def test_3d_moment_is_moved_by_the_full_cross_product(tmp_path):
    case = load_case("thesis-roll", ["motion.kind='sway'", "motion.amplitude=0.05", "motion.period=1.0",
                                     "motion.phase=1.0"])
    cofr = np.array(forces_origin(case))
    base = tmp_path / "postProcessing" / "forces" / "0"
    F, M = np.array([3.0, -500.0, 7.0]), np.array([1.0, 2.0, 3.0])
    write_dat(base / "force.dat", [(0.25, F)])
    write_dat(base / "moment.dat", [(0.25, M)])
    t, cols = force_table(tmp_path, case, cofr)
    assert list(cols) == force_columns(3) == ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]
    r_p = np.array(case.pivot) + TankMotion(case).frame(0.25)[1]
    expect = M - np.cross(r_p - cofr, F)
    assert abs(expect[0] - M[0]) > 1.0                  # the sway moved the pivot: Mx changes
    assert [cols[c][0] for c in ("Fx", "Fy", "Fz")] == pytest.approx(list(F))
    assert [cols[c][0] for c in ("Mx", "My", "Mz")] == pytest.approx(list(expect))


# ------------------------------------------------------------------ runs
@requires_openfoam
@pytest.mark.openfoam
def test_tank_at_rest_carries_the_weight_of_water_and_air(tmp_path):
    # 20 mm cells graded 2:1 toward the walls, 0.2 s
    case = load_case("hydrostatic", ["run.duration=0.2", "vof.cell_size=0.02", "vof.grading=2"])
    manifest = run_case(case, tmp_path)
    run = load_run(tmp_path)
    assert list(run.forces) == ["Fx", "Fy", "Mz"] and np.array_equal(run.force_t, run.probe_t)
    assert manifest["outputs"]["forces"] == FORCES and "forces function object" in manifest["outputs"]["force_method"]
    L, H, W, h = case.tank.length, case.tank.height, case.tank.width, case.depth
    g = case.liquid.gravity
    weight = (case.liquid.density * L * h + case.vof.air_density * L * (H - h)) * W * g
    Fx, Fy, Mz = run.forces["Fx"], run.forces["Fy"], run.forces["Mz"]
    # Fy = -(M_water + M_air) g at every sample.  The fill level lies on a cell face, so
    # the liquid mass is exact, and at rest p = p_rgh + rho g.h is reconstructed at the
    # bottom and roof faces from the cell's own phase with the exact hydrostatic gradient
    # (fixedFluxPressure), so the wall integral equals the discrete weight to the
    # pressure-solver tolerance (measured 1.2e-6).  1e-3 (tighter than the 1 % asked) keeps
    # the air's weight in view: it is 0.24 % of the total here.
    assert np.abs(Fy / -weight - 1).max() < 1e-3
    # Fx and Mz about the bottom-centre pivot vanish by symmetry: the left and right
    # walls see the same hydrostatic profile (same cells mirrored), so only solver
    # round-off and the start-up flicker of the first steps remain (measured 4e-7 |Fy|
    # and 3e-7 |Fy| L); 1e-3 of |Fy| (and of |Fy| L) is the asked bound
    assert np.abs(Fx).max() < 1e-3 * weight
    assert np.abs(Mz).max() < 1e-3 * weight * L


def cell_masses_and_velocities(case, foam, t, volume):
    """Each cell's mass of water and air and its velocity at written time ``t``
    (``volume``: the cells' volumes scaled to the tank)."""
    alpha = read_field_values(foam / f"{t:g}" / "alpha.water")
    U = read_field_values(foam / f"{t:g}" / "U")
    return (case.liquid.density * alpha + case.vof.air_density * (1 - alpha)) * volume, U


@requires_openfoam
@pytest.mark.openfoam
def test_surging_tank_forces_follow_the_momentum_of_its_contents(tmp_path):
    # thesis-surge-2d at 25 mm cells for 0.52 s, fields written every 10 ms.  The force
    # of the contents on the tank is minus the rate of change of their momentum plus their
    # weight: F = -dP/dt - M g y, and about the moving pivot (velocity v_p)
    # M_p = M_weight - dL_p/dt - v_p x P, with P and L_p summed over the cells' alpha,
    # U and volumes.  A wrong pivot (the fixed CofR) would be off by d(t) Fy, up to 28 N m.
    case = load_case("thesis-surge-2d", ["run.duration=0.52", "vof.cell_size=0.025",
                                         "run.checkpoint_interval=0.01"])
    manifest = run_case(case, tmp_path)
    run = load_run(tmp_path)
    assert list(run.forces) == force_columns(2) and manifest["outputs"]["forces"] == "forces.csv"
    # one row per probe row, at the same times; finite
    assert np.array_equal(run.force_t, run.probe_t) and len(run.force_t) > 100
    for values in run.forces.values():
        assert len(values) == len(run.force_t) and np.all(np.isfinite(values))
    assert run.force_t[-1] == pytest.approx(0.52, abs=1e-9)

    foam = tmp_path / "openfoam"
    for func in ("writeCellCentres", "writeCellVolumes"):
        tools.run_tool("postProcess", foam, ["-func", func, "-time", "0"], log_name=func)
    centre, volume = read_field_values(foam / "0" / "C"), read_field_values(foam / "0" / "V")
    scale = case.tank.width / case.vof.empty_thickness
    lever = centre[:, :2] - np.array(case.pivot)          # fixed in the tank frame (surge: no rotation)
    g, motion = case.liquid.gravity, TankMotion(case)

    def state(t):
        m, U = cell_masses_and_velocities(case, foam, t, volume * scale)
        P = m @ U[:, :2]
        L = np.sum(m * (lever[:, 0] * U[:, 1] - lever[:, 1] * U[:, 0]))
        return m, P, L

    for t in (0.1, 0.2, 0.3, 0.4, 0.5):
        m, P, _ = state(t)
        (_, P0, L0), (_, P1, L1) = state(round(t - 0.01, 2)), state(round(t + 0.01, 2))
        dP, dL = (P1 - P0) / 0.02, (L1 - L0) / 0.02
        v_p = motion.frame(t)[2]
        k = int(np.argmin(np.abs(run.force_t - t)))
        assert run.force_t[k] == pytest.approx(t, abs=1e-9)
        expect = {"Fx": -dP[0], "Fy": -m.sum() * g - dP[1],
                  "Mz": -g * np.sum(m * lever[:, 0]) - dL - (v_p[0] * P[1] - v_p[1] * P[0])}
        # measured within 0.03 N and 0.02 N m: the central difference over +-10 ms of a
        # momentum that changes on the 0.5 s scale of the slosh; 0.2 N is 2.5 % of the
        # Fx swing (8 N) and 4e-4 of the weight (473 N), 0.2 N m is 1 % of Mz (18 N m)
        for name, value in expect.items():
            assert run.forces[name][k] == pytest.approx(value, abs=0.2), (t, name, value)


@requires_openfoam
@pytest.mark.openfoam
def test_rolling_tank_forces_follow_the_momentum_of_its_contents(tmp_path):
    """thesis-roll-2d (0.174 rad) at 25 mm for 0.3 s: over each 50 ms between written
    fields the mean wall force equals the contents' momentum balance, integrated so
    that no derivative is taken, int F dt = -M g (tb - ta) - (P(tb) - P(ta)).

    The mesh planner makes the cells square (:func:`mesh.common_cell`: 2.0 m / 83 and
    0.12 m / 5, 24.1 x 24 mm); rounded per axis they were 25 x 24 mm, and the vertical
    force read 0.17-0.54 % of the weight heavier than the balance over 0.1-0.3 s (0.70 %
    at 0.4 s; 1.46 % at 12.5 x 12 mm), which this test's 0.1 % would fail.  Measured
    2026-12-25 on the square cells: 0.010-0.060 % (Fy), 0.07-0.11 N (Fx, whose swing is
    100 N).  0.1 % of the weight is 0.47 N; Fx is held to 0.2 N.  The first window is
    left out: the roll starts at its largest angular velocity (no ramp), an impulse in
    the first step, and the first force row is at the end of that step."""
    case = load_case("thesis-roll-2d", ["run.duration=0.3", "vof.cell_size=0.025", "run.checkpoint_interval=0.05",
                                        "run.probe_interval=0", "run.frame_interval=0"])
    mesh = plan_mesh(case)
    sizes = np.concatenate([mesh.x.sizes(), mesh.y.sizes()])
    assert sizes.max() / sizes.min() < 1.01
    run_case(case, tmp_path)
    run = load_run(tmp_path)
    foam = tmp_path / "openfoam"
    tools.run_tool("postProcess", foam, ["-func", "writeCellVolumes", "-time", "0"], log_name="writeCellVolumes")
    volume = read_field_values(foam / "0" / "V")
    scale = case.tank.width / case.vof.empty_thickness
    g = case.liquid.gravity

    def state(t):
        m, U = cell_masses_and_velocities(case, foam, t, volume * scale)
        return m.sum(), m @ U[:, :2]

    weight = state(0.05)[0] * g
    for ta in (0.05, 0.1, 0.15, 0.2, 0.25):
        tb = round(ta + 0.05, 2)
        (ma, Pa), (mb, Pb) = state(ta), state(tb)
        inside = (run.force_t >= ta - 1e-9) & (run.force_t <= tb + 1e-9)
        assert run.force_t[inside][0] == pytest.approx(ta, abs=1e-9) and run.force_t[inside][-1] == pytest.approx(tb, abs=1e-9)
        dt = np.diff(run.force_t[inside])
        wall = [np.sum(0.5 * (run.forces[n][inside][1:] + run.forces[n][inside][:-1]) * dt) / 0.05 for n in ("Fx", "Fy")]
        balance = [-(Pb[0] - Pa[0]) / 0.05, -0.5 * (ma + mb) * g - (Pb[1] - Pa[1]) / 0.05]
        assert wall[0] == pytest.approx(balance[0], abs=0.2), (ta, "Fx", wall[0], balance[0])
        assert wall[1] == pytest.approx(balance[1], abs=1e-3 * weight), (ta, "Fy", wall[1], balance[1])


@requires_openfoam
@pytest.mark.openfoam
def test_resumed_run_concatenates_the_forces_without_duplicates(tmp_path):
    # sampled every 10 ms (adjustableRunTime), resumed from the checkpoint at 0.1 s
    sets = ["vof.cell_size=0.02", "run.checkpoint_interval=0.1", "run.probe_interval=0.01"]
    run_case(load_case("hydrostatic", sets + ["run.duration=0.1"]), tmp_path)
    case = load_case("hydrostatic", sets + ["run.duration=0.2"])
    run_case(case, tmp_path, resume=True)
    assert (tmp_path / "openfoam" / "postProcessing" / "forces" / "0.1" / "force.dat").exists()
    run = load_run(tmp_path)
    assert np.all(np.diff(run.force_t) > 0) and run.force_t[0] == pytest.approx(0.01, abs=1e-9)
    assert run.force_t[-1] == pytest.approx(0.2, abs=1e-9)
    # every 10 ms, the 0.1 s row the first run's (the restart's first row comes a step
    # later; the merge drops an earlier run's rows from there on, as for the probes)
    assert np.allclose(run.force_t, [k / 100 for k in range(1, 21)], atol=1e-9)
    assert np.array_equal(run.force_t, run.probe_t)
    weight = (1000 * 0.4 * 0.1 + 1.2 * 0.4 * 0.2) * 0.1 * 9.81
    assert np.abs(run.forces["Fy"] / -weight - 1).max() < 1e-3
