"""Every shipped case loads and runs a few MPS steps at coarse spacing."""
import math

import numpy as np
import pytest

from slosh.case import list_cases, load_case
from slosh.results import load_run
from mps.runner import run_case


def coarse(case_name):
    case = load_case(case_name)
    smallest = case.depth if case.liquid.column is None else min(case.liquid.column.width, case.depth)
    spacing = smallest / 8.5          # just finer than the coarsest allowed (8 particles over the depth)
    if case.dimension == 3:
        spacing = max(spacing, 0.015)
    return load_case(case_name, [f"mps.spacing={spacing}", "run.frame_interval=0"])


@pytest.mark.parametrize("name", list_cases())
def test_shipped_case_runs(name, tmp_path):
    case = coarse(name)
    manifest = run_case(case, tmp_path, max_steps=3)
    assert manifest["steps"] == 3
    run = load_run(tmp_path)
    assert list(run.probes) == [p.name for p in case.probes]
    assert list(run.gauges) == [g.name for g in case.gauges]
    assert np.all(np.isfinite(run.probe_t)) and all(np.all(np.isfinite(v)) for v in run.probes.values())


def test_period_ratio_resolves_to_closed_form():
    case = load_case("spheric10-roof-water")
    k = math.pi / 0.9
    t1 = 2 * math.pi / math.sqrt(9.81 * k * math.tanh(k * 0.3556))
    assert case.motion.period == pytest.approx(t1, rel=1e-12)
