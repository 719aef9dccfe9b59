"""Experimental (and published numerical) data, in SI units, by id.

A case names its data as ``reference = "experiment:ID"``; :func:`resolve` turns that
string into an :class:`Experiment`: the citation, the case it belongs to, and its
series as arrays in SI units (s, m, Pa), each with the file it came from and that
file's source header.  The files under ``reference/data/`` are verbatim copies of
``shared/data/`` (see ``reference/data/README.md``); nothing is rescaled on disk.

Conversions done here, all stated in each series' ``note``:

- dam-break surge fronts are published as ``T = t sqrt(2 g / a)`` and ``Z / a`` with
  ``a`` the initial column width: ``t = T / sqrt(2 g / a)``, ``Z = (Z / a) a`` with the
  case's ``a`` and ``g = 9.81`` m/s^2;
- Koshizuka & Oka profiles are in cm: ``x, z = 0.01 x_cm, 0.01 z_cm``;
- Akyildiz & Unal pressures are in kPa: ``p = 1000 p_kPa``;
- Buchner's, Lobovsky et al.'s and Kleefsman et al.'s pressures are non-dimensional,
  ``t sqrt(g / H)`` and ``p / (rho g H)``: given the MARIN column's ``H = 0.6`` m
  (:data:`BUCHNER_H`), ``H = 0.3`` m (:data:`LOBOVSKY_H`) and ``H = 0.55`` m
  (:data:`KLEEFSMAN_H`), and water's ``rho``;
- Abdolmaleki et al.'s Fluent records of Zhou et al.'s case (a published simulation,
  ``abdolmaleki-2004``) are non-dimensional too, ``t sqrt(g / H)``, ``h / H`` and
  ``p / (rho g H)`` with ``H = 0.6`` m (:data:`ZHOU_H`), on a clock that starts at the release;
- Zhou et al. series start at about 3.3 s, not at the release, which the source does
  not give: the three are taken to share one clock (their first rows lie within 37 ms
  of each other) and re-zeroed together at the earliest first row (an assumption,
  marked as such; OpenMps re-zeroes each at its own).  Their experiment has
  ``release_known = False``: a comparison fits the release time on that clock
  (:func:`comparisons.metrics.shared_release_delay`);
- the SPHERIC Test 10 envelope (max/min pairs of ~5 ms windows) is split into its
  upper (``x``, ``y``) and lower (``lower_x``, ``lower_y``) envelopes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

DATA_DIR = Path(__file__).resolve().parent / "data"
GRAVITY = 9.81  # m/s^2, used to give the non-dimensional dam-break times a unit


@dataclass(frozen=True)
class Series:
    """One measured (or published) curve.

    ``quantity`` is ``pressure`` (``y`` in Pa at probe ``target``), ``gauge`` (liquid
    height in m at gauge ``target``), ``surge_front`` (front position in m from the
    upstream wall) or ``profile`` (``x`` is the position in m, ``y`` the height in m,
    at time ``instant_s``).  For the others ``x`` is the time in s.  ``kind`` is
    ``experiment``, ``numerical`` or ``unstated`` (the source does not say)."""

    name: str
    quantity: str
    x: np.ndarray
    y: np.ndarray
    x_unit: str
    y_unit: str
    kind: str
    label: str
    file: str
    header: tuple[str, ...] = ()
    target: str | None = None
    instant_s: float | None = None
    lower_x: np.ndarray | None = None
    lower_y: np.ndarray | None = None
    note: str = ""

    @property
    def t(self) -> np.ndarray:
        return self.x

    @property
    def is_envelope(self) -> bool:
        return self.lower_y is not None


@dataclass(frozen=True)
class Experiment:
    id: str
    case: str | None
    title: str
    citation: str
    doi: str | None
    series: dict[str, Series] = field(default_factory=dict)
    release_known: bool = True   # False: the clock starts an unknown time before the release
    # named spans of the records (name, start s, end s, on the experiment's clock); the
    # first is where a comparison fits an unknown release time
    phases: tuple[tuple[str, float, float], ...] = ()

    @property
    def is_simulation(self) -> bool:
        """True for a published simulation (every series numerical), not a measurement."""
        return bool(self.series) and all(s.kind == "numerical" for s in self.series.values())

    def for_probe(self, name: str) -> list[Series]:
        return [s for s in self.series.values() if s.quantity == "pressure" and s.target == name]

    def for_gauge(self, name: str) -> list[Series]:
        return [s for s in self.series.values() if s.quantity == "gauge" and s.target == name]

    def of(self, quantity: str, kind: str | None = None) -> list[Series]:
        return [s for s in self.series.values() if s.quantity == quantity and (kind is None or s.kind == kind)]


# --------------------------------------------------------------------------- reading
def read_data_file(relative: str) -> tuple[np.ndarray, tuple[str, ...], list[str]]:
    """A data file's two numeric columns, its header lines (without ``# ``) and the
    column names (the last header line)."""
    path = DATA_DIR / relative
    lines = path.read_text().splitlines()
    header = tuple(line[1:].strip() for line in lines if line.startswith("#"))
    delimiter = "\t" if path.suffix == ".tsv" else ","
    names = [n.strip() for n in header[-1].split(delimiter)] if header else []
    data = np.loadtxt(path, comments="#", delimiter=delimiter, ndmin=2)
    return data, header, names


def _series(relative, name, quantity, kind, label, x_scale=1.0, y_scale=1.0, **extra) -> Series:
    data, header, _ = read_data_file(relative)
    return Series(name=name, quantity=quantity, x=data[:, 0] * x_scale, y=data[:, 1] * y_scale,
                  x_unit=extra.pop("x_unit", "s"), y_unit=extra.pop("y_unit", "m"), kind=kind, label=label,
                  file=relative, header=header, **extra)


def split_envelope(t: np.ndarray, p: np.ndarray):
    """Upper and lower envelope of max/min pairs (rows 0-1, 2-3, ...): in each pair the
    larger value goes to the upper, the smaller to the lower envelope (robust to the
    pairs whose order is swapped); an unpaired last row goes to both."""
    n = len(p) // 2 * 2
    tp, pp = t[:n].reshape(-1, 2), p[:n].reshape(-1, 2)
    hi = pp.argmax(axis=1)
    rows = np.arange(len(pp))
    upper_t, upper_p = tp[rows, hi], pp[rows, hi]
    lower_t, lower_p = tp[rows, 1 - hi], pp[rows, 1 - hi]
    if len(p) % 2:
        upper_t, upper_p = np.append(upper_t, t[-1]), np.append(upper_p, p[-1])
        lower_t, lower_p = np.append(lower_t, t[-1]), np.append(lower_p, p[-1])
    return upper_t, upper_p, lower_t, lower_p


# --------------------------------------------------------------------------- loaders
def _spheric10_lateral_water() -> dict[str, Series]:
    relative = "spheric10_lateral_water_pressure_envelope.tsv"
    data, header, _ = read_data_file(relative)
    ut, up, lt, lp = split_envelope(data[:, 0], data[:, 1])
    return {"sensor1": Series(
        name="sensor1", quantity="pressure", x=ut, y=up, x_unit="s", y_unit="Pa", kind="experiment",
        label="SPHERIC Test 10 experiment (envelope)", file=relative, header=header, target="sensor1",
        lower_x=lt, lower_y=lp,
        note="max/min envelope of ~5 ms windows; x, y: window maxima; lower_x, lower_y: minima")}


def _surge_fronts(files: dict[str, tuple[str, str, str]], width: float) -> dict[str, Series]:
    """Surge fronts published as (t sqrt(2g/a), Z/a); returned in s and m."""
    time_scale = 1.0 / math.sqrt(2 * GRAVITY / width)
    note = f"t = T / sqrt(2 g / a), Z = (Z/a) a with a = {width} m, g = {GRAVITY} m/s^2"
    return {name: _series(rel, name, "surge_front", kind, label, time_scale, width, note=note)
            for name, (rel, kind, label) in files.items()}


def _martin_moyce() -> dict[str, Series]:
    return _surge_fronts({
        "surge_front": ("dambreak/pysph_martin_moyce1952_fig3_a2.25in_surge_front.csv", "experiment",
                        "Martin & Moyce 1952 (PySPH digitisation of Fig. 3)"),
        "surge_front_openmps": ("dambreak/openmps_martin_moyce1952_a2.25in_surge_front.csv", "experiment",
                                "Martin & Moyce 1952 (OpenMps digitisation)"),
    }, width=0.05715)


def _koshizuka_oka() -> dict[str, Series]:
    out = _surge_fronts({
        "surge_front": ("dambreak/pysph_koshizuka_oka1996_experiment_surge_front.csv", "experiment",
                        "experiment in Koshizuka & Oka 1996 (PySPH digitisation)"),
        "surge_front_openmps": ("dambreak/openmps_koshizuka_etal1995_experiment_surge_front.csv", "experiment",
                                "experiment of Koshizuka et al. 1995 (OpenMps digitisation)"),
        "surge_front_mps": ("dambreak/pysph_koshizuka_oka1996_mps_surge_front.csv", "numerical",
                            "MPS of Koshizuka & Oka 1996 (PySPH digitisation)"),
        "surge_front_mps_openmps": ("dambreak/openmps_koshizuka_oka1996_mps_surge_front.csv", "numerical",
                                    "MPS of Koshizuka & Oka 1996 (OpenMps digitisation)"),
        "surge_front_sola_vof": ("dambreak/openmps_hirt_nichols1981_sola_vof_surge_front.csv", "numerical",
                                 "SOLA-VOF of Hirt & Nichols 1981 (OpenMps digitisation)"),
    }, width=0.146)
    for k in range(1, 11):
        instant = k / 10
        rel = f"koshizuka_oka1996_shape/t{instant:.1f}s.csv"
        name = f"profile_t{instant:.1f}s"
        out[name] = _series(rel, name, "profile", "unstated", f"Koshizuka & Oka 1996 surface, t = {instant:.1f} s",
                            0.01, 0.01, x_unit="m", instant_s=instant,
                            note="x, z converted from cm; the source does not say whether experiment or MPS")
    return out


def _zhou() -> dict[str, Series]:
    note = ("on the source's clock less its earliest first row (all three series alike); the release time on "
            "that clock is not given")
    raw = {name: _series(f"dambreak/openmps_zhou1999_exp_{name}.csv", name, quantity, "experiment",
                         f"Zhou et al. 1999 {target}", y_unit=unit, target=target, note=note)
           for name, quantity, unit, target in (("h1", "gauge", "m", "H1"), ("h2", "gauge", "m", "H2"),
                                                ("p2", "pressure", "Pa", "P2"))}
    origin = min(float(s.x[0]) for s in raw.values())
    return {name: Series(**{**s.__dict__, "x": s.x - origin}) for name, s in raw.items()}


def _abdolmaleki() -> dict[str, Series]:
    return _non_dimensional({name: (f"dambreak/openmps_abdolmaleki2004_fluent_{name}.csv", quantity, name.upper(),
                                    f"Fluent VOF of Abdolmaleki et al. 2004, {name.upper()}")
                             for name, quantity in (("h1", "gauge"), ("h2", "gauge"), ("p2", "pressure"))},
                            ZHOU_H, "numerical", "a simulation: t = 0 at the release")


def _wall_pressures(files: dict[str, tuple[str, str, str]], height: float) -> dict[str, Series]:
    """Measured wall pressures, ``files`` mapping a name to (file, probe, label); t = 0 at
    the release, as PySPH overlays its own simulation."""
    return _non_dimensional({name: (rel, "pressure", target, label) for name, (rel, target, label) in files.items()},
                            height, "experiment", "t = 0 at the release, as PySPH overlays its own simulation")


def _non_dimensional(files: dict[str, tuple[str, str, str, str]], height: float, kind: str,
                     clock: str) -> dict[str, Series]:
    """Records published as ``t sqrt(g/H)`` against ``h/H`` (gauges) or ``p/(rho g H)``
    (pressures), ``files`` mapping a name to (file, quantity, target, label); returned
    in s, m and Pa with the column height H and water's rho; ``clock`` says where the
    records' t = 0 lies."""
    scale = math.sqrt(GRAVITY / height)
    gauges = any(quantity == "gauge" for _, quantity, _, _ in files.values())
    note = ("t = T / sqrt(g / H), " + ("h = (h/H) H, " if gauges else "")
            + f"p = P rho g H with H = {height} m, rho = 1000 kg/m^3, g = {GRAVITY} m/s^2 "
            f"(the data are non-dimensional); {clock}")
    y_scale = {"gauge": (height, "m"), "pressure": (1000.0 * GRAVITY * height, "Pa")}
    return {name: _series(rel, name, quantity, kind, label, 1.0 / scale, y_scale[quantity][0],
                          y_unit=y_scale[quantity][1], target=target, note=note)
            for name, (rel, quantity, target, label) in files.items()}


def _phases_at(height: float, phases: tuple[tuple[str, float, float], ...]) -> tuple[tuple[str, float, float], ...]:
    """Phases given in t sqrt(g/H), in s for a column of height H."""
    scale = math.sqrt(GRAVITY / height)
    return tuple((name, start / scale, end / scale) for name, start, end in phases)


ZHOU_H = 0.6  # m: the MARIN column's height (Zhou et al. 1999; OpenMps's case)
BUCHNER_H = ZHOU_H  # m: which Buchner's data leave free
KLEEFSMAN_H = 0.55  # m: the column of SPHERIC Test 2, which the data's non-dimensional pressures use
LOBOVSKY_H = 0.3  # m: the column of PySPH's case, whose probes at x = 1610 mm = 161 H / 30 fix it

# The MARIN records' phases, on their clocks (H = 0.6 m): the incident flow up to the
# bore thrown back from the wall, and the steady load of the water piled against it
MARIN_PHASES = (("incident flow", 0.0, 1.3), ("wall load after the impact", 1.0, 1.3))


def _buchner() -> dict[str, Series]:
    return _wall_pressures({"p": ("dambreak/pysph_buchner2002_2d_dambreak_wall_pressure.csv", "P",
                                  "Buchner 2002, wall at 0.2 H (PySPH digitisation)")}, BUCHNER_H)


def _lobovsky() -> dict[str, Series]:
    heights = {"p1": "H/100 = 3 mm", "p3": "H/10 = 30 mm", "p4": "8H/30 = 80 mm"}
    return _wall_pressures({name: (f"dambreak/pysph_lobovsky2014_pressure_{name}.csv", name.upper(),
                                   f"Lobovsky et al. 2014 {name.upper()}, wall at {height} (PySPH digitisation)")
                            for name, height in heights.items()}, LOBOVSKY_H)


def _kleefsman() -> dict[str, Series]:
    heights = {"p1": "0.021 m", "p3": "0.101 m"}
    return _wall_pressures({name: (f"dambreak/pysph_kleefsman2005_spheric2_pressure_{name}.csv", name.upper(),
                                   f"Kleefsman et al. 2005 {name.upper()}, box face at {height} (PySPH digitisation)")
                            for name, height in heights.items()}, KLEEFSMAN_H)


def _akyildiz_unal() -> dict[str, Series]:
    return {f"probe{n}": _series(f"sloshing_literature/pysph_akyildiz_unal2006_fig5_pressure_probe{n}.csv",
                                 f"probe{n}", "pressure", "experiment", f"Akyildiz & Unal 2006, transducer {n}",
                                 y_scale=1000.0, y_unit="Pa", target=f"probe{n}", note="converted from kPa")
            for n in (2, 8)}


@dataclass(frozen=True)
class _Entry:
    case: str | None
    title: str
    citation: str
    doi: str | None
    loader: Callable[[], dict[str, Series]]
    release_known: bool = True
    phases: tuple[tuple[str, float, float], ...] = ()


REGISTRY: dict[str, _Entry] = {
    "spheric10-lateral-water": _Entry(
        "spheric10-lateral-water", "SPHERIC Test 10, water, low filling, lateral sensor 1",
        "A. Souto-Iglesias, E. Botia-Vera, SPHERIC Validation Test 10 'Wave impact problem' (CEHINAV-UPM); "
        "A. Souto-Iglesias et al. (2011), Ocean Eng. 38, 1823-1830", "10.1016/j.oceaneng.2011.09.008",
        _spheric10_lateral_water),
    "martin-moyce-1952-a2.25in": _Entry(
        "dambreak-martin-moyce", "Collapse of a water column, a = 2.25 in, n^2 = 2",
        "J. C. Martin, W. J. Moyce (1952), Phil. Trans. R. Soc. Lond. A 244, 312-324", "10.1098/rsta.1952.0007",
        _martin_moyce),
    "koshizuka-oka-1996": _Entry(
        "dambreak-koshizuka-oka", "Dam break, L = 0.146 m, column 2L high, tank 4L",
        "S. Koshizuka, Y. Oka (1996), Nucl. Sci. Eng. 123, 421-434; experiment of S. Koshizuka, H. Tamako, "
        "Y. Oka (1995), Comput. Fluid Dyn. J. 4(1), 29-46", "10.13182/NSE96-A24205", _koshizuka_oka),
    "zhou-1999": _Entry(
        "dambreak-zhou-1999", "MARIN dam break, H = 0.6 m, column 2H long, tank 3.22 m",
        "Z. Q. Zhou, J. O. De Kat, B. Buchner (1999), 7th Int. Conf. Numerical Ship Hydrodynamics, Nantes",
        None, _zhou, release_known=False,
        # On the re-zeroed clock the incident surge reaches H2 at about 0.4 s and the wall
        # at about 0.7 s; the bore thrown back from the wall reaches H1 at 1.44 s (0.15 to
        # 0.26 m within 20 ms) and H2 at 1.65 s.  Up to 1.3 s the three records hold the
        # incident flow only: its arrival, the wall's run-up and its pressure; from 1.0 s
        # the water piled against the wall loads it steadily.
        phases=MARIN_PHASES),
    "abdolmaleki-2004": _Entry(
        "dambreak-zhou-1999", "Fluent VOF of the MARIN dam break of Zhou et al. (a published simulation)",
        "K. Abdolmaleki, K. P. Thiagarajan, M. T. Morris-Thomas (2004), Simulation of the dam break problem and "
        "impact flows using a Navier-Stokes solver, 15th Australasian Fluid Mechanics Conf., Sydney",
        None, _abdolmaleki, phases=MARIN_PHASES),
    "buchner-2002": _Entry(
        "dambreak-buchner-2002", "MARIN 2D dam break, column 2H x H, tank 5.366 H, wall pressure at 0.2 H",
        "B. Buchner (2002), Green water on ship-type offshore structures, PhD thesis, Delft University of Technology",
        None, _buchner,
        # the record's second peak, the bore thrown back from the wall, comes at 1.44 s
        # (T = 5.81); up to 1.3 s it holds the incident flow, as Zhou et al.'s records,
        # and from 1.0 s the steady load of the water piled against the wall
        phases=MARIN_PHASES),
    "lobovsky-2014": _Entry(
        "dambreak-lobovsky-2014", "Dam break, H = 300 mm, column 2H x H, tank 1.61 m (5.37 H), wall pressures",
        "L. Lobovsky, E. Botia-Vera, F. Castellana, J. Mas-Soler, A. Souto-Iglesias (2014), J. Fluids Struct. 48, "
        "407-434", "10.1016/j.jfluidstructs.2014.03.009", _lobovsky,
        # the MARIN records' phases at the same t sqrt(g/H) (5.25 and 4.04): the bore thrown
        # back from the wall reaches these probes at T = 5.82-5.85 (1.02 s)
        phases=_phases_at(LOBOVSKY_H, (("incident flow", 0.0, 5.25), ("wall load after the impact", 4.04, 5.25)))),
    "kleefsman-2005": _Entry(
        "dambreak-kleefsman-2005", "3D dam break against a box (SPHERIC Test 2), H = 0.55 m, pressures on the box",
        "K. M. T. Kleefsman, G. Fekken, A. E. P. Veldman, B. Iwanowski, B. Buchner (2005), J. Comput. Phys. 206, "
        "363-393 (SPHERIC Validation Test 2)", "10.1016/j.jcp.2004.12.007", _kleefsman,
        # the surge reaches the box at t sqrt(g/H) = 1.6 (0.38 s); the water thrown back by
        # the downstream wall comes down over the box from about 5.5 (1.3 s), where P1's
        # record dips
        phases=_phases_at(KLEEFSMAN_H, (("incident flow", 0.0, 5.5), ("impact", 1.5, 3.0)))),
    "akyildiz-unal-2006": _Entry(
        "akyildiz-unal-2d", "Pitching tank, 75 % fill, 4 deg at 2 rad/s (its 2D section shipped)",
        "H. Akyildiz, N. E. Unal (2006), Ocean Eng. 33, 2135-2149", "10.1016/j.oceaneng.2005.11.001",
        _akyildiz_unal),
}


def list_experiments() -> list[str]:
    return sorted(REGISTRY)


def load_experiment(experiment_id: str) -> Experiment:
    """The data set ``experiment_id`` (see :data:`REGISTRY`); KeyError lists the ids."""
    if experiment_id not in REGISTRY:
        raise KeyError(f"unknown experiment {experiment_id!r}; known: {', '.join(list_experiments())}")
    entry = REGISTRY[experiment_id]
    return Experiment(experiment_id, entry.case, entry.title, entry.citation, entry.doi, entry.loader(),
                      release_known=entry.release_known, phases=entry.phases)


def resolve(reference: str | None) -> Experiment | None:
    """``"experiment:ID"`` (a case's ``reference`` key) to its data; None for anything
    that is not an experiment reference (or None)."""
    if not reference or not reference.startswith("experiment:"):
        return None
    return load_experiment(reference.split(":", 1)[1])


def for_case(case_name: str) -> list[str]:
    """Ids of the data sets that belong to the shipped case ``case_name``."""
    return [key for key, entry in REGISTRY.items() if entry.case == case_name]
