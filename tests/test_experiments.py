"""Loaders of reference/experiments.py: units, envelopes, the id registry and the copies."""
import math
from pathlib import Path

import numpy as np
import pytest

from comparisons import metrics
from reference import experiments
from slosh.case import list_cases, load_case

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.mark.parametrize("experiment_id", experiments.list_experiments())
def test_every_data_set_loads_with_units_citation_and_headers(experiment_id):
    exp = experiments.load_experiment(experiment_id)
    assert exp.id == experiment_id and exp.citation
    assert exp.series
    for series in exp.series.values():
        assert series.x.shape == series.y.shape and series.x.size >= 5
        assert np.isfinite(series.x).all() and np.isfinite(series.y).all()
        assert series.x_unit in ("s", "m") and series.y_unit in ("Pa", "m")
        assert series.kind in ("experiment", "numerical", "unstated")
        assert any(line.startswith("Source:") for line in series.header)  # source header kept


def test_spheric10_envelope_is_split_and_has_the_published_impacts():
    exp = experiments.resolve("experiment:spheric10-lateral-water")
    (sensor,) = exp.for_probe("sensor1")
    assert sensor.is_envelope
    # 3341 data rows: 1670 max/min pairs plus one unpaired last row (in both envelopes)
    assert sensor.x.size == 1671 and sensor.lower_x.size == 1671
    assert np.all(sensor.y >= sensor.lower_y)
    # the checks listed in shared/data/README.md, to the digits printed there
    assert sensor.y.max() == pytest.approx(7147.543823, abs=1e-6)
    assert sensor.x[np.argmax(sensor.y)] == pytest.approx(7.3032, abs=1e-9)
    assert sensor.lower_y.min() == pytest.approx(-844.061077, abs=1e-6)
    peaks = metrics.impact_peaks(sensor.x, sensor.y, period=1.6295)
    assert peaks["count"] == 4
    np.testing.assert_allclose(peaks["times_s"], [2.3749, 4.06675, 5.67175, 7.3032], atol=1e-9)
    np.testing.assert_allclose(peaks["peaks"], [3683.358623, 3889.877323, 2662.756923, 7147.543823], atol=1e-6)
    # the full interleaved envelope gives the same peaks as its upper half
    both = metrics.impact_peaks(np.r_[sensor.x, sensor.lower_x], np.r_[sensor.y, sensor.lower_y], 1.6295,
                                cycle_origin=peaks["cycle_origin_s"])
    assert both["peaks"] == peaks["peaks"]


def test_dam_break_fronts_are_converted_to_seconds_and_metres():
    mm = experiments.load_experiment("martin-moyce-1952-a2.25in")
    openmps = mm.series["surge_front_openmps"]
    a = 0.05715
    # first source row: T = 0.4102792213051577, Z/L = 1.108973906772953
    assert openmps.x[0] == pytest.approx(0.4102792213051577 / math.sqrt(2 * 9.81 / a), rel=1e-12)
    assert openmps.y[0] == pytest.approx(1.108973906772953 * a, rel=1e-12)
    # the two digitisations of the same figure differ by 0.0899 a at the PySPH points inside
    # the (denser) OpenMps curve (shared/data/README.md: "up to 0.09"); a wrong scale on
    # either (a vs 2a, g vs 2g) would give differences of order a.
    pysph = mm.series["surge_front"]
    t = pysph.x[(pysph.x > openmps.x[0]) & (pysph.x < openmps.x[-1])]
    difference = np.abs(np.interp(t, openmps.x, openmps.y) - np.interp(t, pysph.x, pysph.y))
    assert difference.max() == pytest.approx(0.0899 * a, rel=2e-3)
    ko = experiments.load_experiment("koshizuka-oka-1996")
    assert len(ko.of("profile")) == 10 and ko.series["profile_t0.3s"].instant_s == 0.3
    assert ko.series["profile_t0.1s"].y.max() < 0.3  # cm -> m: below the 0.292 m column
    assert {s.kind for s in ko.of("surge_front")} == {"experiment", "numerical"}


def test_other_sets_units():
    au = experiments.load_experiment("akyildiz-unal-2006")
    assert au.series["probe2"].y[0] == pytest.approx(3226.0)  # 3.226 kPa in the file
    zhou = experiments.load_experiment("zhou-1999")
    assert zhou.series["p2"].y_unit == "Pa" and not zhou.release_known
    # one clock for the three records, re-zeroed at the earliest first row (H1's, 3.3232 s
    # in the file): P2's first row, 3.3603 s in the file, keeps its 37.1 ms offset
    assert min(s.x[0] for s in zhou.series.values()) == 0.0
    assert zhou.series["p2"].x[0] == pytest.approx(3.360259079476734 - 3.323178074741667, abs=1e-12)
    # Abdolmaleki et al.'s Fluent records are non-dimensional, on the release's clock: the
    # P2 file's second row is T = 1.2092364948725627, p/(rho g H) = -0.0033640377508761254
    fluent = experiments.load_experiment("abdolmaleki-2004")
    assert fluent.release_known and {s.kind for s in fluent.series.values()} == {"numerical"}
    p2 = fluent.series["p2"]
    assert p2.x[1] == pytest.approx(1.2092364948725627 / math.sqrt(9.81 / 0.6), rel=1e-12)
    assert p2.y[1] == pytest.approx(-0.0033640377508761254 * 1000 * 9.81 * 0.6, rel=1e-12)
    assert fluent.series["h1"].y_unit == "m" and fluent.phases == zhou.phases


def test_case_references_resolve_to_their_data():
    referenced = {}
    for name in list_cases():
        case = load_case(name)
        if case.reference and case.reference.startswith("experiment:"):
            exp = experiments.resolve(case.reference)
            assert exp.case == name
            targets = {s.target for s in exp.series.values() if s.target}
            assert targets <= {p.name for p in case.probes} | {g.name for g in case.gauges}
            referenced[name] = exp.id
    assert set(referenced.values()) == {"spheric10-lateral-water", "martin-moyce-1952-a2.25in", "koshizuka-oka-1996",
                                        "zhou-1999", "buchner-2002", "lobovsky-2014", "kleefsman-2005",
                                        "akyildiz-unal-2006"}
    # the data sets no case names as its reference (a published simulation) still fit their case
    for exp_id in set(experiments.list_experiments()) - set(referenced.values()):
        exp = experiments.load_experiment(exp_id)
        case = load_case(exp.case)
        assert {s.target for s in exp.series.values()} <= {p.name for p in case.probes} | {g.name for g in case.gauges}
    assert experiments.resolve("linear") is None and experiments.resolve(None) is None
    with pytest.raises(KeyError, match="known: abdolmaleki-2004, akyildiz"):
        experiments.resolve("experiment:nonesuch")


@pytest.mark.skipif(not SHARED.is_dir(), reason="shared/data not present")
def test_copies_are_byte_identical_to_shared_data():
    mapping = {"spheric10_lateral_water_pressure_envelope.tsv": "spheric10/lateral_water_pressure_envelope.tsv"}
    # the SPHERIC roll motion is not from shared/data (reference/data/README.md): its header
    # names its own source
    not_shared = {"spheric10_lateral_water_roll_motion.csv"}
    files = [p for p in experiments.DATA_DIR.rglob("*") if p.suffix in (".csv", ".tsv") and p.name not in not_shared]
    assert len(files) == 32
    for path in files:
        relative = path.relative_to(experiments.DATA_DIR).as_posix()
        source = mapping.get(relative, relative.replace("koshizuka_oka1996_shape/",
                                                        "dambreak/openmps_koshizuka_oka1996_shape/"))
        assert path.read_bytes() == (SHARED / source).read_bytes(), relative
