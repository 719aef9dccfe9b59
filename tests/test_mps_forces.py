"""The MPS method's forces.csv (mps.runner.MpsRun.momenta / accumulate_impulse): the
liquid's momenta against direct evaluation, and a 3D still tank's force."""
import numpy as np
import pytest

from mps.runner import MpsRun, run_case
from slosh.case import load_case
from slosh.results import force_columns, load_run


@pytest.mark.parametrize("name, overrides", [
    ("hydrostatic", ["mps.spacing=0.0125", "motion.kind='roll'", "motion.amplitude=0.05", "motion.period=1.0",
                     "motion.pivot=[0.1, 0.05]"]),
    ("thesis-roll", ["mps.spacing=0.015", "motion.kind='sway'", "motion.amplitude=0.02",
                                 "motion.period=0.5", "motion.phase=0.3"])])
def test_momenta_are_the_direct_sums(name, overrides, tmp_path):
    """Column-by-column sums (the runner's, for speed) against the textbook ones with
    np.cross over every particle, at a random velocity field and a moving pivot."""
    run = MpsRun(load_case(name, overrides), tmp_path)
    s = run.solver
    s.t = 0.37
    rng = np.random.default_rng(5)
    s.velocity[:s.n_fluid] = rng.normal(0, 0.3, (s.n_fluid, s.dim))
    P, L, vp, tg = run.momenta()
    r, v, m = s.position[:s.n_fluid], s.velocity[:s.n_fluid], run.particle_mass
    _, d, v_pivot, _ = s.motion.frame(s.t)
    rel = r - (s.motion.pivot + d)
    if s.dim == 2:
        rel3, v3, g3 = (np.column_stack([a, np.zeros(len(a))]) for a in (rel, v, s.gravity[None, :]))
        L_direct = m * np.cross(rel3, v3).sum(axis=0)[2:]
        tg_direct = m * np.cross(rel3, g3).sum(axis=0)[2:]
    else:
        L_direct = m * np.cross(rel, v).sum(axis=0)
        tg_direct = m * np.cross(rel, s.gravity[None, :]).sum(axis=0)
    scale = m * s.n_fluid * np.abs(rel).max() * 0.3
    np.testing.assert_allclose(P, m * v.sum(axis=0), rtol=1e-12, atol=1e-12 * m * s.n_fluid)
    # sums of thousands of terms in another order: round-off, 1e-10 of the scale
    np.testing.assert_allclose(L, L_direct, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(tg, tg_direct, rtol=0, atol=1e-10 * m * s.n_fluid * np.abs(rel).max() * 9.81)
    np.testing.assert_array_equal(vp, v_pivot)


def test_3d_still_tank_carries_its_weight(tmp_path):
    """0.1 s of the still tank in 3D at 12.5 mm (8 particles over the depth: the lattice
    start-up only): six columns, the weight within 2 % on average, the sideways force and
    the moments about the bottom centre below 2 % of the weight (and its lever)."""
    case = load_case("hydrostatic", ["tank.dimension=3", "mps.spacing=0.0125", "run.duration=0.1",
                                     "run.probe_interval=0.01", "run.frame_interval=0", "mps.scheme=consistent"])
    run_case(case, tmp_path)
    run = load_run(tmp_path)
    assert list(run.forces) == force_columns(3) and run.force_t.size == 10
    weight = run.manifest["outputs"]["liquid_mass_kg"] * case.liquid.gravity
    # the particles fill 0.4 x 0.1 x 0.1 m to within a spacing of the depth
    assert weight == pytest.approx(1000 * 9.81 * 0.4 * 0.1 * 0.1, rel=0.2)
    assert np.mean(run.forces["Fy"]) == pytest.approx(-weight, rel=0.02)
    for name in ("Fx", "Fz"):
        assert np.abs(run.forces[name]).max() < 0.02 * weight
    for name in ("Mx", "My", "Mz"):
        assert np.abs(run.forces[name]).max() < 0.02 * weight * case.tank.length
