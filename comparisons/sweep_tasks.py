"""Where the work of a sweep runs: the task function and the executors.

:func:`run_point` runs one method at one point from plain data (the case TOML text,
the keys to remove, the overrides), so that any executor can ship it: the local
``spawn`` process pool (:func:`run_local`, BLAS pinned to one thread in each worker)
or a Dask ``distributed`` scheduler (:func:`run_dask`).  :func:`build_case` is the
one way a point's case is made, used by the planner and by every worker alike.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import threading
import time
import tomllib
import traceback
from pathlib import Path
from typing import Any, Callable

from slosh.case import apply_overrides, case_from_dict
from slosh.errors import CaseError
from slosh.results import atomic_write_bytes, write_json

ERROR_FILE = "sweep-error.json"
BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def build_case(text: str, name: str, source: str, unset: list[str], overrides: dict[str, Any]):
    """Parse case TOML ``text``, delete the ``unset`` dotted keys, apply ``overrides``,
    validate.  Used identically by the planner and by every worker."""
    data = tomllib.loads(text)
    data.setdefault("name", name)
    for key in unset:
        node, parts = data, key.split(".")
        for part in parts[:-1]:
            node = node.get(part, {})
            if not isinstance(node, dict):
                raise CaseError(f"unset {key}", node, f"'{part}' is not a table")
        node.pop(parts[-1], None)
    apply_overrides(data, dict(overrides))
    return case_from_dict(data, base_dir=Path(source).parent, source=source)


# --------------------------------------------------------------------------- one task (runs on a worker)
def run_point(task: dict) -> dict:
    """Run one method at one point; picklable in and out, so any executor can run it.

    ``task``: ``case_text``, ``case_name``, ``source``, ``unset``, ``overrides``,
    ``method``, ``out`` (the run directory), ``resume``, ``fingerprint``, optional
    ``options`` (passed to the method), ``parent_pid`` (exit if that process dies),
    ``transfer`` (run in a scratch directory and return its files) and
    ``seed_files`` (files to place there first, e.g. a checkpoint to resume from).
    Never raises for a failing run: the error is returned and written to
    ``sweep-error.json``.
    """
    _pin_threads()
    if task.get("parent_pid"):
        _watch_parent(task["parent_pid"])
    transfer = bool(task.get("transfer"))
    out = Path(tempfile.mkdtemp(prefix="sweep-point-")) if transfer else Path(task["out"])
    for rel, data in (task.get("seed_files") or {}).items():
        atomic_write_bytes(out / rel, data)
    started = time.perf_counter()
    try:
        from slosh.cli import load_method  # noqa: PLC0415  (imports the method's package only here)
        case = build_case(task["case_text"], task["case_name"], task["source"], task["unset"], task["overrides"])
        manifest = load_method(task["method"])(case, out, resume=task["resume"], progress=None,
                                               **(task.get("options") or {}))
        status, error = manifest.get("status", "complete"), manifest.get("error")
        (out / ERROR_FILE).unlink(missing_ok=True)
    except Exception as exc:  # noqa: BLE001  (a failing point is recorded, the sweep goes on)
        status, error = "failed", f"{type(exc).__name__}: {exc}"
        write_json(out / ERROR_FILE, {"status": "failed", "error": error, "method": task["method"],
                                      "fingerprint": task["fingerprint"], "traceback": traceback.format_exc()})
    result = {"out": task["out"], "method": task["method"], "status": status, "error": error,
              "wall_time_s": time.perf_counter() - started, "host": os.uname().nodename}
    if transfer:
        result["files"] = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
        shutil.rmtree(out, ignore_errors=True)
    return result


def _pin_threads() -> None:
    for var in BLAS_VARS:
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits  # noqa: PLC0415
    except ImportError:
        return
    threadpool_limits(limits=1)


def _watch_parent(parent_pid: int) -> None:
    """Exit this worker when the sweep process that started it is gone (killed with
    SIGKILL, say), so that no orphan keeps writing into the sweep directory."""
    if getattr(_watch_parent, "started", False):
        return
    _watch_parent.started = True

    def watch():
        while True:
            if os.getppid() != parent_pid:
                os._exit(3)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True, name="sweep-parent-watch").start()


# --------------------------------------------------------------------------- executors
def run_local(tasks: list[dict], workers: int, on_result: Callable[[dict, dict], None]) -> None:
    import concurrent.futures as cf  # noqa: PLC0415
    import multiprocessing  # noqa: PLC0415
    from concurrent.futures.process import BrokenProcessPool  # noqa: PLC0415
    for var in BLAS_VARS:  # inherited by the spawned workers before they import NumPy
        os.environ[var] = "1"
    for task in tasks:
        task["parent_pid"] = os.getpid()
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    futures = {pool.submit(run_point, task): task for task in tasks}
    try:
        for future in cf.as_completed(futures):
            try:
                result = future.result()
            except BrokenProcessPool as exc:
                result = {"status": "interrupted", "error": f"worker process died: {exc}", "persist": False}
            except Exception as exc:  # noqa: BLE001
                result = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
            on_result(futures[future], result)
    except BaseException:
        for process in list(getattr(pool, "_processes", {}).values()):  # stop running points now
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def run_dask(tasks: list[dict], address: str, on_result: Callable[[dict, dict], None]) -> None:
    import distributed  # noqa: PLC0415
    given = address
    if address.startswith("dask://"):
        address = "tcp://" + address[len("dask://"):]
    try:
        client = distributed.Client(address, timeout="60s")
    except (OSError, TimeoutError) as exc:
        raise CaseError("--executor", given, f"no Dask scheduler answered there ({exc})") from exc
    with client:
        futures = {}
        for task in tasks:
            key = f"sweep-point-{hashlib.sha1(task['out'].encode()).hexdigest()[:12]}-{time.time_ns()}"
            futures[client.submit(run_point, task, key=key, pure=False)] = task
        try:
            for future in distributed.as_completed(list(futures)):
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001  (a lost worker, a task that could not run)
                    result = {"status": "interrupted", "error": f"{type(exc).__name__}: {exc}", "persist": False}
                on_result(futures[future], result)
        except BaseException:
            client.cancel(list(futures))
            raise
