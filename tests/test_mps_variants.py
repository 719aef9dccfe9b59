"""Every registered variant runs 20 steps of a coarse dam break without failing."""
import numpy as np
import pytest

from mps.step import MpsSolver
from mps.variants import DEFAULTS, PRESSURE_SOLVERS, REGISTRIES
from slosh.case import load_case

VARIANTS = [(key, name) for key, registry in REGISTRIES.items() for name in registry]


def coarse_dambreak(overrides):
    return load_case("dambreak-martin-moyce", ["mps.spacing=0.0057"] + overrides)


@pytest.mark.parametrize("key,name", VARIANTS, ids=[f"{k}={n}" for k, n in VARIANTS])
def test_variant_runs_20_steps(key, name):
    solver = MpsSolver(coarse_dambreak([f"mps.{key}='{name}'"]))
    for _ in range(20):
        stats = solver.step()
    nf = solver.n_fluid
    assert np.isfinite(solver.position[:nf]).all() and np.isfinite(solver.pressure).all()
    assert stats.unknowns > 0 and solver.pressure.max() > 0


@pytest.mark.parametrize("name", sorted(PRESSURE_SOLVERS))
def test_pressure_solvers_agree(name):
    """All linear solvers give the same pressure to solver tolerance (relative 1e-6 of max)."""
    reference = MpsSolver(coarse_dambreak(["mps.pressure_solver='direct'"]))
    other = MpsSolver(coarse_dambreak([f"mps.pressure_solver='{name}'"]))
    for _ in range(5):
        reference.step()
        other.step()
    scale = reference.pressure.max()
    np.testing.assert_allclose(other.pressure, reference.pressure, atol=1e-6 * scale)


def test_defaults_are_mlparticle_sjtu():
    assert DEFAULTS["weight"] == "zhang-wan-2011" and DEFAULTS["gradient"] == "tanaka-masunaga-2010"
    case = load_case("hydrostatic")
    assert all(getattr(case.mps, key) == value for key, value in DEFAULTS.items())
