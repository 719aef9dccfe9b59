"""Runs whose work is a child process (OpenFOAM's interFoam), run beside the in-process ones.

The MPS solver and linear theory compute in this process; a VOF run computes in
interFoam, and its Python side only writes the case, polls the solver's log every
``comparisons.openfoam.runner.POLL_S`` and reads the results.  On a machine of two or
more cores the two kinds can run at the same time in one process: the VOF runs in a
background thread, in order, while the caller runs the rest.  ``slosh verify`` and
``slosh bench --vs-error`` do so when ``--jobs`` is 2 or more.  Measured 2026-12-22 on
the 2-core machine (the README's main job, `slosh verify spheric10-lateral-water --quick
--set mps.scheme=stabilised`, one after the other): 142.7 s with the VOF run beside the
MPS run against 206.8 s one after the other, the MPS run 63.0 against 62.6 s and the
VOF run 136.4 against 137.9 s, the scores the same to every printed digit.

Each background job receives a :class:`threading.Event`; a job that runs a child
process stops it when the event is set (the VOF runner's ``stop`` option).  The event
is set when the caller's own work raises (an interrupt included): the background job
is then stopped and waited for, and the caller's exception goes on.  A background
job's own exception is raised in the caller once the caller's work is done.
"""
from __future__ import annotations

import logging
import os
import threading
from collections.abc import Callable, Sequence
from typing import TypeVar

log = logging.getLogger(__name__)

T = TypeVar("T")
U = TypeVar("U")

#: how long the caller waits on the background thread between checks for an interrupt
JOIN_S = 0.2


def check_jobs(jobs: int) -> None:
    """Refuse a ``--jobs`` below 1 (runs or checks at a time), before any work."""
    if jobs < 1:
        from slosh.errors import CaseError  # noqa: PLC0415
        raise CaseError("--jobs", jobs, "1 or more")


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def run_beside(background: Sequence[Callable[[threading.Event], T]],
               foreground: Callable[[], U]) -> tuple[list[T], U]:
    """Run the ``background`` jobs one after another in a thread while ``foreground``
    runs here; return the background results (in order) and the foreground's."""
    stop = threading.Event()
    results: list[T] = []
    failure: list[BaseException] = []

    def work() -> None:
        for job in background:
            if stop.is_set():
                return
            try:
                results.append(job(stop))
            except BaseException as exc:  # noqa: BLE001  (re-raised in the caller)
                failure.append(exc)
                return

    thread = threading.Thread(target=work, name="slosh-beside", daemon=True)
    thread.start()
    try:
        value = foreground()
        while thread.is_alive():
            thread.join(JOIN_S)
    except BaseException:
        stop.set()
        log.warning("stopping the runs beside this one")
        thread.join()
        raise
    if failure:
        raise failure[0]
    return results, value


__all__ = ["cores", "run_beside"]
