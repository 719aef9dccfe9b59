"""A run repeats bit for bit: in the same process and in another one.

CI regression of solver accuracy compares a run with the last one; a chaotic flow grows a
difference in the last bit into a different realisation within a second (docs/findings.md,
"Two runs of one command"), so every input a run takes must be the same each time.  The
one that was not: the natural period that resolves ``motion.period_ratio`` for a baffled
or chamfered section, an ARPACK eigenvalue whose start vector SciPy drew from the
operating system's entropy (reference.modes.modal_basis now seeds it).
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from reference.modes import modal_basis
from slosh.case import load_case

ROOT = Path(__file__).resolve().parents[1]

# MPS on the baffled forced surge, whose period is 1.3 times the section's finite-element
# T1: the state's digest after 20 steps (the walls' speed enters at the first)
STEPS = """
import hashlib, sys
import numpy as np
from threadpoolctl import threadpool_limits
from mps.step import MpsSolver
from slosh.case import load_case
case = load_case("forced-surge-baffle", ["mps.scheme=stabilised"])
digest = hashlib.sha256(np.float64(case.motion.period).tobytes())
with threadpool_limits(limits=1):
    s = MpsSolver(case)
    for _ in range(20):
        s.step()
for a in (s.position, s.velocity, s.pressure):
    digest.update(np.ascontiguousarray(a).tobytes())
print(repr(case.motion.period), digest.hexdigest())
"""


def test_section_eigenvalues_repeat_in_one_process():
    case = load_case("forced-surge-baffle")
    runs = [modal_basis(case.tank, case.depth, 8, dimension=2).lam for _ in range(5)]
    # exact equality: the same matrices and the same start vector give the same round-off.
    # Without the seeded start, measured 2026-12-25 (SciPy 1.17.1): the first eigenvalue
    # of this section took four different values in five processes, 3.90630182467588 to
    # ...8956 (2e-15 of itself apart)
    for lam in runs[1:]:
        assert np.array_equal(lam, runs[0]), np.abs(lam / runs[0] - 1).max()


def test_mps_steps_repeat_bit_for_bit_in_other_processes():
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    outs = []
    for seed in ("0", "1"):   # different string hashes too
        done = subprocess.run([sys.executable, "-c", STEPS], capture_output=True, text=True, cwd=ROOT,
                              env={**env, "PYTHONHASHSEED": seed}, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        outs.append(done.stdout.split()[-2:])
    # the period to the bit, then every particle's position, velocity and pressure after
    # 20 steps.  Measured 2026-12-25 before the seeded start: the period was
    # 1.319489135758278 in one process and 1.3194891357582788 in another, the walls'
    # speed after one step 5.1593246151742256e-08 against ...74219e-08 m/s
    assert outs[0][0] == outs[1][0], f"the resolved period differs: {outs[0][0]} and {outs[1][0]}"
    assert outs[0][1] == outs[1][1], "the MPS state after 20 steps differs between processes"


def test_slosh_run_writes_the_same_results_twice(tmp_path):
    """The command a user runs: every series it writes, byte for byte, and the whole
    state in its checkpoint (at 0.04 s), bit for bit: the series' nine digits would show
    a last-bit difference only after about 0.15 s (measured 2026-12-25, before the
    seeded start: probes apart from the 7th digit at 0.15 s)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    results = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        done = subprocess.run([sys.executable, "-m", "slosh", "run", "forced-surge-baffle", "--set",
                               "mps.scheme=stabilised", "--set", "run.duration=0.05", "--set",
                               "run.checkpoint_interval=0.04", "--set", "run.frame_interval=0", "--out", str(out)],
                              capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        digest = {name: hashlib.sha256((out / name).read_bytes()).hexdigest()
                  for name in ("probes.csv", "gauges.csv", "forces.csv")}
        with np.load(out / "checkpoint.npz") as state:
            assert "position" in state.files, state.files
            digest.update({key: hashlib.sha256(np.ascontiguousarray(state[key]).tobytes()).hexdigest()
                           for key in state.files})
        results.append(digest)
    differ = sorted(key for key in results[0] if results[0][key] != results[1].get(key))
    assert not differ, f"differ between the two runs: {differ}"
