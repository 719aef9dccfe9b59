"""The first-order-consistent pressure equation (mps.consistent) on states whose answer
is known exactly: a linear pressure field, and the tank at rest."""
import math

import numpy as np
import pytest

from mps.particles import FLUID
from mps.step import MpsSolver
from slosh.case import load_case

RHO, G = 1000.0, 9.81


def _first_step(scheme, overrides=()):
    case = load_case("hydrostatic", ["mps.spacing=0.01", f"mps.scheme={scheme}", *overrides])
    solver = MpsSolver(case)
    solver.step()
    return case, solver


@pytest.mark.parametrize("overrides", [[], ["tank.dimension=3", "tank.width=0.1"]], ids=["2d", "3d"])
def test_tank_at_rest_is_a_fixed_point(overrides):
    """One step from the lattice at rest: the pressure is rho g (top - y) at every fluid
    particle (top: the surface row's centres, where P = 0) and the fluid does not move,
    to round-off.  Tolerances: 1e-9 of rho g h and of sqrt(g h) dt-scaled velocities are
    round-off of a solve whose entries span 1e0-1e7 (measured 2e-16 sqrt(g h))."""
    case, solver = _first_step("consistent", overrides)
    nf = solver.n_fluid
    # the line at each particle's initial height (ids: its index in the layout); the step
    # moved the fluid by g dt^2 = 1e-4 l0, and the shifting moves the top corners in 3D
    # (not surface particles there by the count test) by up to 0.014 l0 after the solve
    y = solver.layout.positions[solver.ids[:nf], 1]
    top = solver.layout.positions[solver.kind == FLUID][:, 1].max()
    line = RHO * G * (top - y)
    scale = RHO * G * case.depth
    assert np.abs(solver.pressure[:nf] - line).max() < 1e-9 * scale
    speed = np.linalg.norm(solver.velocity[:nf], axis=1).max()
    assert speed < 1e-9 * math.sqrt(G * case.depth), f"max speed {speed:.3g} m/s after one step at rest"


def test_standard_equation_is_not_at_rest_after_one_step():
    """The contrast that makes the test above a test: the stabilised scheme's standard
    equation throws the surface row up (measured 1.04 g at 5 mm, the Laplacian of the
    truncated kernel under the surface): its first step leaves the fluid moving."""
    case, solver = _first_step("stabilised")
    speed = np.linalg.norm(solver.velocity[:solver.n_fluid], axis=1).max()
    assert speed > 1e-3 * math.sqrt(G * case.depth)


@pytest.mark.parametrize("name", ["hydrostatic", "free-sloshing"])
def test_laplacian_is_exact_for_linear_fields(name):
    """``<lap P>`` of P = 3 + 2000 x - 5000 y (Pa, x and y in m) is zero at every fluid
    particle, the surface rows of a flat and of a tilted surface and the corners
    included, to round-off (1e-9 of the largest entry times the field); the standard
    model's sum of ``w (P_j - P_i)`` alone is not (the check can fail)."""
    from mps.consistent import ConsistentEquation  # noqa: PLC0415
    case = load_case(name, ["mps.spacing=0.01", "mps.scheme=consistent"])
    solver = MpsSolver(case)
    pairs, small, _ = solver._pairs(0.0)
    equation = ConsistentEquation(solver)
    rows = equation._laplacian_rows(pairs, small, np.ones(solver.size, dtype=bool))
    x, y = solver.position[:, 0], solver.position[:, 1]
    field = 3.0 + 2000.0 * x - 5000.0 * y
    scale = abs(rows).max() * np.abs(field).max()
    # rows whose kernel is so one-sided that they keep the standard model: the surface
    # row's alone (Dirichlet rows in the solve), a fifth of the rows of the lattice or fewer
    fallback = equation.kept_standard
    surface = solver._detect(small)[2][:solver.n_fluid]
    assert (fallback <= surface).all() and fallback.sum() <= 0.2 * solver.n_fluid
    assert np.abs(rows @ field)[~fallback].max() < 1e-9 * scale
    standard = equation._laplacian_rows(pairs, small, np.ones(solver.size, dtype=bool), first_moment=False)
    assert np.abs(standard @ field).max() > 1e-3 * scale


def test_moving_tank_runs():
    """The rigid particles' acceleration enters the extrapolation and the walls'
    velocity in the divergence: 30 steps of the surge case without failing."""
    case = load_case("thesis-surge-2d", ["mps.scheme=consistent", "mps.spacing=0.015"])
    solver = MpsSolver(case)
    for _ in range(30):
        stats = solver.step()
    assert stats.unknowns > 0 and np.isfinite(solver.pressure).all() and solver.pressure.max() > 0


def test_iterative_and_direct_solves_agree():
    """amg-bicgstab (the scheme's) and direct give the same pressures to solver
    tolerance (relative 1e-6 of the largest) over 5 steps of the coarse dam break."""
    runs = []
    for name in ("direct", "amg-bicgstab"):
        case = load_case("dambreak-martin-moyce", ["mps.spacing=0.0057", "mps.scheme=consistent",
                                                   f"mps.pressure_solver={name}"])
        solver = MpsSolver(case)
        for _ in range(5):
            solver.step()
        runs.append(solver.pressure)
    np.testing.assert_allclose(runs[1], runs[0], atol=1e-6 * runs[0].max())


def test_no_row_falls_back_on_the_still_tank():
    """The guard that gives one-sided rows the standard model (MIN_DIAGONAL_SHARE) leaves
    the still tank's rows alone: its exactness above is the consistent model's."""
    case, solver = _first_step("consistent")
    assert solver.pressure_equation.kept_standard.sum() == 0


def test_survives_the_first_lateral_impact_run_up():
    """spheric10-lateral-water at 10 mm through the run-up on the right wall at 1.7-1.8 s.

    With fluid collisions at 0.5 l0 (the other schemes') the scheme diverged here
    (2026-12-22: step 1966, t = 1.757 s, a particle at 71 m/s): an interior particle
    fell onto a neighbour the surface test called free surface, P = 0, and the plain
    gradient drew it on; at the scheme's 0.7 l0 the pair is stopped.  Two seconds
    of the roll must run without a numerical failure, and no particle faster than
    free fall from the tank's height plus the walls' speed (3.4 m/s): measured 2.30
    m/s at 2.0 s, against 20 m/s and more in the diverging run before it failed."""
    case = load_case("spheric10-lateral-water", ["mps.scheme=consistent", "mps.spacing=0.01", "run.duration=2.0"])
    assert case.mps.collision_distance == 0.7
    solver = MpsSolver(case)
    fastest, wall = 0.0, 0.0
    while solver.t < 2.0:
        solver.step()
        fastest = max(fastest, float(np.linalg.norm(solver.velocity[:solver.n_fluid], axis=1).max()))
        wall = max(wall, solver.wall_speed)
    bound = math.sqrt(2 * case.liquid.gravity * case.tank.height) + wall
    assert fastest < bound, f"fastest particle {fastest:.2f} m/s in 2 s, above {bound:.2f} m/s"


def test_expanded_liquid_is_compressed_back_where_the_kernel_is_whole():
    """The density term of item 4 on a state whose answer is known: the still tank's
    lattice stretched upwards by 8 % from the bottom (the mean n*/n0 inside 0.91; the
    walls stay).  Deep particles get a source that pulls them
    together (the term acts both ways where no free-surface particle is within the
    small radius), with the coefficient gamma + (|n*/n0 - 1| - 0.05); rows by the
    surface keep compression only and get no density source.  Without the change the
    deep rows had no density source either (n* was clamped at n0)."""
    case = load_case("hydrostatic", ["mps.spacing=0.01", "mps.scheme=consistent"])
    solver = MpsSolver(case)
    nf = solver.n_fluid
    solver.position[:nf, 1] *= 1.08
    pairs, small, _ = solver._pairs(solver.t)
    n_star, _, surface = solver._detect(small)
    deep = ~solver.near_surface[:nf]
    assert deep.sum() > 0.3 * nf and solver.interior_density < 0.95
    relative, gamma = solver.pressure_equation._density_term(n_star)
    error = 1 - n_star[:nf] / solver.ref.n0
    expanded = deep & (error > 0.06)
    assert expanded.any()
    np.testing.assert_allclose(gamma[:nf][expanded], case.mps.gamma + error[expanded] - 0.05, rtol=1e-12)
    np.testing.assert_array_equal(relative[:nf][deep], n_star[:nf][deep])
    near = solver.near_surface[:nf]
    assert np.all(relative[:nf][near] >= solver.ref.n0) and np.all(gamma[:nf][near] == case.mps.gamma)
