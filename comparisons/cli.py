"""``slosh compare RUN_DIR... [--reference RUN_DIR|experiment:ID] [--json]``.

Scores stored runs of one case (any method) and prints a table: per probe the
impact-peak statistics and their relative errors, per gauge the period, the
normalised RMS error and the phase lag, per method the wall time and resolution.
``--json`` prints the same as one JSON object (see :mod:`comparisons.compare`).
Without ``--reference`` the case's experiment is used, then linear theory for small
amplitudes, then the finest VOF run among the given runs.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from reference import experiments
from slosh.errors import SloshError
from slosh.results import load_run

from . import compare, tables


def add_arguments(parser) -> None:
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run directories (each with run.json)")
    parser.add_argument("--reference", default=None, metavar="RUN_DIR|experiment:ID",
                        help="score against this run or data set (ids: " + ", ".join(experiments.list_experiments()) + ")")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument("--smoothing-ms", type=float, default=compare.SMOOTHING_MS,
                        help="moving average applied to simulated pressures before peak picking (ms)")


def load_runs(paths) -> list:
    runs = []
    for path in paths:
        try:
            runs.append(load_run(path))
        except (FileNotFoundError, ValueError) as exc:
            raise SloshError(f"{path}: cannot read the run ({exc})") from exc
    return runs


def references_for(spec: str | None, runs) -> list[compare.Reference]:
    """The references named by ``--reference`` (or the default order)."""
    if spec is None:
        case_ref = compare.case_dict(runs[0]).get("reference")
        try:
            exp = experiments.resolve(case_ref)
        except KeyError as exc:
            raise SloshError(f"the case names reference {case_ref!r}: {exc}") from exc
        return compare.default_references(runs, exp)
    if spec.startswith("experiment:"):
        try:
            exp = experiments.resolve(spec)
        except KeyError as exc:
            raise SloshError(str(exc)) from exc
        return [compare.Reference(spec, experiment=exp, detail=exp.citation)]
    run = load_runs([spec])[0]
    return [compare.Reference(run.label, run=run, detail=f"run {Path(spec)}")]


def main(args) -> int:
    runs = load_runs(args.runs)
    refs = references_for(args.reference, runs)
    scores = compare.score(runs, refs, smoothing_ms=args.smoothing_ms)
    if args.json:
        print(json.dumps(compare.to_jsonable(scores), indent=2, allow_nan=False))
        return 0
    print(f"case {scores['case']}")
    for ref in scores["references"]:
        print(f"reference: {ref['label']} ({ref['kind']}: {ref['detail']})")
    if not refs:
        print("reference: none (no experiment, no small-amplitude linear run, no VOF run): statistics only")
    for warning in scores["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    for run in runs:
        if not run.complete:
            print(f"warning: {run.path} is not complete (status {run.manifest.get('status')!r})", file=sys.stderr)
    for table in tables.score_tables(scores):
        print()
        print(tables.to_text(table))
    return 0
