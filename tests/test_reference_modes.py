"""Natural modes of the potential-flow reference (reference.modes) and `slosh modes`."""
import json
import math

import numpy as np
import pytest

from reference.modes import case_modes, closed_form_omegas, first_period, natural_modes
from slosh.case import Baffle, Chamfer, Tank, load_case
from slosh.errors import CaseError

G = 9.81
SPHERIC = Tank(length=0.9, height=0.508, width=0.062)


@pytest.mark.parametrize("fill", [0.2, 0.5, 0.8])
def test_rectangle_default_p2_mesh_matches_closed_form(fill):
    """FE against Faltinsen (1978) for the first three modes at three fills."""
    depth = fill * SPHERIC.height
    ms = natural_modes(SPHERIC, depth, G, n=3)
    exact = [w for w, _ in closed_form_omegas(SPHERIC.length, depth, G, 3)]
    for mode, w in zip(ms.modes, exact):
        assert mode.closed_form_omega == pytest.approx(w, rel=1e-14)
        # 1e-6: the bound for P2 on the default mesh (measured <= 3.2e-7, mode 3)
        assert abs(mode.omega / w - 1) < 1e-6
    assert [m.symmetry for m in ms.modes] == ["antisymmetric", "symmetric", "antisymmetric"]
    assert ms.mesh["rectangular"] and ms.mesh["element"] == "P2 triangles"


@pytest.mark.parametrize("order, expected", [(1, 2.0), (2, 4.0)])
def test_convergence_rate(order, expected):
    """Eigenvalue error ~ h^(2p) on a smooth problem: slope of log(error) against log(h)."""
    tank = Tank(length=1.0, height=1.0)
    res = np.array([16, 32, 64])   # h = L / res; h <= depth / 8 so every mesh is a uniform refinement
    errors = []
    for r in res:
        ms = natural_modes(tank, 0.5, G, n=3, order=order, resolution=int(r))
        errors.append([m.omega / m.closed_form_omega - 1 for m in ms.modes])
    errors = np.array(errors)
    assert np.all(errors > 0)  # conforming elements bound the eigenvalues from above
    for j in range(3):
        slope = np.polyfit(np.log(1.0 / res), np.log(errors[:, j]), 1)[0]
        # measured 1.99, 2.00, 1.99 (P1) and 3.98, 3.96, 3.94 (P2); +-0.15 leaves room for
        # pre-asymptotic bending of mode 3 but still fails for a rate one order off
        assert abs(slope - expected) < 0.15, (j, slope)


def test_wedge_is_exact():
    """A 45-degree V tank (both bottom chamfers meet at the centre) has the exact
    antisymmetric mode phi = (x - L/2) y with omega^2 = g / h (Lamb, Hydrodynamics,
    art. 258); P2 contains it, so only round-off remains."""
    tank = Tank(length=1.0, height=1.0, chamfers=(Chamfer("bottom-left", 0.5, 0.5), Chamfer("bottom-right", 0.5, 0.5)))
    ms = natural_modes(tank, 0.5, G, n=2, resolution=16)
    assert ms.modes[0].omega == pytest.approx(math.sqrt(G / 0.5), rel=1e-9)  # round-off of the eigensolver
    assert ms.modes[0].symmetry == "antisymmetric" and ms.modes[1].symmetry == "symmetric"
    assert ms.mesh["chamfers_modelled"] == [0, 1] and not ms.mesh["rectangular"]


def test_centre_baffle():
    """A thin bottom baffle at the centre: lowers the first antisymmetric frequency;
    leaves the symmetric mode 2 alone (its horizontal velocity vanishes at x = L/2);
    the baffled value converges (differences of successive refinements shrink)."""
    depth = 0.3556
    plain = closed_form_omegas(SPHERIC.length, depth, G, 2)
    tank = Tank(length=0.9, height=0.508, baffles=(Baffle("bottom", 0.45, 0.3),))
    w = []
    for r in (24, 48, 96):
        ms = natural_modes(tank, depth, G, n=2, resolution=r)
        assert [m.symmetry for m in ms.modes] == ["antisymmetric", "symmetric"]
        w.append([m.omega for m in ms.modes])
    w = np.array(w)
    assert w[-1, 0] < 0.8 * plain[0][0]  # measured 4.008 against 5.382 rad/s
    # 1e-6: the symmetric mode does not see the baffle; what remains is discretisation
    # error, measured 1.3e-8
    assert abs(w[-1, 1] / plain[1][0] - 1) < 1e-6
    d1, d2 = abs(w[1, 0] - w[0, 0]), abs(w[2, 0] - w[1, 0])
    # measured 1.8e-4 then 8.6e-6 (ratio 21, the graded mesh's h^4); a quarter is the
    # least an O(h^2) method would give, an ungraded mesh gives only a half
    assert d2 < 0.25 * d1


@pytest.mark.parametrize("baffle", [Baffle("roof", 0.45, 0.25), Baffle("horizontal", 0.2, 0.4, 0.25),
                                    Baffle("bottom", 0.3, 0.2)])
def test_other_baffles_lower_the_first_mode(baffle):
    depth = 0.3556
    tank = Tank(length=0.9, height=0.508, baffles=(baffle,))
    ms = natural_modes(tank, depth, G, n=3, resolution=32)
    assert ms.modes[0].omega < closed_form_omegas(0.9, depth, G, 1)[0][0]
    assert ms.mesh["baffles_modelled"] == [0]
    symmetric_section = baffle.orientation == "roof" or baffle.start + baffle.size / 2 == 0.45
    assert (ms.modes[0].symmetry == "antisymmetric") == symmetric_section
    assert ms.modes[0].odd_fraction > 0.9


def test_baffle_above_liquid_is_ignored():
    tank = Tank(length=0.9, height=0.508, baffles=(Baffle("roof", 0.45, 0.1),))
    ms = natural_modes(tank, 0.3, G, n=1)
    assert ms.mesh["rectangular"] and ms.mesh["baffles_above_liquid"] == [0]
    assert abs(ms.modes[0].omega / ms.modes[0].closed_form_omega - 1) < 1e-6


@pytest.mark.parametrize("baffle, length, depth", [
    (Baffle("bottom", 0.25, 0.05, thickness=0.5), 0.5, 0.15),   # a raised floor: the rectangle above it
    (Baffle("bottom", 0.45, 0.3, thickness=0.1), 0.4, 0.2),     # a block through the surface at a wall
])
def test_thick_baffle_that_leaves_a_rectangle_gives_its_closed_form(baffle, length, depth):
    """A baffle with a thickness is cut out of the liquid as its rectangle.  Where what
    is left is a rectangle (the block is a raised floor, or a wall-side block through the
    surface), the first three modes are Faltinsen's closed form of that rectangle.  1e-6:
    the P2 bound on a smooth problem (measured at most 3.1e-7 and 7.4e-7, mode 3: the
    block's faces move the mesh's breakpoints off the uniform grid)."""
    tank = Tank(length=0.5, height=0.4, baffles=(baffle,))
    ms = natural_modes(tank, 0.2, G, n=3)
    exact = [w for w, _ in closed_form_omegas(length, depth, G, 3)]
    for mode, w in zip(ms.modes, exact):
        assert abs(mode.omega / w - 1) < 1e-6, (mode.n, mode.omega, w)
    assert ms.mesh["baffles_modelled"] == [0] and not ms.mesh["rectangular"]


def test_thick_baffle_tends_to_the_thin_plate():
    """The free-sloshing-baffle plate (120 mm high at the centre of the 0.5 m tank, 0.2 m
    deep) made thinner: the first period falls toward the zero-thickness plate's, and the
    thickness matters.  Measured: 4.3, 1.75, 0.64 and 0.25 % longer than the plate's
    0.9732 s at 30, 10, 3 and 1 mm.  The differences must stay positive (the block contains
    the plate) and shrink with the thickness; 0.5 % at 1 mm and 3 % at the case's 30 mm
    (which its description quotes as 4 %) leave room for the mesh, not for a block that
    is ignored (0) or a plate that is not (a fixed gap).
    """
    def period(t):
        tank = Tank(length=0.5, height=0.4, baffles=(Baffle("bottom", 0.25, 0.12, thickness=t),))
        return natural_modes(tank, 0.2, G, n=1).modes[0].period
    thin = period(0.0)
    gaps = [period(t) - thin for t in (0.03, 0.01, 0.003, 0.001)]
    assert all(g > 0 for g in gaps), gaps
    assert all(b < a for a, b in zip(gaps, gaps[1:])), gaps
    assert gaps[-1] < 0.005 * thin, gaps          # 1 mm of a 0.5 m tank: within 0.5 % of the slit
    assert gaps[0] > 0.03 * thin, gaps            # 30 mm: the 4 % the case's description states


def test_thick_baffle_corners_are_graded():
    """The block's two corners in the liquid are re-entrant (3 pi / 2, phi ~ r^(2/3)); the
    mesher grades toward them, and the first frequency converges: successive refinements'
    differences shrink by more than a quarter each time, at least an O(h^2) rate
    (measured: a ratio of 0.083 graded; 0.46 with ``levels=0``, near the 2^(-4/3) of the
    h^(4/3) rate an ungraded 3 pi / 2 corner allows)."""
    tank = Tank(length=0.5, height=0.4, baffles=(Baffle("bottom", 0.25, 0.12, thickness=0.03),))
    w = [natural_modes(tank, 0.2, G, n=1, resolution=r).modes[0].omega for r in (24, 48, 96)]
    ms = natural_modes(tank, 0.2, G, n=1, resolution=24)
    assert ms.mesh["singular_points"] == 2
    d1, d2 = abs(w[1] - w[0]), abs(w[2] - w[1])
    assert d2 < 0.25 * d1, (d1, d2)


def test_overlapping_baffles_refused():
    tank = Tank(length=0.5, height=0.4, baffles=(Baffle("bottom", 0.25, 0.12, thickness=0.03),
                                                 Baffle("horizontal", 0.1, 0.2, start=0.15)))
    with pytest.raises(CaseError, match="overlap"):
        natural_modes(tank, 0.2, G, n=1)


def test_3d_box():
    """omega_10, omega_01 and omega_11 of a 1 x 0.6 m box at h = 0.5 m."""
    tank = Tank(length=1.0, height=0.8, width=0.6, dimension=3)
    ms = natural_modes(tank, 0.5, G, n=3, resolution=12)
    labels = [lab for _, lab in closed_form_omegas(1.0, 0.5, G, 3, width=0.6)]
    assert labels == [(1, 0), (0, 1), (1, 1)]
    for m in ms.modes:
        # 2e-4: P2 tetrahedra on a coarse 12 x 8 x 8 extruded mesh; measured 9e-6, 5e-5, 1.1e-4
        assert abs(m.omega / m.closed_form_omega - 1) < 2e-4
    assert [(m.symmetry, m.symmetry_across) for m in ms.modes] == [
        ("antisymmetric", "symmetric"), ("symmetric", "antisymmetric"), ("antisymmetric", "antisymmetric")]


def test_3d_baffled_box_matches_its_section():
    """Modes uniform across the width of a prismatic tank are the 2D section's modes."""
    tank = Tank(length=1.0, height=0.8, width=0.3, dimension=3, baffles=(Baffle("bottom", 0.5, 0.25),))
    ms3 = natural_modes(tank, 0.5, G, n=1, resolution=12)
    ms2 = natural_modes(tank, 0.5, G, n=1, dimension=2)
    # 3e-4: the coarse 3D mesh (measured 7e-5 at a width of 0.6 m)
    assert ms3.modes[0].omega == pytest.approx(ms2.modes[0].omega, rel=3e-4)
    assert ms3.modes[0].symmetry_across == "symmetric"


def test_first_period_resolves_period_ratio():
    case = load_case("spheric10-roof-water", ["tank.baffles=[{orientation='bottom', position=0.45, size=0.2}]"])
    t1 = first_period(case.tank, case.depth, case.liquid.gravity)
    assert case.motion.period == pytest.approx(t1, rel=1e-12)
    assert t1 > 2 * math.pi / closed_form_omegas(0.9, case.depth, case.liquid.gravity, 1)[0][0]
    plain = load_case("spheric10-roof-water")
    assert plain.motion.period == pytest.approx(1.167, abs=5e-4)  # the case's stated T1


def test_excitation_flags():
    surge = case_modes(load_case("thesis-surge-2d"), n=4)
    assert [m.excited for m in surge.modes] == [True, False, True, False]
    roll = case_modes(load_case("spheric10-roof", ["motion.pivot=[0.3, 0.1]"]), n=4)
    assert [m.excited for m in roll.modes] == [True, False, True, False]
    still = case_modes(load_case("hydrostatic"), n=2)
    assert [m.excited for m in still.modes] == [False, False]


def test_eta_shape_of_first_mode():
    ms = natural_modes(SPHERIC, 0.3556, G, n=1)
    x, eta = ms.modes[0].eta_x, ms.modes[0].eta
    # 1e-6: the P2 trace against cos(pi x / L), normalised to max 1
    assert np.max(np.abs(eta - np.cos(np.pi * x / 0.9))) < 1e-6


@pytest.mark.parametrize("baffles, key", [
    ([Baffle("bottom", 1.2, 0.1)], "tank.baffles[0].position"),
    ([Baffle("bottom", 0.45, 0.4)], "tank.baffles[0]"),
    ([Baffle("horizontal", 0.1, 0.9, 0.0)], "tank.baffles[0]"),
    ([Baffle("bottom", 0.2, 0.1), Baffle("bottom", 0.6, 0.1), Baffle("horizontal", 0.1, 0.4, 0.2)], "tank.baffles[0]"),
])
def test_bad_baffles_refused(baffles, key):
    with pytest.raises(CaseError) as err:
        natural_modes(Tank(length=0.9, height=0.508, baffles=tuple(baffles)), 0.3, G)
    assert err.value.key == key
    assert "disconnected" in str(err.value) or "must lie in" in str(err.value)


@pytest.mark.parametrize("depth", [0.0, 0.508])
def test_empty_or_full_tank_refused(depth):
    with pytest.raises(CaseError, match=r"liquid.depth = .*must lie in \(0, tank.height"):
        natural_modes(SPHERIC, depth, G)


@pytest.mark.parametrize("fill", [0, 1])
def test_bad_fill_refused_through_the_case(fill):
    with pytest.raises(CaseError, match="fill_ratio"):
        load_case("thesis-surge-2d", [f"liquid.fill_ratio={fill}"])


def test_disconnecting_baffle_refused_when_resolving_period_ratio():
    with pytest.raises(CaseError, match="disconnected parts"):
        load_case("spheric10-roof-water", ["tank.baffles=[{orientation='bottom', position=0.45, size=0.4}]"])


def test_slosh_modes_cli(capsys):
    from slosh.cli import main
    assert main(["modes", "thesis-surge-2d", "--n", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [set(m) for m in out["modes"]] == [{"n", "omega", "period", "symmetry", "excited", "closed_form_omega"}] * 3
    assert out["modes"][0]["period"] == pytest.approx(3.7103, abs=1e-3)  # T1 of the case description (3.71 s)
    assert out["mesh"]["n_dofs"] > 0
    assert out["elapsed_s"] < 2.0  # the bound (measured 0.1 s in-process for this case)
    assert main(["modes", "spheric10-roof", "--set", "liquid.depth=0.2"]) == 0
    table = capsys.readouterr().out
    assert "closed form" in table and "antisymmetric" in table and "depth = 0.2 m" in table
    assert main(["modes", "spheric10-roof", "--set", "liquid.depth=0.6"]) == 2
    assert "liquid.depth" in capsys.readouterr().err
