"""`slosh compare` on small stored runs synthesised with slosh.results (known answers)."""
import json
import math

import numpy as np
import pytest

from slosh.case import load_case
from slosh.cli import main
from slosh.results import write_json, write_table

CASE = "spheric10-lateral-water"
PERIOD = 1.6295  # the case's roll period, s
IMPACT_TIMES = (2.3749, 4.06675, 5.67175, 7.3032)  # the experiment's impacts (shared/data/README.md)
IMPACT_PA = (3683.358623, 3889.877323, 2662.756923, 7147.543823)


def write_run(path, method, scale=1.0, lag=0.0, wall=10.0, gauge_amplitude=0.03, status="complete"):
    """A run of the SPHERIC case: impacts of `scale` times the experiment's at its impact
    times plus `lag`, 40 ms wide, and sine gauges at the roll period delayed by `lag`."""
    case = load_case(CASE)
    t = np.arange(0, 7.6, 5e-4)
    p = 200 * np.sin(2 * np.pi * t / PERIOD)
    for t0, amplitude in zip(IMPACT_TIMES, IMPACT_PA):
        if t0 < t[-1]:
            p += scale * amplitude * np.exp(-0.5 * ((t - t0 - lag) / 0.02) ** 2)
    write_table(path / "probes.csv", t, {"sensor1": p})
    tg = np.arange(0, 7.6, 0.01)
    eta = {g.name: case.depth + gauge_amplitude * np.sin(2 * np.pi * (tg - lag) / PERIOD) for g in case.gauges}
    write_table(path / "gauges.csv", tg, eta)
    write_json(path / "run.json", {"method": method, "status": status, "case": case.to_dict(),
                                   "wall_time_s": wall})
    return path


def compare_json(capsys, *args):
    assert main(["compare", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_compare_two_runs_against_a_run_reference(tmp_path, capsys):
    mps = write_run(tmp_path / "mps", "mps", scale=0.8, lag=0.05, wall=30.0, gauge_amplitude=0.024)
    vof = write_run(tmp_path / "vof", "vof", wall=120.0)
    out = compare_json(capsys, mps, vof, "--reference", vof, "--smoothing-ms", "0")
    assert set(out) == {"case", "references", "settings", "reference", "methods", "warnings"}
    assert out["case"] == CASE and set(out["methods"]) == {"mps", "vof"}
    m = out["methods"]["mps"]
    assert set(m) >= {"method", "path", "status", "wall_time_s", "resolution", "probes", "gauges", "summary"}
    assert m["wall_time_s"] == 30.0 and m["resolution"]["spacing_m"] == 0.005
    probe = m["probes"]["sensor1"]
    assert probe["source"] == "vof" and probe["peaks"]["count"] == 4
    # every impact is 0.8 of the reference's, over a background of 200 Pa at most: the
    # relative errors are -20 % to within 200 * 0.2 / 2663 = 1.5 % of a peak
    np.testing.assert_allclose(probe["relative_error"]["first"], -0.2, atol=0.015)
    assert probe["relative_error"]["mean"] == pytest.approx(-0.2, abs=0.015)
    assert probe["series"]["phase_lag_s"] == pytest.approx(0.05, abs=0.01)  # impacts dominate the correlation
    gauge = m["gauges"]["left"]
    # a sine delayed by 0.05 s with 0.8 of the amplitude (see test_metrics for the formula);
    # the 7.6 s record holds 4.66 periods, and the unfinished period shifts standard
    # deviations by up to 1 / (2 pi 4.66) ~ 3 % in the worst phase: 1 % here is measured
    # slack for this phase, and 0.9 or 0.7 would still fail.
    omega_tau = 2 * math.pi * 0.05 / PERIOD
    assert gauge["error"]["phase_lag_s"] == pytest.approx(0.05, abs=1e-4)
    assert gauge["error"]["amplitude_ratio"] == pytest.approx(0.8, rel=1e-2)
    assert gauge["error"]["nrms"] == pytest.approx(math.sqrt(1.64 - 1.6 * math.cos(omega_tau)), rel=2e-2)
    assert gauge["period"]["period_zero_crossing_s"] == pytest.approx(PERIOD, rel=2e-3)
    assert abs(gauge["period_relative_error"]) < 2e-3
    # the reference run is not scored against itself
    assert out["methods"]["vof"]["probes"]["sensor1"]["source"] is None
    assert "relative_error" not in out["methods"]["vof"]["probes"]["sensor1"]
    assert m["summary"]["error"] == pytest.approx(0.2, abs=0.015)


def test_compare_defaults_to_the_case_experiment_then_finest_vof(tmp_path, capsys):
    mps = write_run(tmp_path / "mps", "mps", scale=1.25)
    vof = write_run(tmp_path / "vof", "vof", scale=1.0, lag=0.02)
    out = compare_json(capsys, mps, vof, "--smoothing-ms", "0")
    assert [r["label"] for r in out["references"]] == ["experiment:spheric10-lateral-water", "vof"]
    ref = out["reference"]["probes"]["sensor1"]
    assert ref["source"] == "experiment:spheric10-lateral-water" and ref["peaks"]["count"] == 4
    probe = out["methods"]["mps"]["probes"]["sensor1"]
    assert probe["source"] == "experiment:spheric10-lateral-water"
    # 1.25 times the experiment's peaks at the same times: +25 % (background < 1.5 %)
    np.testing.assert_allclose(probe["relative_error"]["first"], 0.25, atol=0.015)
    assert probe["relative_error"]["count"] == 0
    # no gauge data in the experiment: the gauges fall back to the finest VOF run
    gauge = out["methods"]["mps"]["gauges"]["centre"]
    assert gauge["source"] == "vof" and gauge["error"]["phase_lag_s"] == pytest.approx(-0.02, abs=1e-4)
    json.dumps(out, allow_nan=False)  # strict JSON: NaN written as null
    assert [r["kind"] for r in out["references"]] == ["experiment", "run"]


def test_a_published_simulation_is_named_so_as_a_reference():
    from comparisons.compare import Reference  # noqa: PLC0415
    from reference.experiments import load_experiment  # noqa: PLC0415
    fluent = Reference("experiment:abdolmaleki-2004", experiment=load_experiment("abdolmaleki-2004"))
    zhou = Reference("experiment:zhou-1999", experiment=load_experiment("zhou-1999"))
    assert (fluent.kind, zhou.kind) == ("published simulation", "experiment")
    # Fluent's clock starts at the release: its records are scored on the runs' clock
    assert not fluent.on_own_clock and zhou.on_own_clock


def test_compare_prints_tables_and_refuses_a_missing_run(tmp_path, capsys):
    mps = write_run(tmp_path / "mps", "mps", scale=0.5, status="running")
    assert main(["compare", str(mps)]) == 0
    text = capsys.readouterr()
    assert "Probe sensor1: impact peaks (Pa)" in text.out and "-50.0 %" in text.out
    assert "not complete" in text.err
    assert main(["compare", str(tmp_path / "nothing")]) == 2
    assert "no run.json" in capsys.readouterr().err


def test_compare_shows_the_volume_record(tmp_path, capsys):
    """The runs table carries an MPS run's lowest interior n*/n0 (run.json's
    interior_number_density), and '-' for a run without one."""
    mps = write_run(tmp_path / "mps", "mps")
    manifest = json.loads((mps / "run.json").read_text())
    manifest["interior_number_density"] = {"first": 1.0001, "min": 0.9376, "t_min": 6.34, "last": 0.9465}
    write_json(mps / "run.json", manifest)
    vof = write_run(tmp_path / "vof", "vof")
    out = compare_json(capsys, mps, vof)
    assert out["methods"]["mps"]["interior_number_density_min"] == 0.9376
    assert out["methods"]["vof"]["interior_number_density_min"] is None
    assert main(["compare", str(mps), str(vof)]) == 0
    rows = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()
            if line.startswith(("mps ", "vof ")) and "complete" in line}
    assert rows["mps"][-1] == "0.938" and rows["vof"][-1] == "-"


def write_dam_break(path, stretch=1.0, lead=0.0):
    """A Martin & Moyce run whose particle frames put the surge front at `stretch` times
    the PySPH digitisation of the experiment, `lead` seconds ahead of it (a lattice of
    fluid ending exactly there)."""
    import meshio  # noqa: PLC0415
    from reference.experiments import load_experiment  # noqa: PLC0415
    case = load_case("dambreak-martin-moyce")
    front = load_experiment("martin-moyce-1952-a2.25in").series["surge_front"]
    l0, entries = case.mps.spacing, []
    (path / "frames").mkdir(parents=True)
    for k, t in enumerate(np.arange(0.0, 0.3, 0.01)):
        z = min(stretch * np.interp(t + lead, np.r_[0.0, front.x], np.r_[case.liquid.column.width, front.y]), 0.4)
        xs, ys = np.meshgrid(z - l0 * np.arange(int(z / l0)), l0 * (0.5 + np.arange(3)))
        pts = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
        mesh = meshio.Mesh(pts, [("vertex", np.arange(len(pts))[:, None])],
                           point_data={"kind": np.zeros(len(pts)), "pressure": np.zeros(len(pts))})
        meshio.write(path / "frames" / f"f{k:03d}.vtu", mesh)
        entries.append(f'<DataSet timestep="{t:.2f}" file="frames/f{k:03d}.vtu"/>')
    (path / "frames.pvd").write_text("<VTKFile><Collection>" + "".join(entries) + "</Collection></VTKFile>")
    write_table(path / "probes.csv", [0.0, 0.3], {"right_wall": [0.0, 0.0]})
    write_json(path / "run.json", {"method": "mps", "status": "complete", "case": case.to_dict(), "wall_time_s": 5.0})
    return path


def test_compare_scores_the_surge_front_of_particle_frames(tmp_path, capsys):
    exact = compare_json(capsys, write_dam_break(tmp_path / "exact"))["methods"]["mps"]["surge_front"]
    # the frames follow the PySPH points, sampled every 10 ms and interpolated back: the
    # error is the chord error of that sampling, well under 1 % of the front position
    assert exact["surge_front"]["relative_rms"] < 0.01
    assert exact["surge_front"]["n_points"] >= 5  # experiment points before the far wall, t < 0.3 s
    # the other digitisation of the same figure differs by up to 0.09 a (README): 2-10 %
    assert 0.01 < exact["surge_front_openmps"]["relative_rms"] < 0.1
    far = compare_json(capsys, write_dam_break(tmp_path / "far", stretch=1.1))["methods"]["mps"]
    assert far["surge_front"]["surge_front"]["relative_rms"] == pytest.approx(0.1, abs=0.01)
    assert far["summary"]["error_name"] == "relative RMS error of the surge front"


def test_compare_finds_the_release_delay_of_a_front_that_leads(tmp_path, capsys):
    """A front that runs 14 ms ahead of the experiment (what the dam-break fronts of
    both methods do, docs/findings.md): the comparison reports the lead as the
    experiment's release delay, and the error that remains once it is taken out."""
    out = compare_json(capsys, write_dam_break(tmp_path / "lead", lead=0.014))["methods"]["mps"]["surge_front"]
    entry = out["surge_front"]
    assert entry["relative_rms"] > 0.05                    # undelayed, the lead is an error
    # frames every 10 ms, interpolated linearly, against points 55-150 ms apart: the
    # delay comes back to within 1 ms (7 % of it) and leaves under 1 % of the front
    assert entry["release_delay_s"] == pytest.approx(0.014, abs=1e-3)
    assert not entry["delayed_at_bound"]
    assert entry["delayed_relative_rms"] < 0.01
    exact = compare_json(capsys, write_dam_break(tmp_path / "exact"))["methods"]["mps"]["surge_front"]["surge_front"]
    assert exact["release_delay_s"] < 1e-3                 # no lead, no delay
    assert main(["compare", str(tmp_path / "lead")]) == 0
    assert "release delay (ms)" in capsys.readouterr().out      # the table shows it


def test_report_draws_the_delayed_front(tmp_path):
    """The verification report's surge-front figure adds each front started later by its
    fitted release delay, and its caption says so."""
    from comparisons.report import build_report  # noqa: PLC0415
    write_dam_break(tmp_path / "mps", lead=0.014)
    scores = build_report(tmp_path, load_case("dambreak-martin-moyce"), prefer_pyvista=False)
    assert scores["methods"]["mps"]["surge_front"]["surge_front"]["release_delay_s"] == pytest.approx(0.014, abs=1e-3)
    text = (tmp_path / "report.md").read_text()
    assert "dashed: each front started later by its fitted release delay" in text
    assert (tmp_path / "figures" / "surge_front.png").stat().st_size > 0


def test_compare_scores_forces_at_the_forcing_period(tmp_path, capsys):
    """forces.csv against a reference run: the forced response fitted beside a free
    oscillation at each run's own period (forced-surge's periods; test_metrics has the
    fit's own checks), the largest magnitude, and the table."""
    case = load_case("forced-surge")
    T, T1 = case.motion.period, case.motion.period / 1.3
    t = np.arange(0, case.run.duration, 0.005)

    def run(path, method, amplitude, lag_deg, free_period):
        fx = amplitude * np.cos(2 * np.pi * t / T - math.radians(lag_deg)) + 2.0 * np.sin(2 * np.pi * t / free_period)
        write_table(path / "forces.csv", t, {"Fx": fx, "Fy": np.full(t.size, -98.1), "Mz": 0.2 * fx})
        write_table(path / "probes.csv", t, {p.name: np.zeros(t.size) for p in case.probes})
        write_json(path / "run.json", {"method": method, "status": "complete", "case": case.to_dict(),
                                       "wall_time_s": 1.0})
        return path
    ref = run(tmp_path / "lin", "linear", 2.79, 0.0, T1)
    mps = run(tmp_path / "mps", "mps", 2.65, 4.0, 0.99 * T1)      # 5 % short, 4 degrees late, free 1 % fast
    out = compare_json(capsys, mps, ref, "--reference", ref)
    fx = out["methods"]["mps"]["forces"]["Fx"]
    assert fx["source"] == "linear"
    # exact signals: the fit recovers them to the bounded search's tolerance
    assert fx["forced"]["amplitude_error"] == pytest.approx(2.65 / 2.79 - 1, abs=1e-3)
    assert fx["forced"]["phase_error_deg"] == pytest.approx(4.0, abs=0.1)
    assert fx["forced"]["free_period_s"] == pytest.approx(0.99 * T1, rel=1e-3)
    assert out["methods"]["mps"]["forces"]["Mz"]["forced"]["amplitude_error"] == pytest.approx(2.65 / 2.79 - 1,
                                                                                                abs=1e-3)
    # a constant reference (the weight) has no forced response to relate to
    assert "error" in out["methods"]["mps"]["forces"]["Fy"]["forced"]
    assert main(["compare", str(mps), str(ref), "--reference", str(ref)]) == 0
    text = capsys.readouterr().out
    assert "Force and moment on the tank" in text and "-5.0 %" in text
