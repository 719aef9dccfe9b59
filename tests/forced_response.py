"""The forced-response check that tests/test_forced_surge.py and
tests/test_forced_surge_baffle.py share (imported by name: pytest puts this directory on
the path): the MPS run and the interFoam run beside it, the signals scored, and each
one's first harmonic at the forcing period against linear theory's
(``comparisons.metrics.harmonic_error``, with a free oscillation at each run's own
period fitted beside it).  The tolerances are stated in tests/test_forced_surge.py."""
from dataclasses import dataclass

import pytest

from comparisons.metrics import forced_and_free, harmonic_error
from slosh.case import Case, load_case
from slosh.results import load_run

from optional import openfoam_expected

GAUGE_TOLERANCE = 0.08
PRESSURE_TOLERANCE = 0.05
FORCE_TOLERANCE = 0.05
LAG_TOLERANCE_DEG = 10.0
FREE_PERIOD_TOLERANCE = 0.03


@dataclass(frozen=True)
class Forcing:
    """A forced case: its forcing period, its first natural period (``ratio`` below the
    forcing period), the fit window after the ramp and the free period's search range."""

    case: Case

    @property
    def period(self) -> float:
        return self.case.motion.period

    @property
    def natural_period(self) -> float:
        return self.period / self.case.motion.period_ratio

    @property
    def window(self) -> tuple[float, float]:
        return (self.case.motion.ramp * self.period, self.case.run.duration)

    @property
    def free(self) -> tuple[float, float]:
        return (0.9 * self.natural_period, 1.1 * self.natural_period)


def run_linear_of(case: Case, tmp_path_factory):
    """The linear run of ``case`` (the closed form for a rectangle, the section's modes
    otherwise)."""
    from reference.linear import run_case  # noqa: PLC0415
    out = tmp_path_factory.mktemp("linear")
    run_case(case, out)
    return load_run(out)


def run_mps_and_vof(name: str, tmp_path_factory, scheme: str = "stabilised") -> dict:
    """The MPS run here and the VOF run beside it (interFoam computes in its own
    process: the two take the time of the longer on two cores, as in slosh verify);
    ``vof`` is None where interFoam is not expected."""
    from comparisons.beside import run_beside  # noqa: PLC0415
    from mps.runner import run_case as run_mps  # noqa: PLC0415
    mps_out, vof_out = tmp_path_factory.mktemp("mps"), tmp_path_factory.mktemp("vof")

    def vof(stop):
        from comparisons.openfoam.runner import run_case  # noqa: PLC0415
        run_case(load_case(name), vof_out, stop=stop)
        return load_run(vof_out)

    def mps():
        run_mps(load_case(name, overrides={"mps.scheme": scheme}), mps_out)
        return load_run(mps_out)
    if not openfoam_expected():
        return {"mps": mps(), "vof": None}
    (vof_run,), mps_run = run_beside([vof], mps)
    return {"mps": mps_run, "vof": vof_run}


def series(run, case: Case):
    """(name, t, values, tolerance) of every signal scored."""
    out = [(f"gauge {n}", run.gauge_t, v - case.depth, GAUGE_TOLERANCE) for n, v in run.gauges.items()]
    out += [(f"probe {n}", run.probe_t, v, PRESSURE_TOLERANCE) for n, v in run.probes.items()]
    out += [(n, run.force_t, run.forces[n], FORCE_TOLERANCE) for n in ("Fx", "Mz")]
    return out


def check_follows_linear(run, linear, forcing: Forcing) -> None:
    """Every signal's amplitude and lag at the forcing period against linear theory's,
    and the free period of Fx against linear theory's."""
    assert run.complete
    T, free_range, window = forcing.period, forcing.free, forcing.window
    failures = []
    for (name, t, y, tol), (_, tl, yl, _) in zip(series(run, forcing.case), series(linear, forcing.case)):
        e = harmonic_error(t, y, tl, yl, T, free_range, window)
        line = (f"{name}: {100 * e['amplitude_error']:+.1f} % (of {e['reference_amplitude']:.4g}), "
                f"lag {e['phase_error_deg']:+.1f} deg, free period {e['free_period_s']:.4f} s "
                f"against {e['reference_free_period_s']:.4f} s")
        print(line)
        if abs(e["amplitude_error"]) > tol or abs(e["phase_error_deg"]) > LAG_TOLERANCE_DEG:
            failures.append(line)
    assert not failures, failures
    check_free_period(run, linear, forcing)


def check_free_period(run, linear, forcing: Forcing) -> None:
    """The free oscillation's period in Fx, fitted beside the forced one, against linear
    theory's."""
    def free(r):
        return forced_and_free(r.force_t, r.forces["Fx"], forcing.period, forcing.free, forcing.window)["free_period_s"]
    assert free(run) == pytest.approx(free(linear), rel=FREE_PERIOD_TOLERANCE)
