"""``slosh verify CASE [--out DIR] [--methods mps,vof,linear] [--quick] [--set KEY=VALUE]``.

The main job of the suite:

1. run every requested method the case supports into ``DIR/<method>`` -- VOF only
   when OpenFOAM's ``interFoam`` is on PATH, linear theory only for small-amplitude
   surge or roll of unbaffled rectangles -- reusing runs already complete there for
   the same resolved case (and resuming interrupted ones);
2. score them against the best reference (the case's experiment, else linear theory
   for small amplitudes, else the finest VOF run; :mod:`comparisons.compare`);
3. write ``DIR/report.html`` and ``DIR/report.md`` (:mod:`comparisons.report`), and
   ``DIR/scores.json``.

``--report-only`` rebuilds the report from what ``DIR`` holds, running nothing.
"""
from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path

from slosh import cli as slosh_cli
from slosh.case import baffle_spacing_limit, load_case, obstacle_spacing_limit
from slosh.errors import SloshError
from slosh.progress import make_progress
from slosh.results import MANIFEST, write_json

from . import beside, compare, report, tables
from .openfoam import tools

log = logging.getLogger("slosh.verify")

ALL_METHODS = ("mps", "vof", "linear")

# --quick: coarse resolutions and a shorter record, so that the README's main command
# `slosh verify spheric10-lateral-water --quick` finishes in under 10 minutes on 2 cores.
# 6.0 s covers the experiment's first three impacts (2.37, 4.07, 5.67 s).
QUICK = {
    "spheric10-lateral-water": {"mps.spacing": 0.01, "vof.cell_size": 0.01, "run.duration": 6.0},
}
# The MPS step under --quick, by case and scheme; absent, the scheme's own (adaptive Courant)
# step.  At 10 mm on spheric10-lateral-water the MLParticle-SJTU defaults (Courant 0.1) had
# their adaptive step collapse below 1e-5 s at the first impact (a few splash particles at
# 15-25 m/s), and a fixed 1 ms step lost a particle through the floor at 1.9 s; 0.5 ms ran
# through.  `stabilised` is the other way round (measured 2026-12-14 at 1dd4028 and at
# 9e07cb8 alike): the fixed 0.5 ms step diverged at t = 4.87 s (a particle at 497 m/s),
# while its adaptive step (Courant 0.2) ran the 6 s in 47.9 s, 7,160 steps, and 7.6 s in four
# runs of four that differed by round-off (`slosh bench --vs-error`).
QUICK_MPS_DT = {("spheric10-lateral-water", "mlparticle-sjtu"): 0.0005}


def quick_overrides(case) -> dict:
    """Coarse settings for any case: the case's own entry in :data:`QUICK` (with its MPS
    step for the case's scheme, :data:`QUICK_MPS_DT`), else twice
    the MPS spacing (capped so that the depth keeps 8 particles, every obstacle
    ``mps.re_laplacian`` spacings of thickness and every thick baffle its thickness in the
    MPS plate, :func:`slosh.case.baffle_spacing_limit`), VOF cells of that size,
    and at most three excitation periods (3 s without excitation)."""
    if case.name in QUICK:
        quick = dict(QUICK[case.name])
        dt = QUICK_MPS_DT.get((case.name, case.mps.scheme))
        if dt is not None:
            quick["mps.dt"] = dt
        return quick
    smallest = min(case.depth, case.liquid.column.width if case.liquid.column else case.depth)
    spacing = min(2 * case.mps.spacing, smallest / 8)
    spacing = min(spacing, obstacle_spacing_limit(case), baffle_spacing_limit(case))
    period = compare.excitation_period(case.to_dict())
    # rounded up to 10 ms: OpenFOAM writes times to its own precision, so round ends are safer
    duration = min(case.run.duration, math.ceil(100 * 3 * period) / 100 if period else 3.0)
    return {"mps.spacing": float(f"{spacing:.3g}"), "vof.cell_size": float(f"{spacing:.3g}"), "run.duration": duration}


def add_arguments(parser) -> None:
    parser.add_argument("case", help="case name (see `slosh cases`) or path to a TOML file")
    parser.add_argument("--out", default=None, help="directory for the runs and the report (default runs/verify-<case>)")
    parser.add_argument("--methods", default=",".join(ALL_METHODS), help="comma-separated subset of mps,vof,linear")
    parser.add_argument("--quick", action="store_true", help="coarse resolution and a short record (minutes)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a case key for every method, e.g. --set mps.spacing=0.01 (repeatable)")
    parser.add_argument("--np", type=int, default=None, help="processes for the VOF run")
    parser.add_argument("--jobs", type=int, default=None,
                        help="2 or more: the VOF run beside the in-process methods (default: 2 where the "
                             "cores outnumber the VOF run's processes, else 1)")
    parser.add_argument("--report-only", action="store_true", help="rebuild the report from DIR without running")
    parser.add_argument("--no-pyvista", action="store_true", help="draw snapshots with matplotlib only")


# --------------------------------------------------------------------------- support
def support(case, method: str) -> tuple[bool, str]:
    """Whether ``method`` applies to ``case`` here, and why (not)."""
    if method == "vof":
        if not tools.available():
            return False, "skipped: OpenFOAM's interFoam is not on PATH (Debian: apt-get install -y openfoam)"
        return True, "OpenFOAM interFoam"
    if method == "linear":
        kind = case.motion.kind
        if kind == "table":
            from slosh.motion import read_motion_table  # noqa: PLC0415
            other = set(read_motion_table(case.motion.file)) - {"t", *compare.LINEAR_DOFS}
            if other:
                return False, ("not applicable: linear theory here covers surge and roll only (the motion "
                               f"table also has {', '.join(sorted(other))})")
        elif kind not in (*compare.LINEAR_DOFS, "none"):
            return False, f"not applicable: linear theory here covers surge and roll only (motion is {kind})"
        if case.liquid.column is not None:
            return False, "not applicable: a dam break has no still-water level"
        if case.tank.obstacles:
            return False, "not applicable: linear theory here meshes baffles and chamfers, not obstacles"
        if case.dimension == 3 and (case.tank.baffles or case.tank.chamfers):
            return False, ("not applicable: the linear response of a baffled or chamfered tank is computed on "
                           "its 2D section (run the case's 2D variant)")
        eps = compare.amplitude_parameter(case.to_dict())
        if not eps < compare.LINEAR_LIMIT:
            return False, (f"not applicable: amplitude too large for linear theory (wall elevation / depth "
                           f"epsilon = {eps:.3g} >= {compare.LINEAR_LIMIT})")
        return True, f"linear potential flow (epsilon = {eps:.3g})"
    if method == "mps":
        return True, "MPS particle solver"
    return False, f"unknown method (known: {', '.join(ALL_METHODS)})"


def existing_run(case, run_dir: Path) -> str:
    """The stored run for this resolved case: ``complete`` or ``failed`` (both kept as
    they are: a deterministic failure would only repeat), ``partial`` (interrupted:
    resume it), or ``none`` (absent, unreadable, or of another case setup: rerun)."""
    path = run_dir / MANIFEST
    if not path.exists():
        return "none"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return "none"
    if compare.normalised_case(manifest.get("case", {})) != compare.normalised_case(case.to_dict()):
        return "none"
    return manifest.get("status") if manifest.get("status") in ("complete", "failed") else "partial"


def run_method(case, method: str, run_dir: Path, n_processes: int | None = None,
               stop=None) -> tuple[str, float]:
    """Run (or reuse, or resume) one method; returns what was done and the seconds it took.
    ``stop``: the stop event of a VOF run beside the others (:mod:`comparisons.beside`),
    which shows no progress bar: it would overwrite the other run's."""
    state = existing_run(case, run_dir)
    if state == "complete":
        return "reused the complete run", 0.0
    if state == "failed":
        return f"kept the failed run (delete {run_dir} to try again)", 0.0
    run_case = slosh_cli.load_method(method)
    options = {"n_processes": n_processes} if (method == "vof" and n_processes) else {}
    if stop is not None:
        options["stop"] = stop
    started = time.perf_counter()
    progress = make_progress(case.run.duration) if stop is None else None
    run_case(case, run_dir, resume=state == "partial", progress=progress, **options)
    return ("resumed and completed" if state == "partial" else "ran"), time.perf_counter() - started


# --------------------------------------------------------------------------- main
def main(args) -> int:
    if getattr(args, "verbose", 0) < 2:  # finite-element assembly logs every matrix at INFO
        logging.getLogger("skfem").setLevel(logging.WARNING)
    if args.jobs is not None:
        beside.check_jobs(args.jobs)
    # the quick settings depend on the scheme, which --set may choose
    base = load_case(args.case, list(args.set))
    overrides = [f"{k}={v}" for k, v in quick_overrides(base).items()] if args.quick else []
    overrides += list(args.set)
    case = load_case(args.case, overrides)
    out = Path(args.out or Path("runs") / f"verify-{case.name}{'-quick' if args.quick else ''}")
    out.mkdir(parents=True, exist_ok=True)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in ALL_METHODS]
    if unknown:
        raise SloshError(f"--methods: unknown {unknown}; choose from {', '.join(ALL_METHODS)}")
    notes = {"case": case.name, "overrides": overrides, "quick": bool(args.quick), "methods": {}}
    started = time.perf_counter()
    if args.report_only:
        old = out / report.NOTES
        notes = json.loads(old.read_text()) if old.exists() else notes
    else:
        notes["methods"] = run_methods(case, methods, out, args.np, args.jobs)
        write_json(out / report.NOTES, _merged_notes(out / report.NOTES, notes))
    scores = report.build_report(out, case, prefer_pyvista=not args.no_pyvista)
    print()
    for table in tables.score_tables(scores)[:1 + len(case.probes)]:
        print(tables.to_text(table))
        print()
    print(f"report: {out / 'report.html'} and {out / 'report.md'} ({time.perf_counter() - started:.0f} s in all)")
    return 0 if any(m.get("status") == "complete" for m in scores["methods"].values()) or args.report_only else 1


def _merged_notes(path: Path, notes: dict) -> dict:
    """Keep the notes of methods verified earlier into the same directory for the same
    case and overrides (e.g. ``--methods mps`` and ``--methods vof`` run separately)."""
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return notes
    if (old.get("case"), old.get("overrides")) != (notes["case"], notes["overrides"]):
        return notes
    return {**notes, "methods": {**old.get("methods", {}), **notes["methods"]}}


def run_methods(case, methods, out: Path, n_processes=None, jobs: int | None = None) -> dict:
    """Run each method into ``out/<method>``; the notes of each, by method.  With
    ``jobs`` of 2 or more (default: 2 where the cores outnumber the VOF run's processes) the VOF run,
    whose work is interFoam's process, runs beside the others (:mod:`comparisons.beside`),
    and each method's note says so: its wall time was then measured with the other
    method on the machine's other core."""
    vof_processes = int(n_processes or case.vof.n_processes)
    jobs = (2 if beside.cores() > vof_processes else 1) if jobs is None else jobs
    beside.check_jobs(jobs)
    outside = [m for m in methods if m == "vof" and support(case, m)[0]]
    inside = [m for m in methods if m not in outside]
    if jobs < 2 or not outside or not inside:
        return {m: _one_method(case, m, out, n_processes) for m in methods}
    done, rest = beside.run_beside(
        [lambda stop, m=m: _one_method(case, m, out, n_processes, stop=stop) for m in outside],
        lambda: [_one_method(case, m, out, n_processes) for m in inside])
    notes = dict(zip(outside, done)) | dict(zip(inside, rest))
    ran = {m for m in methods if notes[m].startswith(("ran", "resumed"))}
    for group, others in ((outside, inside), (inside, outside)):
        others = [m for m in others if m in ran]
        for m in group:
            if m in ran and others:
                notes[m] += "; run beside " + ", ".join(others)
    return {m: notes[m] for m in methods}


def _one_method(case, method: str, out: Path, n_processes, stop=None) -> str:
    ok, why = support(case, method)
    if not ok:
        print(f"{method}: {why}")
        return why
    print(f"{method}: {why} -> {out / method}" + (" (beside the other methods)" if stop is not None else ""),
          flush=True)
    try:
        done, seconds = run_method(case, method, out / method, n_processes, stop=stop)
    except SloshError as exc:
        print(f"{method}: failed: {exc}", file=sys.stderr)
        return f"failed: {exc}"
    except Exception as exc:  # noqa: BLE001  (a method's bug must not cost the other methods)
        log.exception("%s run crashed", method)
        print(f"{method}: crashed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return f"crashed: {type(exc).__name__}: {exc}"
    text = f"{done}" + (f" in {seconds:.1f} s" if seconds else "") + f" ({why})"
    print(f"{method}: {text}")
    return text if math.isfinite(seconds) else done
