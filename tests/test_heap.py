"""mps.heap: freed large blocks stay in the heap in 3D (measured faster there), not in 2D."""
import subprocess
import sys

import pytest

SCRIPT = """
import resource, sys
import numpy as np
import mps.heap as heap
applied = heap.retain_freed_memory(int(sys.argv[1]))
a = np.ones(10_000_000)          # 80 MB: above glibc's largest dynamic mmap threshold
r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):
    b = a * 2.0
    del b
print(int(applied), resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0)
"""


def run(dimension: int, setting: str | None):
    env = {"PATH": "/usr/bin:/bin", "NUMPY_MADVISE_HUGEPAGE": "0"}
    if setting is not None:
        env["SLOSH_HEAP_RETAIN"] = setting
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(dimension)], capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    return bool(int(out[0])), int(out[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_heap_retention_in_3d_only_and_it_removes_the_page_faults():
    applied_2d, faults_2d = run(2, None)
    applied_3d, faults_3d = run(3, None)
    applied_off, faults_off = run(3, "0")
    assert not applied_2d and applied_3d and not applied_off
    # without retention each 80 MB temporary is a fresh mmap: 10 x 19,500 pages faulted
    # in; with it the block is reused after the first round (one round's pages at most)
    assert faults_2d > 5 * 19_500 and faults_off > 5 * 19_500
    assert faults_3d < 2 * 19_500, f"{faults_3d} page faults with the heap retained"
