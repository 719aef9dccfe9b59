"""``slosh sweep``: values and grids, sweep files, the impact statistics, resume after a
real kill, failure recording, and the Dask executor against the local one.

The sweeps are tiny (10 mm particles, 0.05-0.3 s of simulated time) so that the file
runs in about a minute on two loaded cores.
"""
import csv
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from comparisons import sweep as sw
from comparisons.sweep_report import IMPACT_FRACTION, probe_metrics
from slosh.case import first_natural_period, load_case
from slosh.cli import load_method
from slosh.errors import CaseError

DIVERGED = re.compile(r"left the tank|diverges")  # the MPS divergence guards' messages
TINY = {"mps.spacing": 0.01, "run.duration": 0.05, "run.frame_interval": 0.05}


# --------------------------------------------------------------------------- values, grids, names
def test_ranges_are_inclusive_and_exact():
    assert sw.parse_values("0.4:0.9:0.1") == [0.4, 0.5, 0.6, 0.7, 0.8, 0.9]  # exactly, not approximately
    assert sw.parse_values("0.1:0.3:0.1") == [0.1, 0.2, 0.3]  # np.arange(0.1, 0.3 + 0.1, 0.1) has 4 values
    assert sw.parse_values("0.7:1.2:0.1") == [0.7, 0.8, 0.9, 1.0, 1.1, 1.2]
    assert sw.parse_values("0.4:0.95:0.1")[-1] == 0.9  # a STOP off the steps is not passed
    assert sw.parse_values("1:5:2") == [1, 3, 5] and all(isinstance(v, int) for v in sw.parse_values("1:5:2"))
    assert sw.parse_values("0.4, 0.5,0.6") == [0.4, 0.5, 0.6]
    assert sw.parse_values("koshizuka-1996,zhang-wan-2011") == ["koshizuka-1996", "zhang-wan-2011"]
    assert sw.parse_values([0.4, 0.5]) == [0.4, 0.5]
    for bad in ("0.4:0.9", "0.9:0.4:0.1", "0.4:0.9:0", "a:b:c", "0.4,0.4", ""):
        with pytest.raises(CaseError):
            sw.parse_values(bad)


def test_grid_and_point_names():
    grid = sw.expand_grid({"liquid.fill_ratio": [0.5, 0.6], "motion.period_ratio": [0.9, 1.0, 1.1]})
    assert len(grid) == 6
    assert grid[0] == {"liquid.fill_ratio": 0.5, "motion.period_ratio": 0.9}
    assert grid[1] == {"liquid.fill_ratio": 0.5, "motion.period_ratio": 1.0}  # the last key varies fastest
    assert sw.point_name(grid[5]) == "liquid.fill_ratio=0.6,motion.period_ratio=1.1"
    assert sw.point_name({"a": 0.1 + 0.2, "b": 3, "c": True, "d": "x/y"}) == "a=0.3,b=3,c=true,d=x_y"
    assert len({sw.point_name(p) for p in grid}) == 6
    assert sw.expand_grid({}) == [{}] and sw.point_name({}) == "base"


def test_thesis_sweep_files():
    fill = sw.load_sweep("roof-fill-sweep")
    assert fill.case_name == "spheric10-roof" and fill.unset == ["liquid.depth"]
    cases = [fill.build_case({"liquid.fill_ratio": f}) for f in fill.vary["liquid.fill_ratio"]]
    assert [round(c.depth / c.tank.height, 12) for c in cases] == [0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert {c.motion.period for c in cases} == {1.1676}  # T0 of the 70 % fill at every fill
    period = sw.load_sweep("roof-period-sweep")
    t0 = first_natural_period(cases[3].tank, 0.3556, 9.8)
    assert abs(t0 - 1.1676) < 1e-3  # the thesis's T0 (1.1681 s from the closed form)
    for ratio in period.vary["motion.period_ratio"]:
        case = period.build_case({"motion.period_ratio": ratio})
        assert math.isclose(case.motion.period, ratio * t0, rel_tol=1e-12) and case.depth == 0.3556
    keep_period = sw.Sweep(case="spheric10-roof", vary={"motion.period_ratio": [1.0]})
    with pytest.raises(CaseError, match="exactly one of period and period_ratio"):
        sw.plan(keep_period, Path("/nonexistent"))  # validation before any work: the format's check holds


def test_command_line_extends_a_sweep_file():
    import argparse
    parser = argparse.ArgumentParser()
    sw.add_arguments(parser)
    args = parser.parse_args(["roof-fill-sweep", "--set", "mps.spacing=0.01", "--vary", "run.duration=1,2"])
    sweep = sw.build_sweep(args)
    assert sweep.name == "roof-fill-sweep" and sweep.set == {"mps.spacing": "0.01"}
    assert len(sw.expand_grid(sweep.vary)) == 12
    assert sweep.build_case({"liquid.fill_ratio": 0.5, "run.duration": 2}).mps.spacing == 0.01
    with pytest.raises(CaseError):
        sw.build_sweep(parser.parse_args(["hydrostatic", "--vary", "liquid.depth=0.1", "--set", "liquid.depth=0.1"]))


# --------------------------------------------------------------------------- impact statistics
def test_probe_metrics_of_known_bumps():
    """Gaussian bumps (sigma 20 ms) of 1, 2, 3, 4 kPa in four 1 s cycles.  The 5 ms
    smoothing lowers a bump's top by w^2 / (24 sigma^2) = 0.26 %: tolerance 0.5 %."""
    t = np.arange(0.0, 4.0, 1e-3)
    heights = [1000.0, 2000.0, 3000.0, 4000.0]
    p = sum(h * np.exp(-0.5 * ((t - (k + 0.5)) / 0.02) ** 2) for k, h in enumerate(heights))
    row = probe_metrics("s", t, p, period=1.0, p_static=0.0, p_scale=3000.0)
    assert row["s_threshold_pa"] == IMPACT_FRACTION * 3000.0
    assert row["s_impact"] is True and row["s_impacts"] == 4
    assert row["s_peak_count"] == 3  # the first cycle is not representative
    assert row["s_peak_mean"] == pytest.approx(3000.0, rel=5e-3)
    assert row["s_peak_std"] == pytest.approx(1000.0, rel=5e-3)
    assert row["s_peak_max"] == pytest.approx(4000.0, rel=5e-3)
    still = probe_metrics("s", t, 0.05 * p, period=1.0, p_static=0.0, p_scale=3000.0)  # 200 Pa < 300 Pa
    assert still["s_impact"] is False and still["s_impacts"] == 0 and math.isnan(still["s_peak_mean"])
    wet = probe_metrics("s", t, 900.0 + 0.05 * p, period=1.0, p_static=900.0, p_scale=3000.0)
    assert wet["s_impact"] is False  # the still-tank pressure at the probe is not an impact


# --------------------------------------------------------------------------- resume after a kill
def _cli(*words):
    return [sys.executable, "-m", "slosh.cli", "sweep", *words]


def _mtimes(root: Path) -> dict:
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


def _status(run_dir: Path):
    try:
        return json.loads((run_dir / "run.json").read_text()).get("status")
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def test_resume_after_a_real_kill(tmp_path):
    """Kill the sweep process with SIGKILL while point 2 of 3 runs, rerun: point 1 is
    not touched, point 2 resumes from its checkpoint, and a third run recomputes
    nothing.  The orphaned worker must stop by itself (it watches its parent)."""
    out = tmp_path / "sweep"
    words = ["hydrostatic", "--vary", "liquid.depth=0.1,0.12,0.14", "--set", "mps.spacing=0.01",
             "--set", "run.duration=0.3", "--set", "run.checkpoint_interval=0.05", "--set", "run.frame_interval=0.1",
             "--workers", "1", "--out", str(out)]
    runs = out / "runs"
    first, second = runs / "liquid.depth=0.1" / "mps", runs / "liquid.depth=0.12" / "mps"
    proc = subprocess.Popen(_cli(*words), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 150
    while not (_status(first) == "complete" and _status(second) == "running"):
        assert proc.poll() is None, f"the sweep ended before it could be killed: {proc.stdout.read()}"
        assert time.monotonic() < deadline, "point 2 never reached its first checkpoint"
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    time.sleep(1.5)  # the worker notices within 0.5 s
    frozen = _mtimes(out)
    time.sleep(3.0)  # an orphan would write a checkpoint about every second here
    assert _mtimes(out) == frozen, "a worker kept running after its sweep was killed"
    assert _status(second) == "running" and not (runs / "liquid.depth=0.14" / "mps" / "run.json").exists()

    done = _mtimes(first)
    rerun = subprocess.run(_cli(*words), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    assert "skip   liquid.depth=0.1 [mps]: complete" in rerun.stdout
    assert "queue  liquid.depth=0.12 [mps]: interrupted (resume)" in rerun.stdout
    assert "queue  liquid.depth=0.14 [mps]: to run" in rerun.stdout
    assert _mtimes(first) == done, "a finished point was recomputed"
    assert all(_status(runs / f"liquid.depth={d}" / "mps") == "complete" for d in ("0.1", "0.12", "0.14"))

    everything = {k: v for k, v in _mtimes(runs).items()}
    again = subprocess.run(_cli(*words), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and again.stdout.count("skip   ") == 3 and "queue" not in again.stdout
    assert _mtimes(runs) == everything, "nothing may be recomputed when everything is finished"
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["liquid.depth"] for r in rows] == ["0.1", "0.12", "0.14"] and {r["status"] for r in rows} == {"complete"}


# --------------------------------------------------------------------------- failures
def test_failures_are_recorded_skipped_and_retried(tmp_path):
    """mps.dt = 0.05 s moves particles 2.5 spacings in one step: the divergence guard
    stops the run at step 1.  A method that does not exist fails before any manifest.
    The good point's run directory is the one `slosh run` writes for the same case."""
    out = tmp_path / "sweep"
    sweep = sw.Sweep(case="hydrostatic", vary={"mps.dt": [0.0, 0.05]}, set=dict(TINY), methods=["mps", "nosuch"])
    jobs = {(j.values["mps.dt"], j.method): j for j in sw.run_sweep(sweep, out, workers=2)}
    assert jobs[0.0, "mps"].state == "complete"
    assert jobs[0.05, "mps"].state == "failed" and DIVERGED.search(jobs[0.05, "mps"].error)
    assert jobs[0.0, "nosuch"].state == "failed" and "nosuch" in jobs[0.0, "nosuch"].error
    assert json.loads((jobs[0.0, "nosuch"].out / sw.ERROR_FILE).read_text())["status"] == "failed"
    rows = {(r["mps.dt"], r["method"]): r for r in csv.DictReader((out / "summary.csv").open())}
    assert rows["0.05", "mps"]["status"] == "failed" and DIVERGED.search(rows["0.05", "mps"]["error"])
    assert rows["0.0", "mps"]["status"] == "complete" and rows["0.0", "mps"]["bottom_impact"] == "false"
    assert (out / "sweep.html").read_text().count("data:image/png;base64,") >= 2

    same = load_case("hydrostatic", [f"{k}={v}" for k, v in {**TINY, "mps.dt": 0.0}.items()])
    alone = load_method("mps")(same, tmp_path / "alone")  # what `slosh run` does
    point = jobs[0.0, "mps"].out
    assert json.loads((point / "run.json").read_text())["case"] == alone["case"]
    assert (point / "probes.csv").read_bytes() == (tmp_path / "alone" / "probes.csv").read_bytes()

    failed = jobs[0.05, "mps"].out / "run.json"
    before = failed.stat().st_mtime_ns
    lines = []
    again = {(j.values["mps.dt"], j.method): j for j in sw.run_sweep(sweep, out, workers=2, report=lines.append)}
    assert again[0.05, "mps"].state == "failed" and DIVERGED.search(again[0.05, "mps"].error)
    assert failed.stat().st_mtime_ns == before and not any(line.startswith("queue") for line in lines)
    retried = {(j.values["mps.dt"], j.method): j
               for j in sw.run_sweep(sweep, out, workers=2, retry_failed=True, report=lines.append)}
    assert failed.stat().st_mtime_ns > before, "--retry-failed must run the failed point again"
    assert retried[0.05, "mps"].state == "failed" and retried[0.0, "mps"].state == "complete"
    assert sum(line.startswith("queue") for line in lines) == 3  # the three failed runs: mps at dt 0.05 and nosuch twice


# --------------------------------------------------------------------------- Dask
def test_dask_cluster_gives_the_local_summary(tmp_path):
    """Four points of the SPHERIC lateral case on a real two-process LocalCluster, with
    the results sent back as files; the summary must equal the local pool's in every
    column but the wall time, and the probe records byte for byte."""
    distributed = pytest.importorskip("distributed")
    sweep = sw.Sweep(case="spheric10-lateral-water", vary={"liquid.depth": [0.093, 0.1], "motion.amplitude": [0.05, 0.0698]},
                     set={"mps.spacing": 0.01, "run.duration": 0.1})
    local = sw.run_sweep(sweep, tmp_path / "local", workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        address = "dask://" + cluster.scheduler_address.split("://", 1)[1]
        remote = sw.run_sweep(sweep, tmp_path / "dask", executor=address, transfer=True)
    assert [j.state for j in local] == [j.state for j in remote] == ["complete"] * 4
    assert len({j.result["host"] for j in remote}) >= 1 and all(j.result for j in remote)

    def table(path):
        with open(path / "summary.csv") as fh:
            rows = list(csv.DictReader(fh))
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]
    assert table(tmp_path / "local") == table(tmp_path / "dask")
    assert table(tmp_path / "local")[0]["sensor1_threshold_pa"] != ""
    for job in local:
        twin = tmp_path / "dask" / job.out.relative_to(tmp_path / "local")
        assert (twin / "probes.csv").read_bytes() == (job.out / "probes.csv").read_bytes()
        assert (twin / "frames.pvd").exists() and any((twin / "frames").iterdir())


def test_force_metrics_of_a_known_oscillation():
    """A force of 3 N at the excitation period on a 98 N weight, with a 1 ms spike of
    40 N: the 5 ms smoothing leaves a fifth of the spike (8 N) above 101 N; the
    amplitude after the first period is the 3 N (least squares at a known period over
    whole periods: exact but for the spike's share, 40 N x 1 ms x 2 / 3 s = 0.03 N)."""
    from comparisons.sweep_report import force_metrics  # noqa: PLC0415
    t = np.arange(0.0, 4.0, 1e-3)
    f = -98.0 + 3.0 * np.cos(2 * np.pi * t / 1.0)
    row = force_metrics("Fy", t, f, period=1.0)
    assert row["Fy_max_abs"] == pytest.approx(101.0, rel=1e-3)
    assert row["Fy_amplitude"] == pytest.approx(3.0, rel=1e-6)
    f[2500] -= 40.0
    spiked = force_metrics("Fy", t, f, period=1.0)
    assert spiked["Fy_max_abs"] == pytest.approx(98.0 + 3.0 + 40.0 / 5, rel=0.01)
    assert spiked["Fy_amplitude"] == pytest.approx(3.0, abs=0.03)
    short = force_metrics("Fy", t[:1500], f[:1500], period=1.0)
    assert math.isnan(short["Fy_amplitude"]) and short["Fy_max_abs"] > 100
