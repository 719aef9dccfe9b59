"""The fields, physical properties and solver controls of the generated case.

Each function returns the entries of one OpenFOAM file as a Python dict for
:func:`comparisons.openfoam.foamdict.write_dict`; its docstring says what the file
does.  Only numbers computed from the validated case and the generator's own
words reach these files.
"""
from __future__ import annotations

from slosh.motion import TankMotion

from .foamdict import Raw, number
from .sampling import FORCES, GAUGES, PRESSURE

WALLS = '"(walls|baffle.*)"'        # the tank walls and the two sides of every zero-thickness baffle


def _boundary(dimension: int, wall: dict) -> dict:
    out = {WALLS: wall}
    if dimension == 2:
        out["frontAndBack"] = {"type": "empty"}
    return out


def field_U(case) -> dict:
    """``0/U``: fluid at rest; the walls move with the mesh (``movingWallVelocity``
    gives the no-slip wall the velocity of the moving faces)."""
    return {"dimensions": Raw("[0 1 -1 0 0 0 0]"), "internalField": Raw("uniform (0 0 0)"),
            "boundaryField": _boundary(case.dimension, {"type": "movingWallVelocity", "value": Raw("uniform (0 0 0)")})}


def field_p_rgh(case) -> dict:
    """``0/p_rgh``: pressure minus ``rho g.h``; ``fixedFluxPressure`` at walls sets the
    normal gradient that makes the wall flux equal the wall's own motion."""
    return {"dimensions": Raw("[1 -1 -2 0 0 0 0]"), "internalField": Raw("uniform 0"),
            "boundaryField": _boundary(case.dimension, {"type": "fixedFluxPressure", "value": Raw("uniform 0")})}


def field_alpha(case, internal: Raw | None = None) -> dict:
    """``0/alpha.water``: the water volume fraction, 0 everywhere until ``setFields``
    (or the generator, for curved initial surfaces) fills the liquid; zero gradient at
    the walls (a 90-degree contact angle)."""
    return {"dimensions": Raw("[0 0 0 0 0 0 0]"), "internalField": internal or Raw("uniform 0"),
            "boundaryField": _boundary(case.dimension, {"type": "zeroGradient"})}


def gravity(case) -> dict:
    """``constant/g``: gravity along -y of the tank frame (the inertial vertical: the
    mesh moves, gravity does not)."""
    return {"dimensions": Raw("[0 1 -2 0 0 0 0]"), "value": (0.0, -case.liquid.gravity, 0.0)}


def transport_properties(case) -> dict:
    """``constant/transportProperties``: two Newtonian phases, water from
    ``[liquid]`` and air from ``[vof]``, surface tension ``vof.surface_tension``."""
    return {"phases": Raw("(water air)"),
            "water": {"transportModel": "Newtonian", "nu": case.liquid.viscosity, "rho": case.liquid.density},
            "air": {"transportModel": "Newtonian", "nu": case.vof.air_viscosity, "rho": case.vof.air_density},
            "sigma": case.vof.surface_tension}


def turbulence_properties() -> dict:
    """``constant/turbulenceProperties``: laminar flow (as the MPS solver)."""
    return {"simulationType": "laminar"}


def set_fields_dict(case) -> dict:
    """``system/setFieldsDict``: ``alpha.water = 1`` in the cells whose centres lie
    in the liquid box (the still-water layer or the dam-break column); the box edges
    lie on cell faces, so the fill is exact."""
    big = 10.0 * max(case.tank.length, case.tank.height, case.tank.width)
    if case.liquid.column is not None:
        top = (case.liquid.column.width, case.liquid.column.height, big)
    else:
        top = (big, case.depth, big)
    box = f"({number(-big)} {number(-big)} {number(-big)}) ({' '.join(number(v) for v in top)})"
    region = "boxToCell\n    {\n        box " + box + ";\n        fieldValues (volScalarFieldValue alpha.water 1);\n    }"
    return {"defaultFieldValues": Raw("(volScalarFieldValue alpha.water 0)"), "regions": Raw(f"(\n    {region}\n)")}


def fv_schemes() -> dict:
    """``system/fvSchemes``: Euler in time, second-order TVD convection (van Leer)
    for momentum and volume fraction, linear interface compression, corrected
    Laplacians (the mesh is orthogonal, so corrections vanish)."""
    return {
        "ddtSchemes": {"default": "Euler"},
        "gradSchemes": {"default": Raw("Gauss linear")},
        "divSchemes": {"div(rhoPhi,U)": Raw("Gauss vanLeerV"), "div(phi,alpha)": Raw("Gauss vanLeer"),
                       "div(phirb,alpha)": Raw("Gauss linear"),
                       "div(((rho*nuEff)*dev2(T(grad(U)))))": Raw("Gauss linear")},
        "laplacianSchemes": {"default": Raw("Gauss linear corrected")},
        "interpolationSchemes": {"default": "linear"},
        "snGradSchemes": {"default": "corrected"},
    }


def fv_solution(case, p_ref_point) -> dict:
    """``system/fvSolution``: MULES for the volume fraction (``c_alpha`` compression,
    sub-cycles from ``[vof]``), GAMG/PCG for the pressure, PIMPLE with the pressure
    level fixed to 0 at ``pRefPoint`` (a gas cell centre under the roof, never on a
    processor boundary) because a closed tank has no pressure boundary."""
    v = case.vof
    gamg = {"solver": "GAMG", "smoother": "DIC", "tolerance": 1e-8, "relTol": 0.01}
    return {
        "solvers": {
            '"alpha.water.*"': {"nAlphaCorr": 2, "nAlphaSubCycles": v.n_alpha_subcycles, "cAlpha": v.c_alpha,
                                "MULESCorr": True, "nLimiterIter": 3, "solver": "smoothSolver",
                                "smoother": "symGaussSeidel", "tolerance": 1e-8, "relTol": 0},
            '"pcorr.*"': {"solver": "PCG", "preconditioner": "DIC", "tolerance": 1e-6, "relTol": 0},
            "p_rgh": gamg,
            "p_rghFinal": {**gamg, "relTol": 0},
            '"U.*"': {"solver": "smoothSolver", "smoother": "symGaussSeidel", "tolerance": 1e-7, "relTol": 0},
        },
        "PIMPLE": {"momentumPredictor": v.momentum_predictor, "nOuterCorrectors": v.n_outer_correctors,
                   "nCorrectors": v.n_correctors, "nNonOrthogonalCorrectors": 0, "correctPhi": False,
                   "moveMeshOuterCorrectors": False, "pRefPoint": tuple(p_ref_point), "pRefValue": 0.0},
        "relaxationFactors": {"equations": {'".*"': 1}},
    }


def decompose_par_dict(case, n: int) -> dict:
    """``system/decomposeParDict``: ``n`` slabs along the tank length (``simple``)."""
    return {"numberOfSubdomains": n, "method": "simple",
            "coeffs": {"n": (n, 1, 1)}, "simpleCoeffs": {"n": (n, 1, 1), "delta": 0.001}}


def _every(interval: float) -> dict:
    if interval > 0:
        return {"writeControl": "adjustableRunTime", "writeInterval": interval}
    return {"writeControl": "timeStep", "writeInterval": 1}


def forces_origin(case) -> tuple[float, float, float]:
    """``CofR`` of the ``forces`` function object: where the motion's pivot is at t = 0
    in OpenFOAM's coordinates (the tank-frame pivot plus the translation ``d(0)``, which
    is nonzero only for a phased or tabulated translation; in 2D at mid-thickness of the
    one-cell mesh).  A fixed point: the runner moves the moment to the pivot's position
    at each sampled time."""
    _, d, _, _ = TankMotion(case).frame(0.0)
    p = [float(a) + float(b) for a, b in zip(case.pivot, d)]
    if case.dimension == 2:
        p.append(0.5 * case.vof.empty_thickness)
    return tuple(p)


def control_dict(case, plan, start_from: str = "startTime") -> dict:
    """``system/controlDict``: interFoam from 0 to ``run.duration`` with an adaptive
    step (``maxCo``, ``maxAlphaCo``, ``maxDeltaT``), fields written every
    ``run.checkpoint_interval`` (the restart points for ``--resume``), and three
    function objects: ``pressure`` (``p`` and ``alpha.water`` at the probe cells and
    the gas-reference cells), ``gauges`` (``alpha.water`` in every cell of each gauge
    line) -- all moving with the tank --, ``forces`` (pressure ``p`` and the viscous
    stress of the mixture, density ``rho``, integrated over every wall patch: the tank
    walls and both sides of every zero-thickness baffle, not ``frontAndBack``; moment
    about :func:`forces_origin`), all three at ``run.probe_interval`` (0: every step),
    and ``freeSurface`` (the ``alpha.water = 0.5`` iso-surface, VTK, at
    ``run.frame_interval``)."""
    run, v = case.run, case.vof
    duration = run.duration
    write_every = run.checkpoint_interval if 0 < run.checkpoint_interval < duration else duration
    sample = _every(run.probe_interval)
    functions = {
        PRESSURE: {"type": "probes", "libs": Raw('("libsampling.so")'), **sample, "fixedLocations": False,
                   "fields": Raw("(p alpha.water)"), "probeLocations": list(plan.pressure_points)},
    }
    if plan.gauge_names:
        functions[GAUGES] = {"type": "probes", "libs": Raw('("libsampling.so")'), **sample, "fixedLocations": False,
                             "fields": Raw("(alpha.water)"), "probeLocations": plan.gauge_point_list}
    # forces writes its rows when it executes (v1912: forces::execute), so it executes on
    # the probes' schedule too
    run_at = {"executeControl": sample["writeControl"], "executeInterval": sample["writeInterval"]}
    functions[FORCES] = {"type": "forces", "libs": Raw('("libforces.so")'), **sample, **run_at,
                         "patches": Raw(f"({WALLS})"), "rho": "rho", "p": "p", "U": "U",
                         "CofR": forces_origin(case), "log": False}
    if v.write_surface and run.frame_interval > 0:
        functions["freeSurface"] = {
            "type": "surfaces", "libs": Raw('("libsampling.so")'), "writeControl": "adjustableRunTime",
            "writeInterval": run.frame_interval, "surfaceFormat": "vtk", "fields": Raw("(alpha.water)"),
            "interpolationScheme": "cellPoint",
            "surfaces": {"alpha05": {"type": "isoSurface", "isoField": "alpha.water", "isoValue": 0.5,
                                     "interpolate": True}}}
    return {
        "application": "interFoam", "startFrom": start_from, "startTime": 0, "stopAt": "endTime",
        "endTime": duration, "deltaT": min(v.max_dt, 1e-4), "writeControl": "adjustableRunTime",
        "writeInterval": write_every, "purgeWrite": 0, "writeFormat": "ascii", "writePrecision": 10,
        "writeCompression": False, "timeFormat": "general", "timePrecision": 10, "runTimeModifiable": False,
        "adjustTimeStep": True, "maxCo": v.max_co, "maxAlphaCo": v.max_alpha_co, "maxDeltaT": v.max_dt,
        "functions": functions,
    }
