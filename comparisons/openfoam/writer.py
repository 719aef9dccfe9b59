"""Writing the OpenFOAM case directory for a slosh case (no OpenFOAM needed).

:func:`write_case` lays out ``system/``, ``constant/`` and the motion table;
:func:`write_initial_fields` writes ``0/`` once the mesh exists.  The fill goes
through ``setFields`` for flat surfaces and dam-break columns (exact: the liquid
box lies on cell faces); curved or tilted initial surfaces are written by
:func:`initial_alpha` as cell volume fractions from the cell centres, because
``setFields`` can only fill whole cells inside simple shapes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slosh.results import atomic_write_bytes

from . import dictionaries as d
from .foamdict import scalar_list, write_dict
from .mesh import TankMesh, block_mesh_dict, plan_mesh, thin_baffle_dicts
from .motion import TABLE_FILE, dynamic_mesh_dict, motion_table, representation
from .sampling import SamplePlan, force_scale, plan_sampling


@dataclass
class Layout:
    """The generated case: where it is and what it contains."""

    case: object
    foam_dir: Path
    mesh: TankMesh
    plan: SamplePlan
    motion: str
    p_ref_point: tuple[float, float, float]

    @property
    def has_thin_baffles(self) -> bool:
        return bool(self.mesh.baffles.thin)

    @property
    def uses_set_fields(self) -> bool:
        return self.case.initial.surface == "flat" or self.case.liquid.column is not None

    def describe(self) -> dict:
        return {"motion_representation": self.motion, "planned_cells": self.mesh.n_cells,
                "cell_size": {"min": float(min(a.sizes().min() for a in self._axes())),
                              "max": float(max(a.sizes().max() for a in self._axes()))},
                "empty_thickness": self.case.vof.empty_thickness if self.case.dimension == 2 else None,
                "baffles": {"solid": len(self.mesh.baffles.solid), "zero_thickness": len(self.mesh.baffles.thin)},
                "obstacles": len(self.mesh.obstacles),
                "pressure_reference_point": self.p_ref_point, "sampling": self.plan.describe(),
                "forces": {"patches": d.WALLS.strip('"'), "CofR": d.forces_origin(self.case),
                           "scale": force_scale(self.case)},
                "free_surface_frames": ("openfoam/postProcessing/freeSurface/<t>/alpha05.vtp"
                                        if self.case.vof.write_surface and self.case.run.frame_interval > 0 else None)}

    def _axes(self):
        return (self.mesh.x, self.mesh.y) if self.case.dimension == 2 else (self.mesh.x, self.mesh.y, self.mesh.z)


def prepare(case, foam_dir: Path) -> Layout:
    mesh = plan_mesh(case)
    plan = plan_sampling(case, mesh)
    return Layout(case, Path(foam_dir), mesh, plan, representation(case), plan.gas_points[len(plan.gas_points) // 2])


def write_case(case, foam_dir: Path, n_processes: int = 1, start_from: str = "startTime") -> Layout:
    """Write every dictionary of the case except ``0/`` (which needs the mesh)."""
    layout = prepare(case, foam_dir)
    sysd, const = layout.foam_dir / "system", layout.foam_dir / "constant"
    write_dict(sysd / "blockMeshDict", block_mesh_dict(layout.mesh))
    baffle_dicts = thin_baffle_dicts(layout.mesh)
    if baffle_dicts:
        write_dict(sysd / "topoSetDict", baffle_dicts[0])
        write_dict(sysd / "createBafflesDict", baffle_dicts[1])
    write_control(layout, start_from)
    write_dict(sysd / "fvSchemes", d.fv_schemes())
    write_dict(sysd / "fvSolution", d.fv_solution(case, layout.p_ref_point))
    if layout.uses_set_fields:
        write_dict(sysd / "setFieldsDict", d.set_fields_dict(case))
    if n_processes > 1:
        write_dict(sysd / "decomposeParDict", d.decompose_par_dict(case, n_processes))
    write_dict(const / "g", d.gravity(case), cls="uniformDimensionedVectorField", location="constant")
    write_dict(const / "transportProperties", d.transport_properties(case), location="constant")
    write_dict(const / "turbulenceProperties", d.turbulence_properties(), location="constant")
    write_dict(const / "dynamicMeshDict", dynamic_mesh_dict(case, layout.mesh), location="constant")
    if layout.motion == "table":
        t_end = case.run.duration * 1.05 + 0.5      # the table must outlast the last (adjusted) step
        atomic_write_bytes(const / TABLE_FILE, motion_table(case, t_end).encode())
    (layout.foam_dir / "0").mkdir(parents=True, exist_ok=True)
    return layout


def write_control(layout: Layout, start_from: str = "startTime") -> None:
    write_dict(layout.foam_dir / "system" / "controlDict", d.control_dict(layout.case, layout.plan, start_from),
               location="system")


def write_initial_fields(layout: Layout, alpha_internal=None) -> None:
    """``0/U``, ``0/p_rgh`` and ``0/alpha.water`` (empty of water, or the given values)."""
    zero = layout.foam_dir / "0"
    case = layout.case
    write_dict(zero / "U", d.field_U(case), cls="volVectorField", location="0")
    write_dict(zero / "p_rgh", d.field_p_rgh(case), cls="volScalarField", location="0")
    internal = scalar_list(alpha_internal) if alpha_internal is not None else None
    write_dict(zero / "alpha.water", d.field_alpha(case, internal), cls="volScalarField", location="0")


def surface_elevation(case, x: np.ndarray) -> np.ndarray:
    """Initial free surface ``y = eta(x)`` (tank frame): depth plus the ``[initial]`` shape."""
    amp, length = case.initial.amplitude, case.tank.length
    if case.initial.surface == "cosine":
        return case.depth + amp * np.cos(math.pi * x / length)
    if case.initial.surface == "tilt":
        return case.depth + amp * (1 - 2 * x / length)
    return np.full_like(x, case.depth)


def initial_alpha(case, mesh: TankMesh, centres: np.ndarray) -> np.ndarray:
    """Volume fraction of water in each cell (``centres``: ``(n, 3)``) under ``eta(x)``:
    the filled fraction of the cell height below the surface averaged over the cell
    width (Simpson's rule over the cell's x-extent)."""
    xc, yc = centres[:, 0], centres[:, 1]
    ix = np.clip(np.searchsorted(mesh.x.nodes, xc) - 1, 0, len(mesh.x.nodes) - 2)
    iy = np.clip(np.searchsorted(mesh.y.nodes, yc) - 1, 0, len(mesh.y.nodes) - 2)
    x0, x1 = mesh.x.nodes[ix], mesh.x.nodes[ix + 1]
    y0, y1 = mesh.y.nodes[iy], mesh.y.nodes[iy + 1]
    alpha = np.zeros(len(xc))
    for w, xs in ((1 / 6, x0), (4 / 6, 0.5 * (x0 + x1)), (1 / 6, x1)):
        alpha += w * np.clip((surface_elevation(case, xs) - y0) / (y1 - y0), 0.0, 1.0)
    return alpha
