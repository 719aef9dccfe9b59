"""A run interrupted after a checkpoint and resumed gives the same results as one uninterrupted run."""
import json

import numpy as np
import pytest

from mps.runner import run_case
from slosh.case import load_case
from slosh.results import load_run


def small_case(extra=()):
    # a short roll of the SPHERIC tank at coarse spacing: walls move, the free surface moves
    return load_case("spheric10-lateral-water", ["mps.spacing=0.01", "run.duration=0.12",
                                                 "run.checkpoint_interval=0.05", "run.frame_interval=0.05", *extra])


@pytest.mark.parametrize("extra", [[], ["mps.scheme=consistent"], ["mps.neighbour_prefetch=true", "mps.verlet_skin=0.05"],
                                   # a limit far below any physical one, so that steps are taken again
                                   # (measured on this roll: 44 retries in 142 steps at 0.0005 l0, none at
                                   # 0.001 l0, where the step's pressure correction is about dt^2 g = 0.001 l0)
                                   ["mps.max_correction_displacement=0.0005"],
                                   # reused hierarchies refreshed: the rule's state restarts at a checkpoint
                                   ["mps.preconditioner_refresh=true"]],
                         ids=["default", "consistent", "prefetch", "retries", "refresh"])
def test_resume_reproduces_uninterrupted_run(tmp_path, extra):
    case = small_case(extra)
    full = run_case(case, tmp_path / "full")
    assert full["status"] == "complete"
    # interrupt: stop a little after the second checkpoint, then resume from it
    stopped = run_case(case, tmp_path / "cut", max_steps=int(full["steps"] * 0.9))
    assert stopped["status"] == "stopped"
    resumed = run_case(case, tmp_path / "cut", resume=True)
    assert resumed["status"] == "complete" and resumed["steps"] == full["steps"]
    a, b = load_run(tmp_path / "full"), load_run(tmp_path / "cut")
    np.testing.assert_array_equal(a.probe_t, b.probe_t)
    for name in a.probes:
        # same operations in the same order: equal to the last printed digit
        np.testing.assert_array_equal(a.probes[name], b.probes[name])
    for name in a.gauges:
        np.testing.assert_array_equal(a.gauges[name], b.gauges[name])
    # the force's impulses and the last sample's carry over the checkpoint
    assert list(a.forces) == ["Fx", "Fy", "Mz"] and a.force_t.size == a.probe_t.size - 1
    np.testing.assert_array_equal(a.force_t, b.force_t)
    for name in a.forces:
        np.testing.assert_array_equal(a.forces[name], b.forces[name])
    manifest = json.loads((tmp_path / "full" / "run.json").read_text())
    assert manifest["variants"]["pressure_equation"] == case.mps.pressure_equation
    # the consistent equation counts the unknown rows that kept the standard model
    kept = manifest["solver"]["rows_kept_standard"]
    assert (kept is None) == (case.mps.pressure_equation == "koshizuka-1996") and (kept is None or kept >= 0)
    # a thin skin on the roll: lists are searched every few steps, and prefetched
    prefetched = manifest["solver"]["neighbour_prefetched"]
    assert (prefetched is None) == (not case.mps.neighbour_prefetch) and (prefetched is None or prefetched > 0)
    cut = json.loads((tmp_path / "cut" / "run.json").read_text())
    assert (tmp_path / "cut" / cut["outputs"]["frames"]).exists()
    # the event counters survive the checkpoint: the resumed run reports the uninterrupted one's
    counters = ("wall_reflections", "isolated_steps", "rejected_steps", "pocket_particles_set_to_zero")
    assert {k: manifest["solver"][k] for k in counters} == {k: cut["solver"][k] for k in counters}
    refreshes = manifest["solver"]["preconditioner_refreshes"]
    assert (refreshes is None) == (not case.mps.preconditioner_refresh) and (refreshes is None or refreshes > 0)
    if "mps.max_correction_displacement=0.0005" in extra:
        assert manifest["solver"]["rejected_steps"] > 0
    # the liquid's volume record survives the checkpoint: first, lowest and last values alike
    density = {k: v for k, v in manifest["interior_number_density"].items() if k != "definition"}
    assert density == {k: v for k, v in cut["interior_number_density"].items() if k != "definition"}
    # 0.12 s of a gentle roll from rest: the interior keeps the lattice's n0 to 2 %
    # (measured 2026-12-22 on this roll at 10 mm, 1 s in: stabilised 0.993, consistent 0.979)
    assert abs(density["first"] - 1) < 0.02 and abs(density["min"] - 1) < 0.02, density


def test_resume_refuses_a_different_case(tmp_path):
    from slosh.errors import CaseError
    run_case(small_case(), tmp_path, max_steps=80)   # past the first checkpoint (0.05 s)
    assert (tmp_path / "checkpoint.npz").exists()
    other = load_case("spheric10-lateral-water", ["mps.spacing=0.01", "run.duration=0.12",
                                                  "run.checkpoint_interval=0.05", "mps.gamma=0.02"])
    with pytest.raises(CaseError, match="different case"):
        run_case(other, tmp_path, resume=True)
