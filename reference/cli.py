"""``slosh modes CASE [--n 5] [--json] [--set KEY=VALUE ...]``: natural sloshing modes.

Prints, for the first ``n`` modes of the case's liquid (potential flow, P2 finite
elements, :mod:`reference.modes`): omega, period, symmetry about the tank centre,
whether the case's motion excites the mode, and the closed-form value of Faltinsen
(1978) with the relative difference where the section is a plain rectangle.
``--json`` prints the same as one JSON object.  Only this module prints.
"""
from __future__ import annotations

import json
import math
import time


def add_arguments(parser) -> None:
    parser.add_argument("case", help="case name (see `slosh cases`) or path to a TOML file")
    parser.add_argument("--n", type=int, default=5, help="number of modes (default 5)")
    parser.add_argument("--json", action="store_true", help="print a JSON object instead of a table")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a case key, e.g. --set liquid.fill_ratio=0.5 (repeatable)")


def main(args) -> int:
    from slosh.case import load_case  # noqa: PLC0415
    from slosh.errors import CaseError  # noqa: PLC0415

    from .modes import case_modes  # noqa: PLC0415
    start = time.perf_counter()
    if args.n < 1:
        raise CaseError("--n", args.n, "the number of modes must be >= 1")
    case = load_case(args.case, args.set)
    result = case_modes(case, n=args.n)
    elapsed = time.perf_counter() - start
    if args.json:
        print(json.dumps({"case": case.name, "modes": [m.summary() for m in result.modes],
                          "mesh": result.mesh, "elapsed_s": elapsed}, indent=2))
        return 0
    mesh = result.mesh
    print(f"{case.name}: {case.dimension}D, L = {case.tank.length:g} m, depth = {case.depth:g} m, "
          f"motion {case.motion.kind}; {mesh['element']}, {mesh['n_dofs']} unknowns, {elapsed:.2f} s")
    header = f"{'mode':>4} {'omega (rad/s)':>14} {'T (s)':>10} {'symmetry':>14} {'excited':>8} " \
             f"{'closed form':>12} {'rel. diff':>10}"
    print(header)
    print("-" * len(header))
    for m in result.modes:
        sym = m.symmetry if m.symmetry_across is None else f"{m.symmetry[:4]}/{m.symmetry_across[:4]}"
        if m.closed_form_omega:
            cf, rel = f"{m.closed_form_omega:12.6f}", f"{m.omega / m.closed_form_omega - 1:10.2e}"
        else:
            cf, rel = f"{'-':>12}", f"{'-':>10}"
        period = f"{m.period:10.5f}" if math.isfinite(m.period) else f"{'inf':>10}"
        print(f"{m.n:4d} {m.omega:14.6f} {period} {sym:>14} {('yes' if m.excited else 'no'):>8} {cf} {rel}")
    if case.dimension == 3:
        print("symmetry in 3D: along the length / across the width (anti = antisymmetric, symm = symmetric)")
    return 0
