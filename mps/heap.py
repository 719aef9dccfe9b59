"""Keep freed large arrays in the C heap instead of returning them to the system.

glibc's ``malloc`` serves every block above its mmap threshold (dynamic, at most
32 MB) with a fresh ``mmap`` and unmaps it on ``free``: each such NumPy temporary
is then paid for again in page faults, the kernel zeroing every page at first touch.
A 2D step's pair arrays stay below 32 MB (2.3 million pairs at 85,000 particles:
18 MB), a 3D step's do not (8.8 million pairs at 10 mm: 70 MB each, and a step
allocates about 2.5 GB of them).  Raising the mmap threshold to 1 GB and the trim
threshold to 2 GB keeps those blocks in the heap for reuse.

Measured on thesis-surge (3D, 10 mm, 158,000 particles, 5 steps after 3, two rounds
alternated, before the pair-list change of 261040b): 3.42 and 3.11 s per step of which
1.06 and 0.66 s in the kernel, against 2.56 and 2.52 s with 0.24 and 0.12 s; peak
resident memory 1,606 against 1,978 MB (freed blocks stay mapped: the heap
fragments).  The 0.75 mm dam break (2D) is unchanged (484/449 against 444/446 ms,
549/560 MB both).  So the solver sets it in 3D only; ``SLOSH_HEAP_RETAIN=0`` in the
environment turns it off (memory first), ``=1`` turns it on in 2D as well.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os

log = logging.getLogger(__name__)

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD = 1 << 30          # 1 GB: larger blocks still come from mmap
TRIM_THRESHOLD = (1 << 31) - 1    # 2 GB of free heap top before it is returned

_applied = False


def retain_freed_memory(dimension: int) -> bool:
    """Apply the thresholds once per process where they pay (see the module), on glibc
    only.  Returns True if they are in force."""
    global _applied
    if _applied:
        return True
    setting = os.environ.get("SLOSH_HEAP_RETAIN", "")
    if setting == "0" or (setting != "1" and dimension != 3):
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        log.debug("no glibc mallopt (%s): heap thresholds left as they are", name)
        return False
    ok = mallopt(M_MMAP_THRESHOLD, ctypes.c_int(MMAP_THRESHOLD)) == 1
    ok &= mallopt(M_TRIM_THRESHOLD, ctypes.c_int(TRIM_THRESHOLD)) == 1
    _applied = bool(ok)
    if _applied:
        log.debug("heap: mmap threshold %d, trim threshold %d", MMAP_THRESHOLD, TRIM_THRESHOLD)
    return _applied
