"""``slosh sweep``: parameter sweeps over case keys, on a process pool or a Dask cluster.

A sweep is a base case, overrides applied to every point (``--set``), keys removed
from the base case (``--unset``, e.g. ``motion.period`` so that a varied
``motion.period_ratio`` is the only period given, which keeps the case format's
"exactly one of" checks), and a grid of varied keys (``--vary``; several make the
Cartesian product).  Each point and method is an ordinary run directory
``DIR/runs/<key=value,...>/<method>/``, the same as ``slosh run`` writes.

A sweep is resumable: a point whose ``run.json`` says ``complete`` for the same
resolved case (the case in the manifest, compared without its ``source`` path) is
skipped, an interrupted one is resumed (``resume=True``), a failed one (``run.json``
``failed``, or ``sweep-error.json`` when the method raised before writing a
manifest) is recorded with its error and retried only with ``retry_failed``.

Executors: ``local`` (a ``spawn`` process pool, one process per core, BLAS pinned to
one thread) and ``dask://HOST:PORT`` (a ``distributed`` scheduler; the task is the
same :func:`run_point`, sent the case TOML text and the overrides; results are
written by the worker into ``DIR`` on a shared file system, or with
``transfer=True`` returned as file contents and written by this process).
Afterwards :mod:`comparisons.sweep_report` writes ``DIR/summary.csv`` and
``DIR/sweep.html``.
"""
from __future__ import annotations

import decimal
import hashlib
import itertools
import json
import logging
import os
import shutil
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from slosh.case import CASES_DIR, case_path, parse_value
from slosh.errors import CaseError
from slosh.results import MANIFEST, atomic_write_bytes, write_json

from .sweep_tasks import ERROR_FILE, build_case, run_dask, run_local, run_point  # noqa: F401  (run_point: the task)

log = logging.getLogger("slosh.sweep")

SWEEPS_DIR = CASES_DIR / "sweeps"
SPEC_FILE = "sweep.json"


# --------------------------------------------------------------------------- values and grids
def parse_values(text: str | list) -> list:
    """The values of one ``--vary``: a list ``0.4,0.5,0.6``, a range ``START:STOP:STEP``
    (inclusive of STOP when the steps land on it; computed in decimal arithmetic, so
    ``0.4:0.9:0.1`` gives exactly 0.4, 0.5, ..., 0.9) or, from a sweep file, a list."""
    if isinstance(text, (list, tuple)):
        values = list(text)
    elif ":" in text and "," not in text:
        values = _parse_range(text.strip())
    else:
        values = [parse_value(v.strip()) for v in text.split(",") if v.strip()]
    if not values:
        raise CaseError("--vary", text, "no values; give a list 0.4,0.5 or a range 0.4:0.9:0.1")
    if len(set(map(format_value, values))) != len(values):
        raise CaseError("--vary", text, "values repeat")
    return values


def _parse_range(text: str) -> list:
    parts = text.split(":")
    if len(parts) != 3:
        raise CaseError("--vary", text, "a range is START:STOP:STEP, e.g. 0.4:0.9:0.1")
    try:
        start, stop, step = (decimal.Decimal(p.strip()) for p in parts)
    except decimal.InvalidOperation as exc:
        raise CaseError("--vary", text, "START, STOP and STEP must be numbers") from exc
    if not step > 0 or stop < start:
        raise CaseError("--vary", text, "need STEP > 0 and STOP >= START")
    count = int((stop - start) // step) + 1
    if count > 100_000:
        raise CaseError("--vary", text, f"{count} values: too many")
    is_int = all(p.strip().lstrip("+-").isdigit() for p in parts)
    return [int(start + k * step) if is_int else float(start + k * step) for k in range(count)]


def format_value(value: Any) -> str:
    """A value as it appears in a point name: ``0.5``, ``3``, ``true``, ``koshizuka-1996``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(round(value, 12))
    return str(value).replace("/", "_").replace(",", "_")


def expand_grid(vary: dict[str, list]) -> list[dict[str, Any]]:
    """The Cartesian product of the varied keys, in the order given (last key fastest)."""
    keys = list(vary)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(vary[k] for k in keys))]


def point_name(point: dict[str, Any]) -> str:
    """The directory name of a point: ``liquid.fill_ratio=0.5,motion.period_ratio=1.1``."""
    return ",".join(f"{key}={format_value(value)}" for key, value in point.items()) or "base"


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    """``{"mps": {"spacing": 0.01}}`` (TOML dotted keys) -> ``{"mps.spacing": 0.01}``."""
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def case_fingerprint(case_dict: dict) -> str:
    """Hash of a resolved case as stored in ``run.json`` (``source`` left out: the same
    case read from another place is the same case)."""
    data = json.loads(json.dumps({k: v for k, v in case_dict.items() if k != "source"}, default=str))
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- the sweep
@dataclass
class Sweep:
    """A base case and what varies: everything a worker needs travels as plain data."""

    case: str
    vary: dict[str, list] = field(default_factory=dict)
    set: dict[str, Any] = field(default_factory=dict)
    unset: list[str] = field(default_factory=list)
    methods: list[str] = field(default_factory=lambda: ["mps"])
    description: str = ""
    name: str = ""

    def __post_init__(self):
        path = case_path(self.case)
        self.case_file = str(path.resolve())
        self.case_text = path.read_text()
        self.case_name = path.stem
        self.name = self.name or path.stem
        for key in self.vary:
            if key in self.set:
                raise CaseError(key, self.set[key], "is both varied and set; give it in one place")

    def build_case(self, point: dict[str, Any]):
        """The validated case of one point (raises CaseError before any work)."""
        return build_case(self.case_text, self.case_name, self.case_file, self.unset, {**self.set, **point})

    def to_dict(self) -> dict:
        return {"case": self.case, "case_file": self.case_file, "vary": self.vary, "set": self.set,
                "unset": self.unset, "methods": self.methods, "description": self.description}


def load_sweep(name_or_path: str) -> Sweep | None:
    """A sweep file (``cases/sweeps/<name>.toml`` or a path to a TOML with a ``[vary]``
    table): ``case``, ``description``, ``methods``, ``unset``, ``[vary]``, ``[set]``.
    ``None`` when the name is not a sweep file (then it is a base case)."""
    path = Path(name_or_path)
    if not (path.suffix == ".toml" and path.exists()):
        path = SWEEPS_DIR / f"{name_or_path}.toml"
        if not path.exists():
            return None
    data = tomllib.loads(path.read_text())
    if "vary" not in data:
        return None
    allowed = {"case", "description", "methods", "unset", "vary", "set"}
    for key in data:
        if key not in allowed:
            raise CaseError(f"sweep {path.name}: {key}", data[key], f"unknown key; allowed: {', '.join(sorted(allowed))}")
    case = data.get("case")
    if not case:
        raise CaseError(f"sweep {path.name}: case", case, "the base case (a name or a path) is required")
    if not Path(str(case)).is_absolute() and (path.parent / str(case)).exists():
        case = str(path.parent / str(case))
    vary = {k: parse_values(v) for k, v in _flatten(data["vary"]).items()}
    return Sweep(case=str(case), vary=vary, set=_flatten(data.get("set", {})), unset=list(data.get("unset", [])),
                 methods=list(data.get("methods", ["mps"])), description=str(data.get("description", "")))


# --------------------------------------------------------------------------- planning and state
@dataclass
class Job:
    """One point and method, with what was found on disk."""

    values: dict[str, Any]
    name: str
    method: str
    out: Path
    fingerprint: str
    state: str = "new"  # new | complete | failed | interrupted | stale
    error: str | None = None
    result: dict | None = None


def point_state(out: Path, fingerprint: str) -> tuple[str, str | None]:
    """What a run directory holds for this resolved case: ``complete``, ``failed``
    (with its error), ``interrupted`` (resume it), ``stale`` (another case: start
    again) or ``new``."""
    manifest_path = out / MANIFEST
    if manifest_path.exists():
        try:
            manifest = json.loads(manifest_path.read_text())
        except json.JSONDecodeError:
            return "stale", None
        if case_fingerprint(manifest.get("case", {})) != fingerprint:
            return "stale", None
        status = manifest.get("status")
        if status == "complete":
            return "complete", None
        if status == "failed":
            return "failed", manifest.get("error")
        return "interrupted", None
    error_path = out / ERROR_FILE
    if error_path.exists():
        record = json.loads(error_path.read_text())
        if record.get("fingerprint") == fingerprint:
            return "failed", record.get("error")
    return "new", None


def plan(sweep: Sweep, out: Path) -> list[Job]:
    """Every point and method of the sweep, each case validated before any work."""
    jobs = []
    for values in expand_grid(sweep.vary):
        name = point_name(values)
        case = sweep.build_case(values)
        fingerprint = case_fingerprint(case.to_dict())
        for method in sweep.methods:
            run_dir = out / "runs" / name / method
            state, error = point_state(run_dir, fingerprint)
            jobs.append(Job(values, name, method, run_dir, fingerprint, state, error))
    return jobs


def _task(sweep: Sweep, job: Job, transfer: bool, options: dict) -> dict:
    resume = job.state == "interrupted"
    seed = {}
    if transfer and resume:
        seed = {p.name: p.read_bytes() for p in job.out.glob("checkpoint*") if p.is_file()}
    return {"case_text": sweep.case_text, "case_name": sweep.case_name, "source": sweep.case_file,
            "unset": list(sweep.unset), "overrides": {**sweep.set, **job.values}, "method": job.method,
            "out": str(job.out.resolve()), "resume": resume, "fingerprint": job.fingerprint,
            "options": options.get(job.method, {}), "transfer": transfer, "seed_files": seed}


def run_sweep(sweep: Sweep, out: str | Path, executor: str = "local", workers: int | None = None,
              retry_failed: bool = False, transfer: bool = False, options: dict | None = None,
              report: Callable[[str], None] | None = None, summarise: bool = True,
              execute: bool = True) -> list[Job]:
    """Plan, run what is not finished, and write ``summary.csv`` and ``sweep.html``.

    Returns the jobs with their final state.  ``report`` receives one line per event
    (the CLI prints them).  ``execute=False`` runs nothing: it summarises what the
    directory holds (e.g. while another process runs the sweep).
    """
    out = Path(out)
    report = report or (lambda line: log.info("%s", line))
    jobs = plan(sweep, out)
    if execute:
        write_json(out / SPEC_FILE, sweep.to_dict())
    todo = [j for j in jobs if j.state in ("new", "interrupted", "stale") or (j.state == "failed" and retry_failed)]
    if not execute:
        todo = []
    for job in jobs:
        if job not in todo:
            report(f"skip   {job.name} [{job.method}]: {job.state}" + (f" ({job.error})" if job.error else ""))
    for job in todo:
        if job.state in ("stale", "failed") and job.out.exists():
            shutil.rmtree(job.out)  # start again from nothing: no frames of another case left behind
    by_out = {str(j.out.resolve()): j for j in todo}
    tasks = [_task(sweep, job, transfer, options or {}) for job in todo]
    for job in todo:
        report(f"queue  {job.name} [{job.method}]: {job.state if job.state != 'new' else 'to run'}"
               + (" (resume)" if job.state == "interrupted" else ""))

    def on_result(task: dict, result: dict) -> None:
        job = by_out[task["out"]]
        for rel, data in (result.pop("files", None) or {}).items():
            atomic_write_bytes(job.out / rel, data)
        if result["status"] == "failed" and not (job.out / ERROR_FILE).exists() and result.get("persist", True) \
                and not (job.out / MANIFEST).exists():
            write_json(job.out / ERROR_FILE, {"status": "failed", "error": result["error"], "method": job.method,
                                              "fingerprint": job.fingerprint})
        if result["status"] == "complete":
            (job.out / ERROR_FILE).unlink(missing_ok=True)  # a retried point that now succeeds
        job.state, job.error, job.result = result["status"], result.get("error"), result
        report(f"done   {job.name} [{job.method}]: {job.state}"
               + (f" in {result['wall_time_s']:.1f} s" if "wall_time_s" in result else "")
               + (f" ({job.error})" if job.error else ""))

    if tasks:
        if executor == "local":
            run_local(tasks, workers or _cores(), on_result)
        elif executor.startswith(("dask://", "tcp://")):
            run_dask(tasks, executor, on_result)
        else:
            raise CaseError("--executor", executor, "allowed: local, dask://HOST:PORT")
    if summarise:
        from comparisons.sweep_report import write_summary  # noqa: PLC0415  (NumPy, matplotlib)
        write_summary(out, sweep, jobs)
    return jobs


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


# --------------------------------------------------------------------------- CLI
def add_arguments(parser) -> None:
    parser.add_argument("case", help="a sweep file (cases/sweeps/<name>.toml, or a path), or a base case")
    parser.add_argument("--vary", action="append", default=[], metavar="KEY=VALUES",
                        help="a varied key: a list 0.4,0.5,0.6 or an inclusive range 0.4:0.9:0.1 (repeat for a grid)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override at every point")
    parser.add_argument("--unset", action="append", default=[], metavar="KEY",
                        help="remove a key of the base case, e.g. motion.period when varying motion.period_ratio")
    parser.add_argument("--methods", default=None, help="comma-separated methods (default: the sweep file's, else mps)")
    parser.add_argument("--out", default=None, help="sweep directory (default: runs/sweep-<name>)")
    parser.add_argument("--executor", default="local", help="local (process pool) or dask://HOST:PORT")
    parser.add_argument("--workers", type=int, default=None, help="local processes (default: the cores)")
    parser.add_argument("--retry-failed", action="store_true", help="run failed points again")
    parser.add_argument("--transfer", action="store_true",
                        help="dask: workers return result files instead of writing to a shared file system")
    parser.add_argument("--np", type=int, default=None, help="processes per VOF point")
    parser.add_argument("--summary-only", action="store_true",
                        help="run nothing: write summary.csv and sweep.html of what DIR holds")


def build_sweep(args) -> Sweep:
    """The sweep of the command line: a sweep file's, extended by --vary/--set/--unset."""
    sweep = load_sweep(args.case)
    name = Path(args.case).stem
    if sweep is None:
        sweep = Sweep(case=args.case)
    else:
        sweep.set = dict(sweep.set)
    for text in args.vary:
        key, values = _split(text, "--vary")
        sweep.vary[key] = parse_values(values)
    for text in args.set:
        key, value = _split(text, "--set")
        sweep.set[key] = value
    sweep.unset = list(sweep.unset) + list(args.unset)
    if args.methods:
        sweep.methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    sweep.name = name
    sweep.__post_init__()  # re-check the merged keys
    return sweep


def _split(text: str, flag: str) -> tuple[str, str]:
    if "=" not in text:
        raise CaseError(flag, text, "expected KEY=VALUE(S), e.g. liquid.fill_ratio=0.4:0.9:0.1")
    key, value = text.split("=", 1)
    return key.strip(), value.strip()


def main(args) -> int:
    from slosh.cli import METHODS  # noqa: PLC0415
    sweep = build_sweep(args)
    unknown = [m for m in sweep.methods if m not in METHODS]
    if unknown:
        raise CaseError("--methods", ",".join(unknown), f"allowed: {', '.join(sorted(METHODS))}")
    out = Path(args.out or os.path.join("runs", f"sweep-{sweep.name}"))
    options = {"vof": {"n_processes": args.np}} if args.np else {}
    try:
        jobs = run_sweep(sweep, out, executor=args.executor, workers=args.workers, retry_failed=args.retry_failed,
                         transfer=args.transfer, options=options, report=lambda line: print(line, flush=True),
                         execute=not args.summary_only)
    except KeyboardInterrupt:
        print(f"sweep interrupted; finished points are kept: run the same command again to go on ({out})",
              file=sys.stderr)
        return 130
    states = [j.state for j in jobs]
    counts = ", ".join(f"{states.count(s)} {s}" for s in sorted(set(states)))
    print(f"sweep {sweep.name} of {sweep.case_name}: {len(jobs)} runs ({counts}); {out / 'summary.csv'}, {out / 'sweep.html'}")
    return 0 if all(s == "complete" for s in states) else 1


