"""The ``slosh`` command.  Only this module prints; the library logs.

Subcommands live in the package that owns them and are found through
:data:`COMMANDS` (``module`` exposing ``add_arguments(parser)`` and ``main(args)``);
methods of ``slosh run`` through :data:`METHODS` (``run_case(case, out, resume,
progress, **options)``).
"""
from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

# Pin BLAS/OpenMP to one thread before NumPy loads: measured faster for the
# sparse solves of the pressure equation on this 2-core machine (see README).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from .errors import SloshError  # noqa: E402

log = logging.getLogger("slosh")

METHODS = {
    "mps": "mps.runner:run_case",
    "linear": "reference.linear:run_case",
    "vof": "comparisons.openfoam.runner:run_case",
}

COMMANDS = {
    "run": ("slosh.cli", "run one method on a case and write its results"),
    "cases": ("slosh.cli", "list the shipped cases"),
    "modes": ("reference.cli", "natural sloshing modes of a case (potential flow)"),
    "compare": ("comparisons.cli", "score stored runs against each other or an experiment"),
    "verify": ("comparisons.verify", "run every method on a case, score them and write a report"),
    "sweep": ("comparisons.sweep", "parameter sweeps over case keys"),
    "bench": ("comparisons.bench", "speed (and speed against error) benchmarks"),
}


def load_method(name: str):
    module, func = METHODS[name].split(":")
    return getattr(importlib.import_module(module), func)


# ------------------------------------------------------------------ slosh run
def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("case", help="case name (see `slosh cases`) or path to a TOML file")
    parser.add_argument("--out", default=None, help="run directory (default: runs/<case>-<method>)")
    parser.add_argument("--method", default="mps", choices=sorted(METHODS))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a case key, e.g. --set mps.spacing=0.01 (repeatable)")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    parser.add_argument("--np", type=int, default=None, help="processes (VOF only)")


def run_main(args) -> int:
    from .case import load_case  # noqa: PLC0415
    from .progress import make_progress  # noqa: PLC0415
    case = load_case(args.case, args.set)
    out = args.out or os.path.join("runs", f"{case.name}-{args.method}")
    run_case = load_method(args.method)
    options = {"n_processes": args.np} if args.np else {}
    manifest = run_case(case, out, resume=args.resume, progress=make_progress(case.run.duration), **options)
    print(f"{args.method} run of {case.name} complete in {manifest.get('wall_time_s', float('nan')):.1f} s: {out}")
    return 0


def cases_main(args) -> int:
    from .case import list_cases, load_case  # noqa: PLC0415
    for name in list_cases():
        case = load_case(name)
        print(f"{name:28s} {case.dimension}D  {case.motion.kind:8s} {case.description[:70]}")
    return 0


# ------------------------------------------------------------------ entry point
def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The full parser; with ``command``, only that subcommand's module is imported
    (the others get a bare entry), so that a quick command starts quickly."""
    parser = argparse.ArgumentParser(prog="slosh", description="Verification suite for liquid-sloshing simulations")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module, help_text) in COMMANDS.items():
        if name == "run":
            add_run_arguments(sub.add_parser(name, help=help_text))
            continue
        if name == "cases" or (command is not None and name != command):
            sub.add_parser(name, help=help_text)
            continue
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            log.debug("command %s unavailable: %s", name, exc)
            continue
        p = sub.add_parser(name, help=help_text)
        mod.add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
    parser = build_parser(words[0] if words and words[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose + 1, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "run":
            return run_main(args)
        if args.command == "cases":
            return cases_main(args)
        module = importlib.import_module(COMMANDS[args.command][0])
        return module.main(args) or 0
    except SloshError as exc:
        print(f"slosh {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; finished work is kept (use --resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
