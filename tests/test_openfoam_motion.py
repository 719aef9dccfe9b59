"""OpenFOAM moves the tank exactly as slosh.motion.TankMotion, for every motion kind.

The mesh is moved with moveDynamicMesh (the dynamicMeshDict interFoam uses, no flow)
in 3.7 ms steps -- not a divisor of the motion table's interval, so tabulated motions
are checked between table rows -- and every mesh point is compared with
TankMotion.to_inertial of its initial position.
"""
import tomllib

import numpy as np
import pytest

from comparisons.openfoam.checks import move_mesh, wall_motion_error
from comparisons.openfoam.motion import representation
from slosh.case import CASES_DIR, case_from_dict

from optional import requires_openfoam

pytestmark = [pytest.mark.openfoam, requires_openfoam]

STEPS = [27, 95, 162, 257]          # t = 0.0999, 0.3515, 0.5994, 0.9509 s

MOTIONS = {
    "none": (2, {"kind": "none"}, "static"),
    "surge": (2, {"kind": "surge", "amplitude": 0.05, "period": 1.3}, "analytic"),
    "heave": (2, {"kind": "heave", "amplitude": 0.02, "period": 0.9}, "analytic"),
    "roll-offset-pivot": (2, {"kind": "roll", "amplitude": 0.2, "period": 1.9, "pivot": [0.7, 0.4]}, "analytic"),
    "roll-phase": (2, {"kind": "roll", "amplitude": 0.2, "period": 1.9, "phase": 0.7}, "table"),
    "roll-ramp": (2, {"kind": "roll", "amplitude": 0.2, "period": 0.8, "ramp": 1.0}, "table"),
    "sway": (3, {"kind": "sway", "amplitude": 0.03, "period": 1.1}, "analytic"),
    "pitch": (3, {"kind": "pitch", "amplitude": 0.1, "period": 1.2}, "analytic"),
    "combined": (3, {"kind": "combined", "components": [
        {"kind": "surge", "amplitude": 0.04, "period": 1.5}, {"kind": "roll", "amplitude": 0.15, "period": 1.9},
        {"kind": "pitch", "amplitude": 0.1, "period": 1.2}, {"kind": "heave", "amplitude": 0.02, "period": 0.7}]},
        "analytic"),
    "combined-phase-ramp": (3, {"kind": "combined", "ramp": 0.5, "components": [
        {"kind": "sway", "amplitude": 0.04, "period": 1.5, "phase": 0.3},
        {"kind": "roll", "amplitude": 0.15, "period": 1.9}, {"kind": "pitch", "amplitude": 0.1, "period": 1.2}]},
        "table"),
    "table": (2, {"kind": "table", "file": "TABLE"}, "table"),
}


def motion_case(dimension, motion, tmp_path):
    name = "thesis-roll-2d" if dimension == 2 else "thesis-roll"
    data = tomllib.loads((CASES_DIR / f"{name}.toml").read_text())
    if motion.get("file") == "TABLE":
        t = np.linspace(0, 2, 81)      # 25 ms rows, interpolated by TankMotion's cubic spline
        table = tmp_path / "motion.csv"
        table.write_text("t,surge,heave,roll\n" + "\n".join(
            f"{a},{0.03 * np.sin(3 * a)},{0.01 * a * a},{0.1 * np.sin(2 * a)}" for a in t) + "\n")
        motion = {**motion, "file": str(table)}
        data["run"]["duration"] = 2.0   # a run must lie inside its motion table
    data["motion"] = motion
    data["vof"] = {"cell_size": 0.2}
    return case_from_dict(data)


@pytest.mark.parametrize("kind", list(MOTIONS))
def test_openfoam_wall_motion_equals_the_case_motion(kind, tmp_path):
    dimension, motion, expected = MOTIONS[kind]
    case = motion_case(dimension, motion, tmp_path)
    assert representation(case) == expected
    moved = move_mesh(case, tmp_path / "openfoam", STEPS)
    errors = wall_motion_error(case, tmp_path / "openfoam", moved)
    # analytic functions agree to round-off (1e-12 m); tables sampled at T/400 or
    # 2.5 ms and interpolated by OpenFOAM's spline agree to ~1e-9 m, ~1e-7 m next to
    # the end of a ramp (it is only C1 there): 1e-6 m is a thousandth of a fine cell
    tolerance = 1e-12 if expected != "table" else 1e-6
    assert max(errors.values()) < tolerance, errors
    if kind != "none":
        first, last = list(moved.values())[0], list(moved.values())[-1]
        assert np.abs(last - first).max() > 1e-3          # the tank really moved
