"""The benchmarks run and write their figures (speed itself is never asserted)."""
import json

import pytest

from slosh.cli import main
from slosh.errors import CaseError

from optional import requires_openfoam


def test_bench_mps_writes_its_figures(tmp_path, capsys):
    code = main(["bench", "mps", "hydrostatic", "--resolutions", "0.0125,0.01", "--steps", "3",
                 "--out", str(tmp_path)])
    assert code == 0
    result = json.loads((tmp_path / "bench.json").read_text())
    rows = result["mps"]
    assert [r["spacing"] for r in rows] == [0.0125, 0.01]
    for r in rows:
        assert r["steps"] == 3 and r["particles"]["total"] > r["particles"]["fluid"] > 0
        assert r["particle_steps_per_s"] > 0 and r["peak_memory_mb"] > 0 and r["step_cost_in_spmv"] > 0
        assert {"neighbours", "operators", "pressure_assembly", "pressure_solve"} <= set(r["time_per_phase_s"])
        assert r["neighbour_prefetched"] is None          # mps.neighbour_prefetch is off by default
        assert isinstance(r["rejected_steps"], int)       # mps.max_correction_displacement's retries, recorded
        # the phases are timed inside the timed steps (the setup inside the solve): together
        # at most the step, not the untimed step run after them for the matrix (with 3 steps
        # that one would add a third)
        phases = sum(v for k, v in r["time_per_phase_s"].items() if k != "pressure_setup")
        assert phases <= r["wall_per_step_s"], (phases, r["wall_per_step_s"])
        assert r["pressure_fraction"] == pytest.approx(r["time_per_phase_s"]["pressure_solve"] / r["wall_per_step_s"])
    assert result["mps_exponent"] is not None
    assert result["mps_exponent_vs_fluid"] is not None
    assert result["mps_exponent_vs_nnz"] is not None and result["spmv_exponent"] is not None
    assert all(n > 1 for n in result["nnz_per_unknown"])
    # the solver's own share of the peak: positive, and less than the whole process's
    for r in rows:
        assert 0 < r["baseline_memory_mb"] < r["peak_memory_mb"]
        assert 0 < r["solver_bytes_per_particle"] < r["bytes_per_particle"]
    assert result["memory_bytes_per_particle_fit"] is not None and result["memory_fixed_mb_fit"] is not None
    assert "bytes x particles" in (tmp_path / "bench.md").read_text()
    assert "particle-steps/s" in (tmp_path / "bench.md").read_text()
    assert "one SpMV alone" in (tmp_path / "bench.md").read_text()


def test_bench_vs_error_writes_plot_and_table(tmp_path):
    code = main(["bench", "--vs-error", "hydrostatic", "--resolutions", "0.0125,0.01,0.008",
                 "--vof-resolutions", "", "--duration", "0.05", "--out", str(tmp_path)])
    assert code == 0
    result = json.loads((tmp_path / "speed_vs_error.json").read_text())
    assert [r["resolution_m"] for r in result["rows"]] == [0.0125, 0.01, 0.008]
    assert all(r["error_name"].startswith("|bottom pressure") for r in result["rows"])
    assert any(r["pareto"] for r in result["rows"])
    assert (tmp_path / "speed_vs_error.png").stat().st_size > 1000


def test_vs_error_realisations_differ_by_round_off_and_are_summarised(tmp_path):
    from comparisons.speed_error import vs_error
    # 30 steps of the still tank: the re-sorting intervals 100 (the case's) and 101 never
    # sort within the run, so both realisations must agree to the last bit; the summary
    # row is their mean and range
    result = vs_error("hydrostatic", [0.0125], [], 0.03, tmp_path, realisations=2)
    (row,) = result["rows"]
    assert row["realisations"] == 2 and len(result["runs"]) == 2
    assert (tmp_path / "mps-0.0125-r1" / "run.json").exists()
    a, b = (r["error"] for r in result["runs"])
    assert a == b and row["error"] == a and row["error_min"] == row["error_max"] == a
    case = json.loads((tmp_path / "mps-0.0125-r1" / "run.json").read_text())["case"]
    assert case["mps"]["reorder_interval"] == 101
    assert "| 2 |" in (tmp_path / "speed_vs_error.md").read_text()


def test_variant_matrix_runs_and_reports_failures(tmp_path, monkeypatch):
    from comparisons import variants_matrix as vm
    monkeypatch.setattr(vm, "variant_list", lambda base=(): [("base", ""), ("weight", "x")])
    # a variant that cannot even load must be reported as failing, not crash the benchmark
    monkeypatch.setattr(vm, "_front", lambda overrides, queue: queue.put({"front": 0.05, "unloaded_steps": 3,
                                                                          "steps": 40}))
    monkeypatch.setattr(vm, "_sloshing", lambda overrides, queue: queue.put({"period": 0.04}))
    rows = vm.run_matrix(tmp_path, still_duration=0.02)
    assert rows[0]["still"]["pressure"] >= 0 and rows[0]["dambreak"]["front"] == 0.05
    assert "error" in rows[1]["still"]
    text = (tmp_path / "variants.md").read_text()
    assert "5.0 % pass" in text and "4.0 % FAIL" in text and "fails: CaseError" in text and "3 of 40 FAIL" in text


def test_variant_checks_run_jobs_at_a_time_in_order(tmp_path, monkeypatch):
    import os as os_
    import time
    from comparisons import variants_matrix as vm

    def slow(value, queue):
        start = time.time()
        time.sleep(0.5)
        queue.put({"value": value, "start": start, "end": time.time()})

    def crash(queue):
        os_._exit(3)   # the interpreter dies without a result
    results = vm._in_children([(slow, (1,)), (slow, (2,)), (crash, ()), (slow, (3,))], jobs=2)
    assert [r.get("value") for r in results] == [1, 2, None, 3]
    assert "exit code 3" in results[2]["error"]
    # two at a time: the first two ran at once (one at a time, one would start after the
    # other ended), and the fourth only after one of them had ended
    first, second, fourth = results[0], results[1], results[3]
    assert max(first["start"], second["start"]) < min(first["end"], second["end"])
    assert fourth["start"] >= min(first["end"], second["end"])
    assert all(r["wall_s"] >= 0.5 for r in (first, second, fourth))
    # the matrix itself with 2 jobs: the same rows as one at a time
    monkeypatch.setattr(vm, "variant_list", lambda base=(): [("base", ""), ("weight", "x")])
    monkeypatch.setattr(vm, "_front", lambda overrides, queue: queue.put({"front": 0.05, "unloaded_steps": 3,
                                                                          "steps": 40}))
    monkeypatch.setattr(vm, "_sloshing", lambda overrides, queue: queue.put({"period": 0.04}))
    monkeypatch.setattr(vm, "_still", lambda overrides, duration, queue: queue.put({"pressure": 0.01, "speed": 0.5}))
    one = vm.run_matrix(tmp_path / "one", still_duration=0.02)
    two = vm.run_matrix(tmp_path / "two", still_duration=0.02, jobs=2)
    strip = lambda rows: [{k: ({kk: vv for kk, vv in v.items() if kk != "wall_s"} if isinstance(v, dict) else v)
                           for k, v in row.items()} for row in rows]
    assert strip(one) == strip(two) and [r["variant"] for r in two] == ["base", "weight = x"]
    assert json.loads((tmp_path / "two" / "variants.json").read_text())["jobs"] == 2


def test_an_interrupt_of_the_variant_matrix_stops_its_running_checks(tmp_path):
    import os as os_
    import time
    from comparisons import variants_matrix as vm
    pid_file = tmp_path / "pid"

    def long(queue):
        pid_file.write_text(str(os_.getpid()))
        time.sleep(60)
        queue.put({})

    def quick(queue):
        time.sleep(0.5)
        queue.put({"ok": 1})

    def interrupted(k, result):
        raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        vm._in_children([(long, ()), (quick, ())], jobs=2, done=interrupted)
    with pytest.raises(ProcessLookupError):   # terminated and reaped, not left for 60 s
        os_.kill(int(pid_file.read_text()), 0)


def test_variant_matrix_sloshing_check_measures_the_period():
    import multiprocessing as mp
    from comparisons import variants_matrix as vm
    queue = mp.get_context("fork").Queue()
    # 3 linear periods at 20 mm (10 particles over the depth), the defaults: the fit must
    # find the wave's period near the linear one (measured 2026-12-15: -10.7 %, decay time
    # 0.51 s; -12.9 % at 10 mm); 30 % fails a fit that locks on to anything else
    vm._sloshing(["mps.spacing=0.02"], queue)
    result = queue.get()
    assert result["period"] < 0.3 and result["decay_time_s"] > 0


def test_variant_matrix_dambreak_check_counts_unloaded_steps():
    """The matrix's dam-break run (a/10, to t sqrt(2g/a) = 3) reports the front error and
    the steps in which the column's interior lost its load, and the count tells the
    schemes apart.  Measured 2026-12-15 at a/10: the defaults 35 of 362 steps (at a/20, 40 %
    of the steps of 1 <= t sqrt(2g/a) < 2), stabilised 0 of 188, the defaults with Lind's
    shifting 0 of 359; fronts 14.9 and 15.4 % ahead of Martin & Moyce (0.5 would be a
    broken run)."""
    import multiprocessing as mp
    from comparisons import variants_matrix as vm
    results = {}
    for scheme in ("mlparticle-sjtu", "stabilised"):
        queue = mp.get_context("fork").Queue()
        vm._front(["mps.spacing=0.005715", f"mps.scheme={scheme}"], queue)
        results[scheme] = queue.get()
        assert 0 < results[scheme]["front"] < 0.5 and results[scheme]["steps"] > 50
    assert results["mlparticle-sjtu"]["unloaded_steps"] > 0
    assert results["stabilised"]["unloaded_steps"] == 0


def test_variant_list_is_relative_to_its_base():
    from comparisons.variants_matrix import variant_list
    from mps.variants import SCHEMES
    plain = dict(variant_list())
    assert plain["gradient_correction"] == "true" and ("gradient", "koshizuka-1998") in variant_list()
    stabilised = variant_list(["mps.scheme=stabilised"])
    assert ("gradient_correction", "false") in stabilised
    # the base's own choices are not variants of it; the defaults' are
    assert ("gradient", SCHEMES["stabilised"]["gradient"]) not in stabilised
    assert ("gradient", "tanaka-masunaga-2010") in stabilised and ("shifting", "none") in stabilised
    # the Laplacian radii other than the base's, none below its number-density radius
    assert [v for k, v in stabilised if k == "re_laplacian"] == ["3.1", "2.1"]
    assert [v for k, v in variant_list(["mps.re_laplacian=3.1"]) if k == "re_laplacian"] == ["4.01", "2.1"]
    assert [v for k, v in variant_list(["mps.re_number_density=3.0"]) if k == "re_laplacian"] == ["3.1"]


def test_variant_matrix_refuses_a_bad_base(tmp_path, capsys):
    code = main(["bench", "variants", "--set", "mps.gradient=nonsense", "--out", str(tmp_path / "v")])
    assert code != 0 and "nonsense" in capsys.readouterr().err
    assert not (tmp_path / "v").exists()


def test_vs_error_keeps_a_failed_run_as_a_row(tmp_path):
    from comparisons.speed_error import vs_error
    # one Jacobi-preconditioned CG iteration cannot reach 1e3 times the 1e-8 tolerance:
    # the run stops with a numerical failure, which the study must record (status, no
    # error) and not die of
    result = vs_error("hydrostatic", [0.0125], [], 0.05, tmp_path,
                      overrides=["mps.pressure_solver=jacobi-cg", "mps.solver_max_iterations=1"])
    (row,) = result["rows"]
    assert row["status"].startswith("failed") and row["error"] != row["error"] and not row["pareto"]
    assert "failed" in (tmp_path / "speed_vs_error.md").read_text()


@pytest.mark.openfoam
@requires_openfoam
def test_vs_error_runs_vof_beside_mps_with_the_same_scores(tmp_path):
    from comparisons.speed_error import vs_error
    # --jobs 2 changes when the runs run, not what they compute: the MPS solver and a
    # one-process interFoam are deterministic, so every run's error is the same to the bit
    args = ("hydrostatic", [0.0125], [0.025], 0.1)
    apart = vs_error(*args, tmp_path / "apart")
    beside = vs_error(*args, tmp_path / "beside", jobs=2)
    assert not apart["vof_beside_mps"] and beside["vof_beside_mps"]
    assert [(r["method"], r["error"]) for r in beside["runs"]] == [(r["method"], r["error"]) for r in apart["runs"]]
    assert [r["method"] for r in beside["runs"]] == ["mps", "vof"]
    assert "ran beside the MPS runs" in (tmp_path / "beside" / "speed_vs_error.md").read_text()
    with pytest.raises(CaseError, match="--jobs"):
        vs_error(*args, tmp_path / "none", jobs=0)


def test_bench_ablation_runs_every_configuration(tmp_path):
    from comparisons.bench import ABLATIONS
    code = main(["bench", "ablation", "hydrostatic", "--resolutions", "0.0125", "--steps", "3", "--out", str(tmp_path)])
    assert code == 0
    rows = json.loads((tmp_path / "ablation.json").read_text())["rows"]
    assert [r["label"] for r in rows] == [label for label, _, _ in ABLATIONS]
    assert rows[0]["step_time_over_baseline"] == 1.0
    # each configuration really ran with its switch: the overrides reach the case
    by_label = {r["label"]: r for r in rows}
    assert "mps.verlet_skin=0" in by_label["no Verlet skin"]["overrides"]
    assert by_label["Jacobi CG"]["variants"]["pressure_solver"] == "jacobi-cg"
    assert "x baseline" in (tmp_path / "ablation.md").read_text()


def test_verlet_skin_zero_searches_every_step():
    from mps.step import MpsSolver
    from slosh.case import load_case
    solver = MpsSolver(load_case("hydrostatic", ["mps.spacing=0.0125", "mps.verlet_skin=0"]))
    for _ in range(4):
        solver.step()
    assert solver.neighbours.builds == 5   # the first step's viscosity search, then one per step


def test_bench_refuses_a_bad_resolution_before_any_run(tmp_path, capsys):
    # thesis-surge's 0.12 m depth needs 8 particles: 20 mm is refused with its key and
    # value, before the valid 15 mm resolution runs (nothing is written)
    code = main(["bench", "mps", "thesis-surge", "--resolutions", "0.015,0.02", "--steps", "1",
                 "--out", str(tmp_path / "b")])
    assert code != 0
    err = capsys.readouterr().err
    assert "mps.spacing = 0.02" in err and "too coarse" in err
    assert not (tmp_path / "b").exists()
    code = main(["bench", "mps", "hydrostatic", "--steps", "0", "--out", str(tmp_path / "b")])
    assert code != 0 and "--steps" in capsys.readouterr().err
    code = main(["bench", "--vs-error", "hydrostatic", "--jobs", "0", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code != 0 and "--jobs" in err and "1 or more" in err and not (tmp_path / "b").exists()


def test_bench_rounds_keep_each_resolutions_fastest(tmp_path):
    code = main(["bench", "mps", "hydrostatic", "--resolutions", "0.0125,0.01", "--steps", "2", "--rounds", "2",
                 "--out", str(tmp_path)])
    assert code == 0
    result = json.loads((tmp_path / "bench.json").read_text())
    for r in result["mps"]:
        assert r["rounds"] == 2 and len(r["wall_per_step_rounds_s"]) == 2
        assert r["wall_per_step_s"] == min(r["wall_per_step_rounds_s"])
    assert len(result["mps_exponent_rounds"]) == 2
    assert "2 rounds, round-robin" in (tmp_path / "bench.md").read_text()


def test_bench_mps_runs_the_consistent_scheme(tmp_path):
    """Its own pressure equation hands the benchmark its matrix too (for the SpMV unit)."""
    code = main(["bench", "mps", "hydrostatic", "--resolutions", "0.0125", "--steps", "3",
                 "--set", "mps.scheme=consistent", "--out", str(tmp_path)])
    assert code == 0
    row = json.loads((tmp_path / "bench.json").read_text())["mps"][0]
    assert row["step_cost_in_spmv"] > 0 and row["pressure_unknowns_max"] == row["particles"]["fluid"]


def test_bench_mps_simulate_times_steps_to_a_simulated_time(tmp_path):
    """--simulate T: the timed steps run from the warm-up to T simulated seconds, and the
    wall time per simulated second is that run's (the developed flow's, not the first
    steps')."""
    code = main(["bench", "mps", "dambreak-martin-moyce", "--resolutions", "0.007", "--simulate", "0.02",
                 "--out", str(tmp_path)])
    assert code == 0
    row = json.loads((tmp_path / "bench.json").read_text())["mps"][0]
    assert row["until_s"] == 0.02 and row["steps"] > 3
    # the timed steps end at the first step at or past 0.02 s: one step (at most dt_max,
    # 1 ms) beyond it; they began after the three warm-up steps
    assert 0.02 <= row["end_time_s"] < 0.02 + 1e-3
    assert 0 < row["end_time_s"] - row["simulated_time_s"] <= 3e-3
    assert row["wall_per_simulated_s"] == row["wall_time_s"] / row["simulated_time_s"]
    assert row["neighbour_builds"] >= 1
    assert "timed from the warm-up until t = 0.02 s" in (tmp_path / "bench.md").read_text()
    assert main(["bench", "mps", "hydrostatic", "--simulate", "0", "--out", str(tmp_path / "b")]) != 0
    assert main(["bench", "vof", "hydrostatic", "--simulate", "0.1", "--out", str(tmp_path / "c")]) != 0
    assert row["solver_refreshes"] is None


def test_bench_mps_counts_refreshed_hierarchies(tmp_path):
    """With mps.preconditioner_refresh the row counts the reused hierarchies whose finest
    level was refreshed (a two-level hierarchy: 700-odd unknowns at 3 mm), and bench.md
    says so."""
    code = main(["bench", "mps", "dambreak-martin-moyce", "--resolutions", "0.003", "--simulate", "0.01",
                 "--set", "mps.preconditioner_refresh=true", "--out", str(tmp_path)])
    assert code == 0
    row = json.loads((tmp_path / "bench.json").read_text())["mps"][0]
    assert row["solver_refreshes"] > 0
    assert row["solver_refreshes"] + row["solver_rebuilds"] <= row["steps"] + row["warmup_steps"] + row["rejected_steps"]
    assert f"({row['solver_refreshes']} reused hierarchies refreshed)" in (tmp_path / "bench.md").read_text()
