"""The MARIN dam breaks against their experiments: Zhou et al. (1999), heights and a wall
pressure, by MPS and by interFoam (``cases/dambreak-zhou-1999.toml``), and Buchner
(2002), the wall pressure at 0.2 H, by MPS (``cases/dambreak-buchner-2002.toml``); and
the same column and tank length at half the scale, Lobovsky et al. (2014), three wall
pressures, by MPS (``cases/dambreak-lobovsky-2014.toml``); Fluent's published VOF of
Zhou et al.'s case (Abdolmaleki et al. 2004) against both; and the 3D dam break against
a box of SPHERIC Test 2 (Kleefsman et al. 2005, ``cases/dambreak-kleefsman-2005.toml``),
by MPS in 3D; data in ``reference/data/dambreak/``.

Zhou et al.'s clock does not start at the release (its records begin at about 3.3 s
and the source gives no release time), so each method is put on that clock by one
release time fitted to the three records together over the incident flow
(``comparisons.compare._score_records``; the flow up to the bore thrown back from the
downstream wall, 1.3 s on the clock); Buchner's starts at the release.  The runs are
2D at 20 mm (30 particles, or cells, over the column's height H = 0.6 m), 1.3 s long.

Measured 2026-12-25 on full runs (3 s; mlparticle-sjtu to its divergence at 1.457 s),
Zhou et al., incident flow (docs/findings.md has every scheme and the later phases):

| method | release (ms) | H1 RMS diff (m), mean error | H2 RMS diff, mean error | P2 mean error, peak error |
|---|---|---|---|---|
| MPS stabilised 20 mm | 25.5 | 0.0188, +1.5 % | 0.0238, +9.8 % | -44.6 %, +17.1 % |
| MPS stabilised 10 mm | 38.8 | 0.0165, -2.3 % | 0.0204, +5.5 % | -42.3 %, -2.7 % |
| MPS mlparticle-sjtu 10 mm | 28.8 | 0.0195, -1.1 % | 0.0221, +9.2 % | -41.3 %, +27.8 % |
| interFoam 20 mm | 7.5 | 0.0184, +3.4 % | 0.0242, +10.9 % | -46.3 %, -35.8 % |
"""

import pytest

from comparisons import compare, metrics
from mps.runner import run_case
from reference.experiments import load_experiment
from slosh.case import load_case
from slosh.results import load_run

from optional import skip_without_openfoam

CASE = "dambreak-zhou-1999"
SPACING = 0.02
DURATION = 1.3


def mps_run_of(tmp_path_factory, name: str, spacing: float, duration: float):
    """A stabilised MPS run of case ``name`` without frames; it must complete."""
    case = load_case(name, ["mps.scheme=stabilised", f"mps.spacing={spacing}", f"run.duration={duration}",
                            "run.frame_interval=0"])
    out = tmp_path_factory.mktemp(name)
    run_case(case, out)
    run = load_run(out)
    assert run.manifest["status"] == "complete"
    return run


def assert_mean_within(scores: dict, phase: str, target: str, tolerance: float) -> None:
    e = scores["phases"][phase][target]
    assert abs(e["mean_relative_error"]) < tolerance, (
        f"{target}, {phase}: mean {e['mean']:.0f} against {e['reference_mean']:.0f} ({e['mean_relative_error']:+.3f})")


def assert_rise_within(scores: dict, phase: str, targets, tolerance: float) -> None:
    """Each record's rise (a quarter of the reference's peak) within ``tolerance`` s of the reference's."""
    for target in targets:
        shift = scores["phases"][phase][target]["rise_time_shift_s"]
        assert abs(shift) < tolerance, f"{target}: rise {1e3 * shift:+.1f} ms after the experiment's"


@pytest.fixture(scope="module")
def mps_run(tmp_path_factory):
    return mps_run_of(tmp_path_factory, CASE, SPACING, DURATION)


@pytest.fixture(scope="module")
def vof_run(tmp_path_factory):
    """interFoam on the same case, cells of the MPS spacing.  Skipped where interFoam is
    absent; SLOSH_REQUIRE_OPENFOAM=1 (CI) turns that into a failure."""
    skip_without_openfoam()
    from comparisons.openfoam.runner import run_case as run_vof  # noqa: PLC0415
    case = load_case(CASE, [f"vof.cell_size={SPACING}", f"run.duration={DURATION}", "run.frame_interval=0"])
    out = tmp_path_factory.mktemp("zhou-vof")
    run_vof(case, out)
    return load_run(out)


def records(run, experiment="zhou-1999", release="fitted") -> dict:
    scores = compare.score([run], compare.default_references([run], load_experiment(experiment)))
    entry = scores["methods"][next(iter(scores["methods"]))]["records"]
    assert "phases" in entry and entry["release"] == release, entry
    return entry


@pytest.fixture(scope="module")
def mps_scores(mps_run):
    return records(mps_run)


@pytest.fixture(scope="module")
def vof_scores(vof_run):
    assert vof_run.manifest["status"] == "complete"
    return records(vof_run)


def check_release_and_heights(scores: dict) -> None:
    # the release on the experiment's clock: inside the search range (up to 0.65 s), not
    # pinned at an end (measured 7.5-63.4 ms over the schemes, resolutions and methods)
    assert not scores["at_bound"], f"release {scores['release_delay_s']:.4f} s at the end of its range"
    incident = scores["phases"]["incident flow"]
    for gauge in ("H1", "H2"):
        e = incident[gauge]
        # 0.03 m, 1.5 spacings: a gauge places the surface to about one spacing (20 mm),
        # and the two methods agree with each other far closer than with the experiment
        # (test_mps_and_vof_agree_in_the_incident_flow).  Measured 0.017-0.024 m.
        assert e["rms_difference"] < 0.03, f"{gauge}: RMS difference {e['rms_difference']:.4f} m"
        # 15 %: half a spacing (10 mm) is 13 % of H2's mean height in this phase (0.077 m).
        # Measured -2.3 to +3.4 % at H1, +2.8 to +10.9 % at H2: both methods' H2 sits
        # 0.02-0.03 m above the experiment's plateau of 0.13 m.
        assert abs(e["mean_relative_error"]) < 0.15, f"{gauge}: mean error {e['mean_relative_error']:+.3f}"


def test_mps_heights_follow_the_experiment_in_the_incident_flow(mps_scores):
    check_release_and_heights(mps_scores)


def test_vof_heights_follow_the_experiment_in_the_incident_flow(vof_scores):
    check_release_and_heights(vof_scores)


def test_mps_and_vof_agree_in_the_incident_flow(mps_scores, vof_scores):
    """Two independent discretisations of the same incompressible 2D flow, on the
    experiment's clock: their release times and their records' means agree far closer
    than either agrees with the experiment at P2."""
    # 0.05 s: an arrival is placed to about a spacing of height over the surge's rise
    # rate at a gauge (0.1 m in 0.1 s), 0.02 s for each method.  Measured 18.0 ms apart.
    assert abs(mps_scores["release_delay_s"] - vof_scores["release_delay_s"]) < 0.05
    mine, theirs = mps_scores["phases"]["incident flow"], vof_scores["phases"]["incident flow"]
    for name, tolerance in (("H1", 0.1), ("H2", 0.1), ("P2", 0.25)):
        # heights 10 % (half a spacing is 13 % of H2's mean); measured -1.8 % and -1.0 %.
        # P2 25 %: the MPS wall pressure is noisy (a kernel mean of about 10 particles);
        # measured +3.1 %.
        a, b = mine[name]["mean"], theirs[name]["mean"]
        assert abs(a / b - 1) < tolerance, f"{name}: MPS mean {a:.4g}, interFoam {b:.4g}"


@pytest.mark.xfail(strict=True, reason="measured 2026-12-25: over the incident flow the time-mean pressure at P2 is "
                   "39-50 % below the experiment's by every MPS scheme (10 and 20 mm) and 46 % by interFoam (20 "
                   "mm): after the surge reaches the wall the experiment's P2 jumps to 4 kPa within 50 ms, while "
                   "both simulations rise over 0.3-0.5 s to 2.5-3 kPa; over 1.2-3.0 s they are 9-18 % low.  Both "
                   "methods' heights follow the experiment meanwhile")
def test_mps_wall_pressure_follows_the_experiment_in_the_incident_flow(mps_scores):
    # 20 %: the sensor averages over a disc 90 mm across, the MPS probe over its kernel
    # (42 mm in radius at 20 mm); impact pressures scatter between repetitions
    assert_mean_within(mps_scores, "incident flow", "P2", 0.2)


# --------------------------------------------------------------------------- Abdolmaleki et al. (2004)
# A published simulation of the same case: Fluent's VOF (reference/experiments.py,
# ``abdolmaleki-2004``), its records on a clock that starts at the release.
def test_published_fluent_reads_p2_low_as_these_methods_do():
    """Fluent's records against Zhou et al.'s, put on the experiment's clock by one
    fitted release time, as this suite's runs are (no run of ours here): its heights
    follow the experiment as ours do, and its P2 is far below the experiment's over the
    incident flow, as ours is (test_mps_wall_pressure_follows_the_experiment_in_the_
    incident_flow): the deficit is not this suite's alone.  Measured 2026-12-25: release
    53.7 ms; H1 -8.1 %, H2 -0.3 %, P2 -35.3 % (MPS -39 to -50 %, interFoam -46 %).
    Fluent's P2 rises with the experiment's (a quarter of its peak 8 ms earlier) and
    peaks at 3.0 kPa at 0.8 s, then falls to 1.4 kPa by 1.2 s, where the experiment's
    stays at 3.2 kPa and ours rise over 0.3-0.5 s to 2.5-3 kPa."""
    zhou, fluent = load_experiment("zhou-1999"), load_experiment("abdolmaleki-2004")
    records = {s.target: (fluent.series[name].x, fluent.series[name].y, s.x, s.y) for name, s in zhou.series.items()}
    _, end = zhou.phases[0][1:]
    fit = metrics.shared_release_delay(records, max_delay=0.5 * end, window=(0.0, end))
    assert not fit["at_bound"], f"release {fit['delay']:.4f} s at the end of its range"
    error = {name: e["mean_relative_error"] for name, e in fit["records"].items()}
    # the heights: the 15 % this suite's runs meet (check_release_and_heights)
    assert abs(error["H1"]) < 0.15 and abs(error["H2"]) < 0.15, error
    # P2: more than 25 % low, where the 20 % that this suite's tests would allow a
    # simulation (the sensor's disc against a probe's kernel) is the criterion missed
    assert error["P2"] < -0.25, error


def check_against_fluent(scores: dict) -> None:
    # Fluent's clock starts at the release, as the runs' do: the release fitted as if it
    # did not lies within 20 ms of 0 (measured 3.3 ms MPS, 0 interFoam), where a wrong
    # time scale in the loader (sqrt(g / H)) would move the surge's arrivals by 1 % of
    # their 0.4-0.7 s for every 1 % of error
    assert abs(scores["fitted_release_delay_s"]) < 0.02, scores["fitted_release_delay_s"]
    incident = scores["phases"]["incident flow"]
    for gauge in ("H1", "H2"):
        # 10 %, the agreement of the two methods here (test_mps_and_vof_agree_in_the_
        # incident_flow); measured MPS +3.4 / +5.6 %, interFoam +1.4 / +3.6 %
        assert abs(incident[gauge]["mean_relative_error"]) < 0.10, f"{gauge}: {incident[gauge]}"
    # 25 %: as between MPS and interFoam at P2, and the curves' shapes differ (Fluent's
    # falls after its peak, ours rise slowly; above); measured MPS -15.2 %, interFoam -20.8 %
    # (at 10 mm -8.3 % and -18.6 %, heights +2.4 to +4.5 %: docs/findings.md)
    p2 = incident["P2"]["mean_relative_error"]
    assert abs(p2) < 0.25, f"P2 mean error against Fluent {p2:+.3f}"


def test_mps_records_follow_the_published_fluent(mps_run):
    """The same case by a published VOF code (Fluent), on the release's clock, no time
    fitted: the MPS heights and P2 follow it closer than they follow the experiment."""
    check_against_fluent(records(mps_run, "abdolmaleki-2004", release="known"))


def test_vof_records_follow_the_published_fluent(vof_run):
    """interFoam against Fluent: two VOF codes on the same case."""
    assert vof_run.manifest["status"] == "complete"
    check_against_fluent(records(vof_run, "abdolmaleki-2004", release="known"))


# --------------------------------------------------------------------------- Buchner (2002)
@pytest.fixture(scope="module")
def buchner_scores(tmp_path_factory):
    """The MPS run of Buchner's case (the same column and tank length, the wall pressure
    at 0.2 H = 0.12 m), stabilised, 20 mm, 1.3 s; the experiment's clock starts at the
    release (its t = 0 as PySPH overlays its own simulation), so no release is fitted."""
    run = mps_run_of(tmp_path_factory, "dambreak-buchner-2002", SPACING, DURATION)
    return records(run, "buchner-2002", release="known")


def test_mps_wall_load_after_the_impact_matches_buchner(buchner_scores):
    """From 1.0 s to 1.3 s the water piled against the downstream wall loads it
    steadily: the MPS pressure at 0.2 H averages within 10 % of Buchner's.  Measured
    2026-12-25 (20 mm, stabilised): +4.1 %, and +2.4 % in the Zhou tank (roof at 1.0 m
    in place of 1.8 m, the initial state before aa318b0); interFoam (20 mm cells) +6.3 %.
    10 % leaves room for that spread between runs and methods (2-6 %), while a wrong
    load (the hydrostatic pressure of a wrong run-up height, a missing dynamic part) is
    tens of percent: 0.04 m of water is 12 % of it."""
    assert_mean_within(buchner_scores, "wall load after the impact", "P", 0.10)


@pytest.mark.xfail(strict=True, reason="measured 2026-12-25 (20 mm, stabilised): over the incident flow the mean "
                   "pressure at 0.2 H is 17.4 % below Buchner's (15.3 % in the Zhou tank; interFoam 15.8 %): the "
                   "experiment's rises at 0.61 s to 4 kPa within 50 ms, the simulations' a few tens of ms later "
                   "and to 2.5-3 kPa; over 0.6-0.75 s their means are 53-58 % (MPS) and 69 % (interFoam) below it")
def test_mps_wall_pressure_follows_buchner_in_the_incident_flow(buchner_scores):
    # 10 %: the steady load after the impact meets it (test above); the impact itself
    # is what this tests
    assert_mean_within(buchner_scores, "incident flow", "P", 0.10)


# --------------------------------------------------------------------------- Lobovsky et al. (2014)
LOBOVSKY_SPACING = 0.01          # 30 particles over H = 0.3 m, as the MARIN runs' 20 mm over 0.6 m
LOBOVSKY_DURATION = 0.92         # the incident flow, t sqrt(g/H) < 5.25


@pytest.fixture(scope="module")
def lobovsky_scores(tmp_path_factory):
    """The same column and tank length at half the MARIN scale, the pressures at H/100,
    H/10 and 8H/30 (3, 30, 80 mm; 8H/30 is P2's height in H), stabilised, 10 mm; the
    experiment's clock starts at the release (PySPH overlays its simulation)."""
    run = mps_run_of(tmp_path_factory, "dambreak-lobovsky-2014", LOBOVSKY_SPACING, LOBOVSKY_DURATION)
    return records(run, "lobovsky-2014", release="known")


def test_mps_impact_arrives_with_lobovskys(lobovsky_scores):
    """On a clock that starts at the release, the impact reaches the two lower probes
    when the experiment's does: no release time is fitted here.  Measured 2026-12-25
    (the first time the pressure reaches a quarter of the experiment's peak): P1 +8.4 /
    -0.5 ms and P3 -7.8 / -10.9 ms at 10 / 5 mm, interFoam (10 mm cells) +0.1 and +2.0
    ms.  15 ms: the surge covers about 5 cm in it at 3 m/s, five spacings, while the
    measured shifts spread over 11 ms between resolutions and methods."""
    assert_rise_within(lobovsky_scores, "incident flow", ("P1", "P3"), 0.015)


def test_mps_pressure_low_on_the_wall_follows_lobovskys(lobovsky_scores):
    """At H/10 the mean pressure over the incident flow (the impact and the run-up) is
    within 15 % of the experiment's.  Measured 2026-12-25: -0.5 % (10 mm), +3.6 % (5
    mm), interFoam +9.0 %; 15 % leaves room for that spread between resolutions and
    methods, where the pressure at 8H/30 misses by 29-40 % (the next test)."""
    assert_mean_within(lobovsky_scores, "incident flow", "P3", 0.15)


@pytest.mark.xfail(strict=True, reason="measured 2026-12-25: over the incident flow the mean pressure at 8H/30 is "
                   "35.4 % (10 mm) and 28.8 % (5 mm) below Lobovsky et al.'s by MPS and 39.6 % by interFoam (10 mm "
                   "cells): the experiment's rises to 1.7 kPa within 0.1 s of the impact, the simulations' over "
                   "0.3 s; the same height in H as the MARIN P2 (0.16 m of 0.6 m), which both methods miss alike")
def test_mps_pressure_higher_on_the_wall_follows_lobovskys(lobovsky_scores):
    # 20 %: as for P2 (test_mps_wall_pressure_follows_the_experiment_in_the_incident_flow)
    assert_mean_within(lobovsky_scores, "incident flow", "P4", 0.2)


# --------------------------------------------------------------------------- Kleefsman et al. (2005)
KLEEFSMAN_SPACING = 0.0399       # the coarsest that keeps the 0.16 m box 4.01 spacings thick (slosh.case)
KLEEFSMAN_DURATION = 0.72        # the impact phase, t sqrt(g/H) < 3.0 (0.71 s)


@pytest.fixture(scope="module")
def kleefsman_scores(tmp_path_factory):
    """SPHERIC Test 2 in 3D: the MARIN column (H = 0.55 m, the tank's whole width)
    against a box on the floor, stabilised MPS at 40 mm (43,000 particles) through the
    impact on the box; the experiment's clock starts at the release (PySPH overlays
    its simulation on it), so no release is fitted."""
    run = mps_run_of(tmp_path_factory, "dambreak-kleefsman-2005", KLEEFSMAN_SPACING, KLEEFSMAN_DURATION)
    return records(run, "kleefsman-2005", release="known")


def test_mps_impact_reaches_the_box_with_kleefsmans(kleefsman_scores):
    """On a clock that starts at the release, the surge's impact reaches both probes on
    the box's upstream face when the experiment's does: no release time is fitted.
    Measured 2026-12-25 (a quarter of the experiment's peak): P1 +31 ms, P3 +17 ms at 40
    mm; +29 / +27 ms at 35 mm, interFoam (35 mm cells) +18 / +46 ms.  45 ms: the surge
    covers the box's length (0.16 m, four spacings) in it at 3.5 m/s, where reading the
    experiment's clock as t sqrt(2g/H), as the PySPH docstring has it (shared/data), would
    put its impact 120 ms earlier."""
    assert_rise_within(kleefsman_scores, "impact", ("P1", "P3"), 0.045)


def test_mps_pressure_low_on_the_box_follows_kleefsmans(kleefsman_scores):
    """Over the impact phase (0.36-0.71 s) the mean pressure at P1, 21 mm above the
    floor, is within 25 % of the experiment's.  Measured 2026-12-25: -17.0 % (40 mm),
    -15.0 % (35 mm), interFoam (35 mm cells) -8.1 %.  25 %: P1 lies inside the first
    spacing above the floor and the probe's kernel mean spans 84 mm of the 161 mm face,
    while P3 misses by 45-51 % (the next test)."""
    assert_mean_within(kleefsman_scores, "impact", "P1", 0.25)


@pytest.mark.xfail(strict=True, reason="measured 2026-12-25: over the impact phase the mean pressure at P3 (0.101 m "
                   "up the 0.161 m box) is 49.9 % (40 mm) and 45.3 % (35 mm) below Kleefsman et al.'s by MPS and "
                   "51.0, 30.4 and 46.7 % by interFoam (35, 25, 20 mm cells, no trend): the experiment's rises to "
                   "6.6 kPa and holds 3.7-5 kPa, the simulations' mostly 3-3.5 kPa; over the whole incident flow "
                   "(to 1.3 s, 35 mm) -32 to -34 %.  The same deficit as the MARIN P2 and Lobovsky et al.'s 8H/30 "
                   "in 2D")
def test_mps_pressure_higher_on_the_box_follows_kleefsmans(kleefsman_scores):
    # 20 %: as for P2 (test_mps_wall_pressure_follows_the_experiment_in_the_incident_flow)
    assert_mean_within(kleefsman_scores, "impact", "P3", 0.2)
