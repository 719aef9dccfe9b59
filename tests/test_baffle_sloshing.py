"""Free sloshing over a bottom baffle (``cases/free-sloshing-baffle.toml``): every
method's first-mode period against the finite-element modes of the baffled section.

A baffle is what tank designers add, and no closed form gives its period: the
reference is ``reference.modes`` on the section with the plate cut out as the 30 mm
block the MPS and VOF methods model.  The plate is 60 % of the depth high at the
centre of the free-sloshing tank, which lengthens the first period by 17 % (1.015
against 0.868 s); its thickness alone by 4.3 % (a plate of zero thickness: 0.973 s).

Tolerance 2 % on each method's period, where the free-sloshing check of issue 2 allows
3 %: half the thickness's 4.3 %, so that a method (or a reference) that lost the
plate's thickness fails, as one that lost the plate (17 %) does.  A damped-cosine fit
over three periods gives a period to a fraction of a per cent (the free-sloshing
check); the initial cosine is 96 % the baffled first mode and 4.5 % its third
(``reference.modes``), whose period is less than half as long and averages out of the
fit.
"""

import dataclasses
import logging

import numpy as np
import pytest

from comparisons.metrics import damped_cosine
from comparisons.variants_matrix import sloshing_fit
from mps.particles import build_layout
from reference.modes import natural_modes
from slosh.case import first_natural_period, load_case
from slosh.results import load_run

from forced_response import run_linear_of
from optional import openfoam_expected, skip_without_openfoam

CASE = load_case("free-sloshing-baffle")
T1 = first_natural_period(CASE.tank, CASE.depth, CASE.liquid.gravity)
TOLERANCE = 0.02


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    """The stabilised MPS fit here and the interFoam run beside it (interFoam computes in
    its own process: the two take the time of the longer on two cores)."""
    from comparisons.beside import run_beside  # noqa: PLC0415
    vof_out = tmp_path_factory.mktemp("vof")

    def vof(stop):
        from comparisons.openfoam.runner import run_case  # noqa: PLC0415
        run_case(CASE, vof_out, stop=stop)
        return load_run(vof_out)

    def mps():
        return sloshing_fit(load_case("free-sloshing-baffle", overrides={"mps.scheme": "stabilised"}))
    linear = run_linear_of(CASE, tmp_path_factory)
    if not openfoam_expected():
        return {"mps": mps(), "vof": None, "linear": linear}
    (vof_run,), mps_fit = run_beside([vof], mps)
    return {"mps": mps_fit, "vof": vof_run, "linear": linear}


def test_reference_period_is_the_case_description():
    """The description's figures: 1.015 s with the 30 mm block, 0.973 s for a plate of zero
    thickness, 0.868 s without the plate (the closed form)."""
    assert T1 == pytest.approx(1.015, abs=5e-4)
    plate = dataclasses.replace(CASE.tank.baffles[0], thickness=0.0)
    thin = dataclasses.replace(CASE.tank, baffles=(plate,))
    assert natural_modes(thin, CASE.depth, CASE.liquid.gravity, n=1).modes[0].period == pytest.approx(0.973, abs=5e-4)
    plain = dataclasses.replace(CASE.tank, baffles=())
    assert first_natural_period(plain, CASE.depth, CASE.liquid.gravity) == pytest.approx(0.868, abs=5e-4)


def test_mps_plate_is_the_case_geometry():
    """At the case's 5 mm the MPS plate is the case's: six particle layers, faces at
    x = 0.235 and 0.265 m, 0.12 m high.  At 10 mm six layers are 60 mm: the solver
    models that, and says so."""
    snapped = build_layout(CASE).snapped["baffles"][0]
    assert snapped["x"] == pytest.approx([0.235, 0.265], abs=1e-12)
    assert snapped["y"] == pytest.approx([0.0, 0.12], abs=1e-12)


def test_mps_thickens_a_plate_thinner_than_it_can_model(caplog):
    case = load_case("free-sloshing-baffle", ["mps.spacing=0.01"])
    with caplog.at_level(logging.WARNING, logger="mps.particles"):
        snapped = build_layout(case).snapped["baffles"][0]
    assert snapped["x"] == pytest.approx([0.22, 0.28], abs=1e-12)
    assert "tank.baffles[0]: thickness 0.03 m modelled as 0.06 m" in caplog.text


def test_mps_baffled_period_matches_the_finite_element_modes(fits):
    """Stabilised MPS at the case's 5 mm (40 particles over the depth).  Measured
    2026-12-25: 1.0153 s, +0.03 %, the wave decaying in 4.4 s (18 s without the plate:
    the flow separating at the plate's corners damps it)."""
    fit = fits["mps"]
    assert fit["linear_period_s"] == pytest.approx(T1, rel=1e-12)
    error = fit["period_s"] / T1 - 1
    assert abs(error) < TOLERANCE, f"period {fit['period_s']:.4f} s against {T1:.4f} s ({100 * error:+.2f} %)"
    # a guard, not a tolerance: a scheme that stops oscillating within a period is broken
    assert fit["decay_time_s"] > T1


def test_vof_baffled_period_matches_the_finite_element_modes(fits):
    """interFoam, 5 mm cells (the plate a 6-cell-wide block left out of the mesh), from the
    antisymmetric part of the two wall gauges, (left - right) / 2, which drops the
    symmetric modes.  Measured 2026-12-25: 1.0201 s, +0.50 %, decay time 9.7 s."""
    skip_without_openfoam()
    run = fits["vof"]
    assert run.complete
    antisymmetric = (run.gauges["left"] - run.gauges["right"]) / 2
    fit = damped_cosine(run.gauge_t, antisymmetric, T1)
    error = fit["period_s"] / T1 - 1
    assert abs(error) < TOLERANCE, f"period {fit['period_s']:.4f} s against {T1:.4f} s ({100 * error:+.2f} %)"
    assert fit["decay_time_s"] > T1
    # the wave starts at the case's 10 mm: 0.96 of it in the first mode, read 0.03 m from the wall
    assert 0.8 * CASE.initial.amplitude < abs(fit["amplitude"]) < 1.1 * CASE.initial.amplitude
    assert np.all(np.isfinite(antisymmetric))


def test_vof_loads_on_the_baffled_tank_follow_linear_theory(fits):
    """The force and moment on the tank, walls and plate faces together: interFoam's
    ``forces`` function object against the linear pressure integrated over the section's
    walls and the block's faces (``reference.section``).  Their largest magnitudes, set by
    the initial wave's tilted surface, agree within 3 %: the initial wave is 5 % of the
    depth, whose second-order loads are a few per cent (measured 2026-12-25: Fx -0.3 %,
    Mz +0.1 %)."""
    skip_without_openfoam()
    vof, linear = fits["vof"], fits["linear"]
    assert linear.manifest["modes"] == "finite-element"
    for column in ("Fx", "Mz"):
        ours, theirs = np.abs(vof.forces[column]).max(), np.abs(linear.forces[column]).max()
        assert abs(ours / theirs - 1) < 0.03, f"{column}: {ours:.4g} against linear {theirs:.4g}"
