"""interFoam runs end to end through comparisons.openfoam.runner (and `slosh run --method vof`).

Coarse meshes keep every run to seconds; the model-scale SPHERIC roll guards the
thin-2D-mesh instability of OpenFOAM v1912 (issue 4) at the real resolution.
"""
import json
import math

import numpy as np
import pytest

from comparisons.openfoam.checks import wall_motion_error
from comparisons.openfoam.mesh import plan_mesh
from comparisons.openfoam.runner import run_case
from slosh.case import case_from_dict, load_case
from slosh.cli import main
from slosh.errors import NumericalFailure
from slosh.results import load_run

from optional import requires_openfoam
from shared_cases import baffled_spheric_roof

pytestmark = [pytest.mark.openfoam, requires_openfoam]


def check_files(run_dir, case, duration):
    """The shared result format: columns as specified, no NaN, times up to the end."""
    run = load_run(run_dir)
    assert run.method == "vof" and run.complete
    assert list(run.probes) == [p.name for p in case.probes]
    assert list(run.gauges) == [g.name for g in case.gauges]
    for t, series in ((run.probe_t, run.probes), (run.gauge_t, run.gauges)):
        assert len(t) > 10 and np.all(np.diff(t) > 0)
        assert t[-1] == pytest.approx(duration, abs=1e-9)
        for values in series.values():
            assert len(values) == len(t) and np.all(np.isfinite(values))
    m = run.manifest
    for key in ("case", "versions", "cells", "time_steps", "dt", "wall_time_s", "n_processes"):
        assert key in m, key
    assert m["versions"]["openfoam"] == "v1912" and "numpy" in m["versions"]
    assert m["case"] == case.to_dict()
    assert 0 < m["dt"]["min"] <= m["dt"]["mean"] <= m["dt"]["max"] <= case.vof.max_dt * 1.2
    assert m["time_steps"] >= duration / case.vof.max_dt * 0.99
    return run


def test_tank_at_rest_is_hydrostatic(tmp_path):
    # 10 mm cells graded 4:1 toward the walls: the bottom cell is 2.5 mm, so the probe
    # (sampled at that cell's centre) sits 1.3 mm = 1.3 % of h above the bottom
    case = load_case("hydrostatic", ["run.duration=0.3", "vof.cell_size=0.01", "vof.grading=4"])
    run_case(case, tmp_path)
    run = check_files(tmp_path, case, 0.3)
    h, rho, g = case.depth, case.liquid.density, case.liquid.gravity
    sampled = json.loads((tmp_path / "run.json").read_text())["openfoam"]["sampling"]["probes"]
    # 2 %: the half-cell offset (1.3 %) plus the ullage air's own head (1.2 kg/m3 over
    # 0.2 m, 0.25 %); VOF adds nothing at rest
    assert run.probes["bottom"][-1] == pytest.approx(rho * g * h, rel=0.02)
    # against the hydrostatic pressure at the sampled cell centre plus the air column up to
    # the gas-reference cell under the roof: 0.1 % (solver tolerance, a smeared interface)
    manifest = json.loads((tmp_path / "run.json").read_text())
    y_gas = manifest["openfoam"]["sampling"]["gas_reference"][0][1]
    air = case.vof.air_density * g * (y_gas - h)
    for name in ("bottom", "wall_mid"):
        y = sampled[name][1]
        assert run.probes[name][-1] == pytest.approx(rho * g * (h - y) + air, rel=1e-3)
    # the column height equals the depth within one cell (the level lies on a cell face)
    for values in run.gauges.values():
        assert np.all(np.abs(values - h) < 0.01)
    # nothing moves: pressure constant in time to 0.1 %
    assert np.ptp(run.probes["bottom"][10:]) < 1e-3 * rho * g * h


@pytest.mark.parametrize("name", ["thesis-surge-2d", "thesis-roll-2d"])
def test_coarse_surge_and_roll_run_end_to_end(name, tmp_path):
    case = load_case(name, ["run.duration=1.0", "vof.cell_size=0.025", "run.checkpoint_interval=0.25"])
    run_case(case, tmp_path)
    run = check_files(tmp_path, case, 1.0)
    # the moved mesh written at 0.25, 0.5, 0.75 and 1 s is where TankMotion puts the tank
    errors = wall_motion_error(case, tmp_path / "openfoam")
    assert len(errors) == 4 and max(errors.values()) < 1e-9, errors
    # the liquid responds: the wall gauges leave the still level by at least 1 cm, and the
    # liquid volume (mean over the three gauges at the still level +- a cell) is kept
    assert max(np.ptp(v) for v in run.gauges.values()) > 0.01
    assert abs(run.gauges["centre"][0] - case.depth) < 0.025


def test_spheric_roof_model_scale_runs_without_time_step_collapse(tmp_path):
    # the 0.9 m SPHERIC tank rolled from rest (impulsive start): with a millimetre-thick
    # 2D mesh this collapsed the time step within 0.1 s whatever the in-plane resolution
    # (issue 4); with the 1 m thick mesh dt stays at its maximum (Courant number ~0.2).
    # 6 mm cells (12,600, about 1 min on two free cores) instead of the case's 5 mm
    # (18,180, 75-115 s) keep the test under 3 minutes on a busy machine.
    case = load_case("spheric10-roof", ["run.duration=1.0", "vof.cell_size=0.006"])
    manifest = run_case(case, tmp_path)
    run = check_files(tmp_path, case, 1.0)
    assert manifest["cells"] == plan_mesh(case).n_cells > 12000
    # no collapse: after the start-up ramp of dt (first 20 steps) every step is at least
    # a fifth of max_dt, and the step count is within 10 % of duration / max_dt
    from comparisons.openfoam.logs import parse_log
    dts = np.array(parse_log(tmp_path / "openfoam" / "log.interFoam").dts[20:])
    assert dts.min() > 0.2 * case.vof.max_dt
    assert manifest["time_steps"] < 1.1 * 1.0 / case.vof.max_dt + 20
    assert np.all(np.abs(run.probes["sensor3"]) < 2e4)      # below any roof impact of this case


def test_cosine_surface_is_filled_by_volume_fraction(tmp_path):
    case = load_case("free-sloshing", ["run.duration=0.01", "vof.cell_size=0.01"])
    run_case(case, tmp_path)
    run = load_run(tmp_path)
    gauges = json.loads((tmp_path / "run.json").read_text())["openfoam"]["sampling"]["gauges"]
    for name, values in run.gauges.items():
        x = gauges[name]["x"]
        eta = case.depth + case.initial.amplitude * math.cos(math.pi * x / case.tank.length)
        # the initial column equals h + a cos(pi x / L) at the gauge cell to 0.1 mm (the
        # cell-average of the cosine differs from its centre value by a^2-order terms)
        assert values[0] == pytest.approx(eta, abs=1e-4)


def test_coarse_3d_combined_motion_and_sample_interval(tmp_path):
    # 3D: surge + roll + pitch through multiMotion, probes sampled every 10 ms
    sets = ["run.duration=0.3", "vof.cell_size=0.05", "run.probe_interval=0.01", "run.checkpoint_interval=0.1",
            "motion.kind='combined'", "motion.components=[{kind='surge', amplitude=0.03, period=1.5}, "
            "{kind='roll', amplitude=0.1, period=1.9}, {kind='pitch', amplitude=0.05, period=1.2}]"]
    case = load_case("thesis-roll", sets)
    run_case(case, tmp_path)
    run = check_files(tmp_path, case, 0.3)
    # one sample per 10 ms (adjustableRunTime hits them exactly), plus the first step
    assert len(run.probe_t) == pytest.approx(31, abs=1)
    assert np.allclose(run.probe_t[-10:], np.round(run.probe_t[-10:], 2), atol=1e-9)
    errors = wall_motion_error(case, tmp_path / "openfoam")
    assert len(errors) == 3 and max(errors.values()) < 1e-9, errors


def test_dam_break_column_is_filled_exactly(tmp_path):
    case = load_case("dambreak-martin-moyce", ["run.duration=0.005", "vof.cell_size=0.005"])
    run_case(case, tmp_path)
    run = load_run(tmp_path)
    # the column's edges lie on cell faces: the gauge inside reads its height to round-off
    assert run.gauges["column"][0] == pytest.approx(case.liquid.column.height, abs=1e-6)


def test_compare_scores_the_vof_surge_front_from_its_interfaces(tmp_path, capsys):
    # a coarse collapse (cells of a/8, 6 mm): the front is read off the alpha = 0.5
    # interfaces written every 10 ms and scored against Martin & Moyce like particles are
    args = ["run", "dambreak-martin-moyce", "--method", "vof", "--set", "vof.cell_size=0.0071438",
            "--set", "run.duration=0.12", "--set", "run.frame_interval=0.01", "--out", str(tmp_path)]
    assert main(args) == 0
    capsys.readouterr()
    assert main(["compare", str(tmp_path), "--json"]) == 0
    scores = json.loads(capsys.readouterr().out)["methods"]["vof"]
    front = scores["surge_front"]["surge_front"]
    assert front["n_points"] >= 3 and scores["summary"]["error_name"] == "relative RMS error of the surge front"
    # measured 2026-12-14 at a/20: interFoam leads the experiment by 13-18 % (like both MPS
    # schemes: the experiment's gate delays its start); 30 % leaves room for a/8 cells
    assert 0.0 < front["relative_rms"] < 0.3, front


def test_baffled_tank_runs(tmp_path):
    # every baffle kind, with probes on the plate faces
    data = baffled_spheric_roof()
    data["probes"] += [{"name": "plate_left", "x": 0.3, "y": 0.05}, {"name": "roof_plate", "x": 0.615, "y": 0.45}]
    data["run"]["duration"] = 0.3
    case = case_from_dict(data)
    run_case(case, tmp_path)
    run = check_files(tmp_path, case, 0.3)
    assert max(wall_motion_error(case, tmp_path / "openfoam").values()) < 1e-9
    # the plate-face probe is under 0.2 m of water: hydrostatic within 10 % while the
    # tank rolls slowly at the start (0.3 s of a 1.17 s period)
    assert run.probes["plate_left"][-1] == pytest.approx(1000 * 9.8 * (0.25 - 0.055), rel=0.1)


def test_two_processes_agree_with_serial_and_cli(tmp_path, capsys):
    args = ["run", "spheric10-roof", "--method", "vof", "--set", "run.duration=0.2", "--set", "vof.cell_size=0.02"]
    assert main(args + ["--out", str(tmp_path / "serial")]) == 0
    assert main(args + ["--out", str(tmp_path / "np2"), "--np", "2"]) == 0
    assert "complete" in capsys.readouterr().out
    a, b = load_run(tmp_path / "serial"), load_run(tmp_path / "np2")
    assert b.manifest["n_processes"] == 2 and (tmp_path / "np2" / "openfoam" / "processor1").is_dir()
    assert np.array_equal(a.gauge_t, b.gauge_t)
    # a decomposed solve differs only by solver round-off: 0.1 mm in columns, 0.5 Pa
    for name in a.gauges:
        assert np.abs(a.gauges[name] - b.gauges[name]).max() < 1e-4
    assert np.abs(a.probes["sensor3"] - b.probes["sensor3"]).max() < 0.5


def test_resume_continues_from_the_latest_time(tmp_path):
    sets = ["vof.cell_size=0.025", "run.checkpoint_interval=0.2"]
    first = run_case(load_case("thesis-roll-2d", sets + ["run.duration=0.4"]), tmp_path)
    case = load_case("thesis-roll-2d", sets + ["run.duration=0.6"])
    second = run_case(case, tmp_path, resume=True)
    assert (tmp_path / "openfoam" / "log.interFoam.1").exists()
    run = check_files(tmp_path, case, 0.6)
    assert run.probe_t[0] < 0.01                    # the earlier samples are kept ...
    assert second["time_steps"] > first["time_steps"] + 150      # ... and the new steps added
    with pytest.raises(Exception, match="differs"):
        run_case(load_case("thesis-roll-2d", ["vof.cell_size=0.05", "run.duration=0.8"]), tmp_path, resume=True)


def test_collapse_and_crash_raise_numerical_failure_and_keep_results(tmp_path):
    # an absurd Courant limit forces dt below vof.min_dt: the guard stops the run
    case = load_case("thesis-roll-2d", ["run.duration=0.5", "vof.cell_size=0.05", "vof.max_co=1e-6",
                                        "vof.max_alpha_co=1e-6", "vof.min_dt=1e-5"])
    with pytest.raises(NumericalFailure, match="collapsed") as info:
        run_case(case, tmp_path)
    assert "deltaT" in str(info.value) or "Courant" in str(info.value)       # the log tail is in the message
    manifest = json.loads((tmp_path / "run.json").read_text())
    assert manifest["status"] == "failed" and (tmp_path / "probes.csv").exists()
    # a crash of interFoam itself (a missing field on restart) also reports its log
    for u in (tmp_path / "openfoam").glob("*/U"):
        u.unlink()
    with pytest.raises(NumericalFailure, match="FOAM FATAL"):
        run_case(case, tmp_path, resume=True)
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "failed"


def test_a_set_stop_event_ends_the_run_as_an_interrupt_does(tmp_path):
    # slosh verify's VOF run beside the MPS one (comparisons.beside) is stopped so when
    # the MPS run is interrupted: interFoam ends, and the manifest says interrupted
    import threading
    stop = threading.Event()
    case = load_case("thesis-roll-2d", ["run.duration=5", "vof.cell_size=0.025"])
    timer = threading.Timer(3.0, stop.set)
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        run_case(case, tmp_path, stop=stop)
    timer.cancel()
    manifest = json.loads((tmp_path / "run.json").read_text())
    assert manifest["status"] == "failed" and manifest["error"] == "interrupted"
    assert manifest["wall_time_s"] < 60      # the 5 s of roll take minutes at this mesh


def test_bench_vof_writes_cells_steps_and_exponent(tmp_path):
    code = main(["bench", "vof", "hydrostatic", "--resolutions", "0.02,0.0125", "--duration", "0.02",
                 "--out", str(tmp_path)])
    assert code == 0
    result = json.loads((tmp_path / "bench.json").read_text())
    rows = result["vof"]
    assert [r["cell_size"] for r in rows] == [0.02, 0.0125]
    assert rows[1]["cells"] > rows[0]["cells"] > 0 and all(r["steps"] > 0 and r["cell_steps_per_s"] > 0 for r in rows)
    assert result["vof_exponent"] is not None
    assert "cell-steps/s" in (tmp_path / "bench.md").read_text()
