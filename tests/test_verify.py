"""`slosh verify` end to end on a tiny case, and its report in a headless browser.

The methods are stand-ins (monkeypatched into slosh.cli.load_method) that write, in
the shared run format, signals with known scores and frames like the real MPS and
VOF writers, so the test takes seconds and its numbers are known.  A last test runs
the real MPS solver, when it is installed, for a fraction of a second of a coarse case.
"""
import base64
import json
import math
import re
import shutil
import subprocess
import threading
from pathlib import Path

import meshio
import numpy as np
import pytest

from comparisons import verify
from comparisons.openfoam import tools
from slosh import cli
from slosh.errors import SloshError
from slosh.motion import TankMotion
from slosh.results import write_json, write_table

from optional import requires_openfoam

CASE = "spheric10-lateral-water"
SETTINGS = ["--set", "run.duration=3.0", "--set", "run.frame_interval=0.5"]
IMPACT = (2.3749, 3683.358623)  # the experiment's first impact (time s, Pa)
PERIOD = 1.637  # the period of the case's tabulated roll, for the fake signals


def surface(case, x, t):
    return case.depth + 0.02 * np.cos(np.pi * x / case.tank.length) * np.sin(2 * np.pi * t / PERIOD)


def write_frames(case, out, particles):
    """frames.pvd + frames/*.vtu (MPS) or OpenFOAM-style iso-surfaces (VOF)."""
    motion, L, l0 = TankMotion(case), case.tank.length, 0.02
    entries = []
    for k, t in enumerate(np.arange(0, case.run.duration + 1e-9, case.run.frame_interval)):
        if particles:
            xs, ys = np.meshgrid(np.arange(l0 / 2, L, l0), np.arange(l0 / 2, case.depth + 0.03, l0))
            keep = ys < surface(case, xs, t)
            fluid = np.column_stack([xs[keep], ys[keep]])
            wall = np.column_stack([np.r_[np.arange(0, L, l0), np.zeros(20), np.full(20, L)],
                                    np.r_[np.zeros(int(np.ceil(L / l0))), np.linspace(0, 0.4, 20), np.linspace(0, 0.4, 20)]])
            pts = motion.to_inertial(np.vstack([fluid, wall]), t)
            kind = np.r_[np.zeros(len(fluid)), np.ones(len(wall))]
            pressure = np.r_[case.liquid.density * 9.81 * (case.depth - fluid[:, 1]).clip(0), np.zeros(len(wall))]
            mesh = meshio.Mesh(np.column_stack([pts, np.zeros(len(pts))]), [("vertex", np.arange(len(pts))[:, None])],
                               point_data={"pressure": pressure, "kind": kind, "free_surface": np.zeros(len(pts)),
                                           "velocity": np.zeros((len(pts), 3))})
            (out / "frames").mkdir(parents=True, exist_ok=True)
            meshio.write(out / "frames" / f"frame_{k:04d}.vtu", mesh)
            entries.append(f'<DataSet timestep="{t:g}" file="frames/frame_{k:04d}.vtu"/>')
        else:
            x = np.linspace(0, L, 60)
            line = motion.to_inertial(np.column_stack([x, surface(case, x, t)]), t)
            folder = out / "openfoam" / "postProcessing" / "freeSurface" / f"{t:g}"
            folder.mkdir(parents=True, exist_ok=True)
            cells = [("line", np.column_stack([np.arange(59), np.arange(1, 60)]))]
            meshio.write(folder / "alpha05.vtk", meshio.Mesh(np.column_stack([line, np.zeros(60)]), cells),
                         file_format="vtk", binary=False)
    if particles:
        (out / "frames.pvd").write_text('<?xml version="1.0"?><VTKFile type="Collection"><Collection>'
                                        + "".join(entries) + "</Collection></VTKFile>")


def fake_method(name, scale, lag, wall_time):
    """A run_case that writes an impact of `scale` times the experiment's first one,
    `lag` s late, and gauges following `surface`, delayed by `lag`."""
    def run_case(case, out, resume=False, progress=None, **options):
        out = Path(out)
        t = np.arange(0, case.run.duration, 5e-4)
        p = 100 * np.sin(2 * np.pi * t / PERIOD) + scale * IMPACT[1] * np.exp(
            -0.5 * ((t - IMPACT[0] - lag) / 0.02) ** 2)
        write_table(out / "probes.csv", t, {"sensor1": p})
        tg = np.arange(0, case.run.duration, 0.01)
        write_table(out / "gauges.csv", tg, {g.name: surface(case, np.array(g.x), tg - lag) for g in case.gauges})
        write_frames(case, out, particles=name == "mps")
        manifest = {"method": name, "status": "complete", "case": case.to_dict(), "wall_time_s": wall_time}
        write_json(out / "run.json", manifest)
        calls.append(name)
        return manifest
    return run_case


calls = []
FAKES = {"mps": fake_method("mps", 0.9, 0.01, 40.0), "vof": fake_method("vof", 1.1, 0.0, 300.0)}


@pytest.fixture
def fake_methods(monkeypatch):
    """The stand-in methods, and interFoam taken as present: the stand-ins do not run it."""
    calls.clear()
    monkeypatch.setattr(cli, "load_method", lambda name: FAKES[name])
    monkeypatch.setattr(tools, "available", lambda: True)


def test_verify_runs_scores_and_reports_then_reuses(tmp_path, fake_methods, capsys):
    out = tmp_path / "v"
    assert cli.main(["verify", CASE, "--out", str(out), *SETTINGS, "--jobs", "1"]) == 0
    printed = capsys.readouterr().out
    assert calls == ["mps", "vof"]  # linear: not a small amplitude (epsilon = 0.34)
    assert "linear: not applicable: amplitude too large" in printed
    scores = json.loads((out / "scores.json").read_text())
    sensor = {m: scores["methods"][m]["probes"]["sensor1"] for m in ("mps", "vof")}
    # one impact per method in 3 s, 0.9 and 1.1 times the experiment's (3683 Pa) over a
    # background below 100 Pa, smoothed 5 ms (a 40 ms pulse loses < 0.5 %): -10 % and
    # +10 % to within 100 / 3683 + 0.5 % = 3.2 %
    assert sensor["mps"]["relative_error"]["first"][0] == pytest.approx(-0.1, abs=0.032)
    assert sensor["vof"]["relative_error"]["first"][0] == pytest.approx(0.1, abs=0.032)
    gauge = scores["methods"]["mps"]["gauges"]["left"]
    assert gauge["source"] == "vof" and gauge["error"]["phase_lag_s"] == pytest.approx(0.01, abs=1e-3)
    html = (out / "report.html").read_text()
    # self-contained: every image is an embedded PNG, nothing is fetched
    sources = re.findall(r"<img[^>]*src='([^']*)'", html)
    assert len(sources) >= 6 and all(s.startswith("data:image/png;base64,") for s in sources)
    for s in sources:
        assert base64.b64decode(s.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert not re.search(r"(src|href)=['\"](http|file|/)", html)
    # the tables hold the metrics of the runs
    assert f"{100 * sensor['mps']['relative_error']['first'][0]:+.1f} %" in html
    assert f"{gauge['error']['nrms']:.3g}" in html
    md = (out / "report.md").read_text()
    assert "| mps |" in md and "![" in md and (out / "figures" / "case.png").exists()
    assert "Free-surface snapshots" in md and "snapshots.png" in md
    # a second verify reuses both complete runs, and --report-only runs nothing
    calls.clear()
    assert cli.main(["verify", CASE, "--out", str(out), *SETTINGS]) == 0
    assert calls == [] and "reused the complete run" in capsys.readouterr().out
    (out / "report.html").unlink()
    assert cli.main(["verify", CASE, "--out", str(out), *SETTINGS, "--report-only"]) == 0
    assert calls == [] and f"{gauge['error']['nrms']:.3g}" in (out / "report.html").read_text()
    # a different resolved case is not reused, and runs of the old setup leave the report
    assert cli.main(["verify", CASE, "--out", str(out), *SETTINGS, "--methods", "mps", "--set", "mps.spacing=0.01"]) == 0
    assert calls == ["mps"]
    assert "Not shown (runs of another setup of the case): " + str(out / "vof") in (out / "report.md").read_text()


def test_vof_runs_beside_the_in_process_methods(tmp_path, fake_methods, monkeypatch, capsys):
    # each stand-in waits until the other has started: one after the other, the first
    # would time out (10 s) and the test fail; side by side each sees the other running
    started = {m: threading.Event() for m in ("mps", "vof")}
    seen = {}

    def meeting(name, other):
        def run_case(case, out, resume=False, progress=None, **options):
            started[name].set()
            seen[name] = started[other].wait(10.0)
            seen[name + " stop"] = "stop" in options
            return FAKES[name](case, out, resume, progress)
        return run_case
    methods = {"mps": meeting("mps", "vof"), "vof": meeting("vof", "mps")}
    monkeypatch.setattr(cli, "load_method", lambda name: methods[name])
    out = tmp_path / "v"
    assert cli.main(["verify", CASE, "--out", str(out), *SETTINGS, "--jobs", "2", "--no-pyvista"]) == 0
    assert seen == {"mps": True, "vof": True, "mps stop": False, "vof stop": True}
    notes = json.loads((out / "verify.json").read_text())["methods"]
    assert notes["mps"].startswith("ran") and notes["mps"].endswith("; run beside vof")
    assert notes["vof"].endswith("; run beside mps")
    assert "vof: " in capsys.readouterr().out and "run beside mps" in (out / "report.md").read_text()
    # the scores are those of the runs one after the other (the first test's)
    scores = json.loads((out / "scores.json").read_text())
    assert scores["methods"]["vof"]["probes"]["sensor1"]["relative_error"]["first"][0] == pytest.approx(0.1, abs=0.032)


def test_an_interrupt_of_the_in_process_method_stops_the_vof_run(tmp_path, fake_methods, monkeypatch):
    stopped = threading.Event()

    def vof(case, out, resume=False, progress=None, stop=None, **options):
        assert stop.wait(10.0)   # an interFoam run polling its stop event
        stopped.set()
        raise KeyboardInterrupt("stopped")

    def mps(case, out, resume=False, progress=None, **options):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "load_method", lambda name: {"mps": mps, "vof": vof}[name])
    from slosh.case import load_case
    with pytest.raises(KeyboardInterrupt):
        verify.run_methods(load_case(CASE, ["run.duration=1"]), ["mps", "vof"], tmp_path, jobs=2)
    assert stopped.is_set()
    with pytest.raises(SloshError, match="--jobs = 0: 1 or more"):
        verify.run_methods(load_case(CASE), ["mps", "vof"], tmp_path, jobs=0)
    assert cli.main(["verify", CASE, "--jobs", "0", "--out", str(tmp_path / "refused")]) != 0
    assert not (tmp_path / "refused").exists()   # refused before any work


def test_run_beside_orders_results_and_raises_a_background_failure_after_the_foreground():
    from comparisons.beside import run_beside
    order = []
    results, value = run_beside([lambda stop: order.append("b1") or 1, lambda stop: order.append("b2") or 2],
                                lambda: order.append("f") or "f")
    assert results == [1, 2] and value == "f" and order.index("b1") < order.index("b2")

    def broken(stop):
        raise ValueError("background broke")
    done = []
    with pytest.raises(ValueError, match="background broke"):
        run_beside([broken, lambda stop: done.append("never")], lambda: done.append("foreground"))
    assert done == ["foreground"]   # the foreground finished; the job after the broken one never ran


def test_verify_without_openfoam_says_so_and_continues(tmp_path, fake_methods, monkeypatch, capsys):
    monkeypatch.setattr(tools, "available", lambda: False)
    out = tmp_path / "v"
    assert cli.main(["verify", CASE, "--out", str(out), *SETTINGS, "--no-pyvista"]) == 0
    assert calls == ["mps"]
    assert "vof: skipped: OpenFOAM's interFoam is not on PATH" in capsys.readouterr().out
    md = (out / "report.md").read_text()
    assert "interFoam is not on PATH" in md
    assert "matplotlib scatter of the particles read with meshio" in md  # the fallback is named


def test_quick_settings_and_support_rules():
    from slosh.case import load_case
    case = load_case(CASE)
    assert verify.quick_overrides(case) == {"mps.spacing": 0.01, "mps.dt": 0.0005, "vof.cell_size": 0.01,
                                           "run.duration": 6.0}
    # stabilised keeps its adaptive step (the fixed 0.5 ms one diverged at 4.87 s)
    assert verify.quick_overrides(load_case(CASE, ["mps.scheme=stabilised"])) == {
        "mps.spacing": 0.01, "vof.cell_size": 0.01, "run.duration": 6.0}
    small = load_case("thesis-surge-2d", ["motion.amplitude=0.002"])  # epsilon = 0.018
    assert verify.support(small, "linear")[0]
    assert not verify.support(load_case("thesis-surge-2d"), "linear")[0]  # epsilon = 0.53
    # free sloshing: linear theory applies below an initial wave of 10 % of the depth, on any 2D section
    assert verify.support(load_case("hydrostatic"), "linear")[0]                 # epsilon = 0
    assert "too large" in verify.support(load_case("free-sloshing", ["initial.amplitude=0.03"]), "linear")[1]
    assert verify.support(load_case("free-sloshing-baffle"), "linear")[0]         # epsilon = 0.05
    assert "still-water level" in verify.support(load_case("dambreak-martin-moyce"), "linear")[1]
    baffled_3d = load_case("thesis-surge", ["tank.baffles=[{orientation='bottom', position=1.0, size=0.06}]",
                                            "motion.amplitude=0.001"])
    assert "2D variant" in verify.support(baffled_3d, "linear")[1]
    quick = verify.quick_overrides(load_case("thesis-roll-2d"))
    assert quick["mps.spacing"] == 0.01 and quick["run.duration"] == 5.77  # 3 periods of 1.92146 s, rounded up
    # twice 30 mm would leave the 0.16 m box 2.7 spacings thick: capped at 0.16 / 4.01
    quick = verify.quick_overrides(load_case("dambreak-kleefsman-2005"))
    assert quick == {"mps.spacing": 0.0399, "vof.cell_size": 0.0399, "run.duration": 1.3}
    load_case("dambreak-kleefsman-2005", [f"{k}={v}" for k, v in quick.items()])   # accepted


def test_3d_snapshots_draw_the_mid_width_slice():
    """A 3D run's snapshot is its x-y section at mid-width: only the points within the
    slab around z = width / 2 are drawn (particles and a VOF interface alike)."""
    from comparisons.frames import Frame  # noqa: PLC0415
    from comparisons.snapshots import _split, snapshot_figure  # noqa: PLC0415
    from slosh.case import load_case  # noqa: PLC0415
    case = load_case("dambreak-kleefsman-2005")
    z = np.array([0.5, 0.51, 0.6, 0.2, 0.5])
    kind = np.array([0, 0, 0, 0, 1])
    points = np.column_stack([np.linspace(0.1, 0.5, 5), np.full(5, 0.1)])
    particles = Frame(0.3, points, {"kind": kind, "pressure": np.arange(5.0)}, [], {}, z)
    fluid, pressure, walls = _split(particles, (0.5, 0.018))
    np.testing.assert_array_equal(pressure, [0.0, 1.0])      # z = 0.5 and 0.51, not 0.6 or 0.2
    assert len(fluid) == 2 and len(walls) == 1
    interface = Frame(0.3, points, {}, [], {}, z)
    assert len(_split(interface, (0.5, 0.05))[0]) == 3
    assert len(_split(interface)[0]) == 5                     # no slab: everything (2D)
    png, note = snapshot_figure(case, [0.3], {"mps": [particles], "vof": [interface]}, prefer_pyvista=False,
                                slabs={"mps": 0.018, "vof": 0.05})
    assert png[:4] == b"\x89PNG" and "matplotlib" in note


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")
def test_report_renders_in_headless_chromium(tmp_path, fake_methods):
    out = tmp_path / "v"
    assert cli.main(["verify", CASE, "--out", str(out), *SETTINGS]) == 0
    n_images = (out / "report.html").read_text().count("<img")
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
             "--virtual-time-budget=10000"]
    url = (out / "report.html").as_uri()
    dom = subprocess.run(flags + ["--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    # the page's own script counts the images that decoded and the script errors
    assert f'data-images="{n_images}/{n_images}"' in dom and 'data-errors="0"' in dom
    shot = tmp_path / "shot.png"
    subprocess.run(flags + ["--window-size=1200,2400", f"--screenshot={shot}", url], capture_output=True, timeout=120)
    import matplotlib.image  # noqa: PLC0415
    pixels = matplotlib.image.imread(shot)
    assert pixels.std() > 0.05  # not a blank page: figures and text are drawn


def test_verify_with_the_real_mps_solver(tmp_path):
    pytest.importorskip("mps.runner")
    out = tmp_path / "real"
    args = ["verify", "hydrostatic", "--out", str(out), "--methods", "mps", "--set", "mps.spacing=0.0125",
            "--set", "run.duration=0.1", "--set", "run.frame_interval=0.05", "--no-pyvista"]
    assert cli.main(args) == 0
    scores = json.loads((out / "scores.json").read_text())
    mps = scores["methods"]["mps"]
    assert mps["status"] == "complete" and mps["wall_time_s"] > 0
    assert math.isfinite(mps["probes"]["bottom"]["peaks"]["max"])
    assert "<img" in (out / "report.html").read_text()


@pytest.mark.openfoam
@requires_openfoam
def test_verify_with_the_real_mps_and_vof_methods(tmp_path):
    pytest.importorskip("mps.runner")
    pytest.importorskip("comparisons.openfoam.runner")
    out = tmp_path / "real"
    args = ["verify", "hydrostatic", "--out", str(out), "--methods", "mps,vof", "--set", "mps.spacing=0.0125",
            "--set", "vof.cell_size=0.02", "--set", "run.duration=0.2", "--set", "run.frame_interval=0.1"]
    assert cli.main(args) == 0
    scores = json.loads((out / "scores.json").read_text())
    assert scores["methods"]["vof"]["status"] == "complete" and scores["methods"]["vof"]["resolution"]["cells"] > 0
    # no experiment for a tank at rest: the VOF run is the reference of the MPS run
    assert [r["kind"] for r in scores["references"]] == ["run"]
    bottom = scores["methods"]["mps"]["probes"]["bottom"]
    assert bottom["source"] == "vof"
    # both see about the hydrostatic rho g h = 981 Pa at the bottom, but the VOF probe reads
    # the cell centre 1 cm above the floor with 2 cm cells (rho g 0.09 m = 883 Pa, -10 %) and
    # the coarse MPS start-up overshoots by several % (measured: +19 % between the largest
    # values); 30 % still fails a factor-of-2 or sign error in either method.
    assert abs(bottom["relative_error"]["max"]) < 0.3
    # both runs' forces.csv: scored against the VOF run's and drawn
    fy = scores["methods"]["mps"]["forces"]["Fy"]
    assert fy["source"] == "vof"
    # the weight, 39.2 N of water (and 0.1 N of air in the VOF run): the largest
    # magnitudes agree to the coarse MPS start-up's few per cent
    assert abs(fy["max_abs_relative_error"]) < 0.1
    assert "Force and moment on the tank" in (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    assert "snapshots.png" in md and "Renderer:" in md  # particles and the VOF interface were drawn
