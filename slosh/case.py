"""The case file: one TOML description of a sloshing scene that drives every method.

A case is parsed into a tree of frozen dataclasses.  Every key is checked when the
file is loaded: unknown keys, wrong types, values out of range and unknown variant
names are refused with a :class:`~slosh.errors.CaseError` naming the key, the value
and what is allowed, before any work starts.

Coordinates are in the tank frame: ``x`` along the length from the left wall,
``y`` up from the bottom, ``z`` across the width (3D only).  Units are SI
(m, s, kg, rad).  See ``README.md`` for the full list of keys.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import CaseError

CASES_DIR = Path(__file__).resolve().parent.parent / "cases"

MOTION_KINDS = ("none", "surge", "sway", "heave", "roll", "pitch", "combined", "table")
BAFFLE_ORIENTATIONS = ("bottom", "roof", "horizontal")
CHAMFER_CORNERS = ("bottom-left", "bottom-right", "top-left", "top-right")
INITIAL_SURFACES = ("flat", "cosine", "tilt")


# --------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class Baffle:
    """A thin plate.  ``bottom``: vertical from the bottom at ``x = position`` with
    height ``size``; ``roof``: hanging from the roof; ``horizontal``: at
    ``y = position`` from ``x = start`` to ``start + size``."""

    orientation: str
    position: float
    size: float
    start: float = 0.0
    thickness: float = 0.0


@dataclass(frozen=True)
class Obstacle:
    """A solid box fixed in the tank (a structure on the floor, a column): ``x`` and
    ``y`` its extents ``[low, high]`` in m along the length and the height (tank frame),
    ``z`` across the width (3D only; default the whole width)."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    z: tuple[float, ...] | None = None

    def bounds(self, tank: "Tank") -> tuple[tuple[float, float], ...]:
        """``((x0, x1), (y0, y1))``, and ``(z0, z1)`` in 3D (the whole width by default)."""
        out = (tuple(self.x), tuple(self.y))
        if tank.dimension == 3:
            out += (tuple(self.z) if self.z is not None else (0.0, tank.width),)
        return out


@dataclass(frozen=True)
class Chamfer:
    """A 45-degree-or-other corner cut of a prismatic section (used by the
    potential-flow reference): ``horizontal`` and ``vertical`` legs in m."""

    corner: str
    horizontal: float
    vertical: float


@dataclass(frozen=True)
class Tank:
    length: float
    height: float
    width: float = 0.1
    dimension: int = 2
    baffles: tuple[Baffle, ...] = ()
    chamfers: tuple[Chamfer, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()


@dataclass(frozen=True)
class LiquidColumn:
    """A dam-break column standing against the left wall."""

    width: float
    height: float


@dataclass(frozen=True)
class Liquid:
    fill_ratio: float | None = None
    depth: float | None = None
    density: float = 1000.0
    viscosity: float = 1.0e-6
    gravity: float = 9.81
    column: LiquidColumn | None = None

    @property
    def is_column(self) -> bool:
        return self.column is not None


@dataclass(frozen=True)
class Initial:
    """Initial free surface: ``flat``, ``cosine`` (``amplitude cos(pi x / L)``, the
    first antisymmetric mode) or ``tilt`` (a plane, ``amplitude`` at the walls)."""

    surface: str = "flat"
    amplitude: float = 0.0


@dataclass(frozen=True)
class MotionComponent:
    """One harmonic degree of freedom: ``amplitude sin(omega t + phase)``."""

    kind: str
    amplitude: float
    period: float
    phase: float = 0.0


@dataclass(frozen=True)
class Motion:
    kind: str = "none"
    amplitude: float = 0.0
    period: float | None = None
    period_ratio: float | None = None
    phase: float = 0.0
    pivot: tuple[float, ...] | None = None
    ramp: float = 0.0
    file: str | None = None
    components: tuple[MotionComponent, ...] = ()


@dataclass(frozen=True)
class Probe:
    name: str
    x: float
    y: float
    z: float | None = None


@dataclass(frozen=True)
class Gauge:
    name: str
    x: float
    z: float | None = None


@dataclass(frozen=True)
class RunConfig:
    duration: float
    probe_interval: float = 0.0
    frame_interval: float = 0.05
    checkpoint_interval: float = 0.5


@dataclass(frozen=True)
class MpsConfig:
    scheme: str = "mlparticle-sjtu"
    spacing: float = 0.01
    weight: str = "zhang-wan-2011"
    gradient: str = "tanaka-masunaga-2010"
    free_surface: str = "combined"
    ppe_source: str = "mixed"
    wall_pressure: str = "koshizuka-1996"
    shifting: str = "none"
    pressure_equation: str = "koshizuka-1996"
    shifting_coefficient: float = 0.05
    pressure_solver: str = "amg-cg"
    gamma: float = 0.01
    beta: float = 0.97
    beta_low: float = 0.8
    beta_count: float = 0.85
    count_asymmetry: float = 0.0
    alpha_ratio: float = 0.9
    re_number_density: float = 2.1
    re_laplacian: float = 4.01
    courant: float = 0.1
    courant_advection: float = 0.0
    courant_isolated: bool = False
    max_correction_displacement: float = 1.0
    dt: float = 0.0
    dt_max: float = 1.0e-3
    collision: bool = True
    collision_distance: float = 0.5
    wall_collision_distance: float = 0.75
    collision_restitution: float = 0.2
    wall_reflection: bool = True
    compressibility: float = 0.0
    clamp_negative_pressure: bool = True
    gradient_correction: bool = False
    solver_tolerance: float = 1.0e-8
    solver_max_iterations: int = 500
    preconditioner_drop: float = 0.25
    preconditioner_reuse: int = 8
    preconditioner_refresh: bool = False
    # a reused amg hierarchy's finest smoother follows the rows that became known or unknown
    preconditioner_follow: bool = True
    verlet_skin: float = 0.3
    neighbour_prefetch: bool = False
    reorder_interval: int = 100


@dataclass(frozen=True)
class VofConfig:
    """OpenFOAM interFoam settings (``comparisons.openfoam``).

    ``cell_size`` (default: ``mps.spacing``) is the cell size asked for: an ungraded
    mesh's cells are square (cubes in 3D), of one size from cell_size / 1.2 to 1.02 cell_size
    (``comparisons.openfoam.mesh.common_cell``); ``grading > 1`` makes it the largest
    cell and shrinks cells toward the walls to ``cell_size / grading``.  ``empty_thickness``
    is the thickness of 2D meshes in the empty direction: keep 1 m, interFoam v1912
    diverges on millimetre-thick 2D meshes.  ``min_dt``: a time step below it is a
    collapse and stops the run.  ``n_correctors``, ``n_outer_correctors``,
    ``momentum_predictor``, ``n_alpha_subcycles``, ``c_alpha`` are the PIMPLE and
    MULES controls of ``fvSolution``; ``write_surface`` writes the ``alpha = 0.5``
    surface at ``run.frame_interval``.
    """

    cell_size: float | None = None
    max_co: float = 0.5
    max_alpha_co: float = 0.5
    max_dt: float = 1.0e-3
    air_density: float = 1.2
    air_viscosity: float = 1.5e-5
    surface_tension: float = 0.0
    grading: float = 1.0
    n_processes: int = 1
    empty_thickness: float = 1.0
    min_dt: float = 1.0e-7
    n_correctors: int = 2
    n_outer_correctors: int = 1
    momentum_predictor: bool = False
    n_alpha_subcycles: int = 1
    c_alpha: float = 1.0
    write_surface: bool = True

    def __post_init__(self):
        positive = ("max_co", "max_alpha_co", "max_dt", "air_density", "air_viscosity", "empty_thickness", "min_dt")
        for key in positive:
            if not getattr(self, key) > 0:
                raise CaseError(f"vof.{key}", getattr(self, key), "must be > 0")
        if self.cell_size is not None and not self.cell_size > 0:
            raise CaseError("vof.cell_size", self.cell_size, "must be > 0 m")
        if self.surface_tension < 0 or self.c_alpha < 0:
            raise CaseError("vof.surface_tension", self.surface_tension, "surface_tension and c_alpha must be >= 0")
        if self.grading < 1:
            raise CaseError("vof.grading", self.grading, "must be >= 1 (ratio of the largest to the wall cell)")
        for key in ("n_processes", "n_correctors", "n_outer_correctors", "n_alpha_subcycles"):
            if getattr(self, key) < 1:
                raise CaseError(f"vof.{key}", getattr(self, key), "must be >= 1")
        if self.min_dt >= self.max_dt:
            raise CaseError("vof.min_dt", self.min_dt, f"must be below vof.max_dt = {self.max_dt}")


@dataclass(frozen=True)
class Case:
    name: str
    tank: Tank
    liquid: Liquid
    motion: Motion
    run: RunConfig
    mps: MpsConfig = MpsConfig()
    vof: VofConfig = VofConfig()
    initial: Initial = Initial()
    probes: tuple[Probe, ...] = ()
    gauges: tuple[Gauge, ...] = ()
    description: str = ""
    reference: str | None = None
    source: str | None = field(default=None, compare=False)

    # ---- derived quantities
    @property
    def dimension(self) -> int:
        return self.tank.dimension

    @property
    def depth(self) -> float:
        """Still-water depth (for a dam break: the column height)."""
        if self.liquid.column is not None:
            return self.liquid.column.height
        if self.liquid.depth is not None:
            return self.liquid.depth
        return self.liquid.fill_ratio * self.tank.height

    @property
    def pivot(self) -> tuple[float, ...]:
        """Rotation centre in the tank frame (default: centre of the bottom)."""
        if self.motion.pivot is not None:
            return tuple(self.motion.pivot)
        if self.dimension == 2:
            return (self.tank.length / 2, 0.0)
        return (self.tank.length / 2, 0.0, self.tank.width / 2)

    def to_dict(self) -> dict[str, Any]:
        """The resolved case as plain data (for manifests and for rewriting TOML)."""
        return _strip_none(dataclasses.asdict(self))


# --------------------------------------------------------------------------- natural period
def first_natural_period(tank: Tank, depth: float, gravity: float, across: bool = False) -> float:
    """First natural period of the sloshing mode excited along the tank length
    (``across=True``: along the width), from linear potential flow.

    Rectangular tanks without baffles use the closed form of Faltinsen (1978),
    ``omega^2 = g k tanh(k h)`` with ``k = pi / L`` (thesis 2-26).  Baffled or
    chamfered sections are delegated to the finite-element solver of
    :mod:`reference.modes` when it is available.
    """
    length = tank.width if across else tank.length
    if tank.obstacles:
        raise CaseError("tank.obstacles", len(tank.obstacles), "no natural period is computed for a tank with "
                        "obstacles (a box in the liquid changes the mode): give motion.period in s")
    if (tank.baffles or tank.chamfers) and not across:
        try:
            from reference.modes import first_period  # noqa: PLC0415  (optional module)
        except ImportError:
            pass
        else:
            return first_period(tank, depth, gravity)
    k = math.pi / length
    return 2 * math.pi / math.sqrt(gravity * k * math.tanh(k * depth))


def first_natural_period_of(case: dict) -> float:
    """:func:`first_natural_period` of a resolved case as stored in ``run.json`` (plain
    data: the tank with its baffles and chamfers, the liquid's depth or fill ratio)."""
    tank = _build_tank(case["tank"])
    liquid = case["liquid"]
    depth = liquid.get("depth") or liquid["fill_ratio"] * tank.height
    return first_natural_period(tank, depth, liquid.get("gravity", 9.81))


# --------------------------------------------------------------------------- loading
def case_path(name_or_path: str | Path) -> Path:
    """Resolve a case given by name (``spheric10-roof``) or by path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        return p
    candidate = CASES_DIR / f"{name_or_path}.toml"
    if candidate.exists():
        return candidate
    if p.exists():
        return p
    raise CaseError("case", str(name_or_path), "no such file, and no shipped case of that name; "
                    f"shipped cases: {', '.join(list_cases())}")


def list_cases() -> list[str]:
    return sorted(p.stem for p in CASES_DIR.glob("*.toml"))


def load_case(name_or_path: str | Path, overrides: list[str] | dict | None = None) -> Case:
    """Load, override (``["mps.spacing=0.01", ...]``), validate and freeze a case."""
    path = case_path(name_or_path)
    with open(path, "rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise CaseError("case", str(path), f"not valid TOML ({exc})") from exc
    data.setdefault("name", path.stem)
    apply_overrides(data, overrides or [])
    return case_from_dict(data, base_dir=path.parent, source=str(path))


def parse_value(text: str) -> Any:
    """An override's value, read as TOML when possible (``0.01``, ``true``, ``[1, 2]``)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict, overrides: list[str] | dict) -> None:
    """Set dotted keys in the raw case dict: ``mps.spacing=0.01``."""
    items = overrides.items() if isinstance(overrides, dict) else [_split_override(o) for o in overrides]
    for key, value in items:
        if isinstance(value, str):
            value = parse_value(value)
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise CaseError(key, value, f"'{part}' is not a table, so it has no sub-keys")
        node[parts[-1]] = value


def _split_override(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise CaseError("--set", text, "expected KEY=VALUE, e.g. mps.spacing=0.01")
    key, value = text.split("=", 1)
    return key.strip(), value.strip()


def case_from_dict(data: dict, base_dir: Path | None = None, source: str | None = None) -> Case:
    """Build and validate a :class:`Case` from raw TOML data."""
    data = dict(data)
    _check_keys("", data, {f.name for f in dataclasses.fields(Case)} - {"source"})
    for required in ("tank", "liquid", "run"):
        if required not in data:
            raise CaseError(required, None, f"the [{required}] table is required")
    tank = _build_tank(data["tank"])
    liquid = _build(Liquid, data["liquid"], "liquid", nested={"column": LiquidColumn})
    run = _build(RunConfig, data["run"], "run")
    mps = _build(MpsConfig, _with_scheme(data.get("mps", {})), "mps")
    vof = _build(VofConfig, data.get("vof", {}), "vof")
    initial = _build(Initial, data.get("initial", {}), "initial")
    probes = tuple(_build(Probe, p, f"probes[{k}]") for k, p in enumerate(data.get("probes", [])))
    gauges = tuple(_build(Gauge, g, f"gauges[{k}]") for k, g in enumerate(data.get("gauges", [])))
    _validate_liquid(liquid, tank)
    motion = _build_motion(data.get("motion", {}), tank, liquid, base_dir)
    case = Case(name=str(data.get("name", "case")), tank=tank, liquid=liquid, motion=motion, run=run,
                mps=mps, vof=vof, initial=initial, probes=probes, gauges=gauges,
                description=str(data.get("description", "")), reference=data.get("reference"),
                source=source)
    validate(case)
    return case


def _with_scheme(mps: dict) -> dict:
    """The ``[mps]`` table over the defaults of its named ``scheme`` (``mps.variants.SCHEMES``):
    keys the case sets win over the scheme's."""
    from mps.variants import SCHEMES  # noqa: PLC0415
    if not isinstance(mps, dict):
        return mps
    name = mps.get("scheme", "mlparticle-sjtu")
    if name not in SCHEMES:
        raise CaseError("mps.scheme", name, f"unknown scheme; valid names: {', '.join(SCHEMES)}")
    return {**SCHEMES[name], **mps}


def _check_keys(prefix: str, data: dict, allowed: set[str]) -> None:
    if not isinstance(data, dict):
        raise CaseError(prefix.rstrip(".") or "case", data, "expected a table")
    for key in data:
        if key not in allowed:
            raise CaseError(f"{prefix}{key}", data[key], f"unknown key; allowed keys: {', '.join(sorted(allowed))}")


def _coerce(key: str, value, annotation: str):
    """Check and convert one scalar against the field's annotation string."""
    ann = annotation.replace(" | None", "")
    if "tuple[float" in ann:
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, (int, float)) for v in value):
            raise CaseError(key, value, "expected a list of numbers")
        return tuple(float(v) for v in value)
    if ann == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CaseError(key, value, "expected a number")
        if not math.isfinite(value):
            raise CaseError(key, value, "expected a finite number")
        return float(value)
    if ann == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise CaseError(key, value, "expected an integer")
        return value
    if ann == "bool":
        if not isinstance(value, bool):
            raise CaseError(key, value, "expected true or false")
        return value
    if ann == "str":
        if not isinstance(value, str):
            raise CaseError(key, value, "expected a string")
        return value
    return value


def _build(cls, data: dict, prefix: str, nested: dict | None = None):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    _check_keys(f"{prefix}.", data, set(fields))
    kwargs = {}
    for name, value in data.items():
        if nested and name in nested:
            kwargs[name] = _build(nested[name], value, f"{prefix}.{name}")
        else:
            kwargs[name] = _coerce(f"{prefix}.{name}", value, str(fields[name].type))
    missing = [n for n, f in fields.items() if n not in kwargs
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise CaseError(f"{prefix}.{missing[0]}", None, "this key is required")
    return cls(**kwargs)


def _build_tank(data: dict) -> Tank:
    data = dict(data)
    baffles = tuple(_build(Baffle, b, f"tank.baffles[{k}]") for k, b in enumerate(data.pop("baffles", [])))
    chamfers = tuple(_build(Chamfer, c, f"tank.chamfers[{k}]") for k, c in enumerate(data.pop("chamfers", [])))
    obstacles = tuple(_build(Obstacle, o, f"tank.obstacles[{k}]") for k, o in enumerate(data.pop("obstacles", [])))
    tank = _build(Tank, data, "tank")
    return dataclasses.replace(tank, baffles=baffles, chamfers=chamfers, obstacles=obstacles)


def _build_motion(data: dict, tank: Tank, liquid: Liquid, base_dir: Path | None) -> Motion:
    data = dict(data)
    comps = data.pop("components", [])
    motion = _build(Motion, data, "motion")
    if motion.kind not in MOTION_KINDS:
        raise CaseError("motion.kind", motion.kind, f"allowed: {', '.join(MOTION_KINDS)}")
    depth = liquid.column.height if liquid.column else (liquid.depth or (liquid.fill_ratio or 0) * tank.height)

    def resolve_period(prefix, kind, period, ratio):
        if (period is None) == (ratio is None):
            raise CaseError(f"{prefix}.period", period, "give exactly one of period and period_ratio")
        if period is not None:
            if period <= 0:
                raise CaseError(f"{prefix}.period", period, "must be > 0 s")
            return period
        if ratio <= 0:
            raise CaseError(f"{prefix}.period_ratio", ratio, "must be > 0")
        across = kind in ("sway", "pitch")
        return ratio * first_natural_period(tank, depth, liquid.gravity, across=across)

    kwargs: dict[str, Any] = {}
    if motion.kind in ("surge", "sway", "heave", "roll", "pitch"):
        kwargs["period"] = resolve_period("motion", motion.kind, motion.period, motion.period_ratio)
    if motion.kind == "combined":
        if not comps:
            raise CaseError("motion.components", comps, "combined motion needs at least one [[motion.components]]")
        built = []
        for k, c in enumerate(comps):
            c = dict(c)
            ratio = c.pop("period_ratio", None)
            if ratio is not None:
                c["period"] = resolve_period(f"motion.components[{k}]", c.get("kind"), None, _coerce(
                    f"motion.components[{k}].period_ratio", ratio, "float"))
            comp = _build(MotionComponent, c, f"motion.components[{k}]")
            if comp.kind not in ("surge", "sway", "heave", "roll", "pitch"):
                raise CaseError(f"motion.components[{k}].kind", comp.kind, "allowed: surge, sway, heave, roll, pitch")
            if comp.period <= 0:
                raise CaseError(f"motion.components[{k}].period", comp.period, "must be > 0 s")
            built.append(comp)
        kwargs["components"] = tuple(built)
    elif comps:
        raise CaseError("motion.components", comps, "only allowed with kind = 'combined'")
    if motion.kind == "table":
        kwargs["file"] = _check_table_file(motion.file, base_dir)
    if motion.ramp < 0:
        raise CaseError("motion.ramp", motion.ramp, "must be >= 0 (periods of smooth start)")
    if motion.pivot is not None and len(motion.pivot) != tank.dimension:
        raise CaseError("motion.pivot", list(motion.pivot), f"expected {tank.dimension} coordinates")
    return dataclasses.replace(motion, **kwargs)


def _check_table_file(file: str | None, base_dir: Path | None) -> str:
    if not file:
        raise CaseError("motion.file", file, "a table motion needs a file (CSV with header t,surge,heave,...)")
    path = Path(file)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.exists():
        raise CaseError("motion.file", file, f"file not found (looked at {path})")
    from .motion import read_motion_table  # noqa: PLC0415  (avoid an import cycle)
    read_motion_table(path)  # raises CaseError when unsorted or malformed
    return str(path.resolve())


def _validate_liquid(liquid: Liquid, tank: Tank) -> None:
    given = [k for k in ("fill_ratio", "depth", "column") if getattr(liquid, k) is not None]
    if len(given) != 1:
        raise CaseError("liquid", given, "give exactly one of fill_ratio, depth and column")
    if liquid.fill_ratio is not None and not 0 < liquid.fill_ratio < 1:
        raise CaseError("liquid.fill_ratio", liquid.fill_ratio, "must lie in (0, 1)")
    if liquid.depth is not None and not 0 < liquid.depth < tank.height:
        raise CaseError("liquid.depth", liquid.depth, f"must lie in (0, tank.height = {tank.height})")
    if liquid.column is not None:
        c = liquid.column
        if not (0 < c.width <= tank.length and 0 < c.height < tank.height):
            raise CaseError("liquid.column", dataclasses.asdict(c),
                            f"width in (0, {tank.length}] and height in (0, {tank.height}) m")
    for key in ("density", "viscosity", "gravity"):
        if getattr(liquid, key) <= 0:
            raise CaseError(f"liquid.{key}", getattr(liquid, key), "must be > 0")


def validate(case: Case) -> None:
    """Cross-field checks that need the whole case."""
    tank = case.tank
    if tank.dimension not in (2, 3):
        raise CaseError("tank.dimension", tank.dimension, "allowed: 2, 3")
    for key in ("length", "height", "width"):
        if getattr(tank, key) <= 0:
            raise CaseError(f"tank.{key}", getattr(tank, key), "must be > 0 m")
    if tank.dimension == 2 and case.motion.kind in ("sway", "pitch"):
        raise CaseError("motion.kind", case.motion.kind, "sway and pitch act across the width: use tank.dimension = 3")
    for k, b in enumerate(tank.baffles):
        _validate_baffle(f"tank.baffles[{k}]", b, tank)
    for k, o in enumerate(tank.obstacles):
        _validate_obstacle(f"tank.obstacles[{k}]", o, tank)
    for k, c in enumerate(tank.chamfers):
        if c.corner not in CHAMFER_CORNERS:
            raise CaseError(f"tank.chamfers[{k}].corner", c.corner, f"allowed: {', '.join(CHAMFER_CORNERS)}")
        if not (0 < c.horizontal < tank.length / 2 and 0 < c.vertical < tank.height):
            raise CaseError(f"tank.chamfers[{k}]", dataclasses.asdict(c), "legs must be > 0 and inside the tank")
    if case.initial.surface not in INITIAL_SURFACES:
        raise CaseError("initial.surface", case.initial.surface, f"allowed: {', '.join(INITIAL_SURFACES)}")
    if abs(case.initial.amplitude) >= min(case.depth, tank.height - case.depth):
        raise CaseError("initial.amplitude", case.initial.amplitude, "must be smaller than the depth and the ullage")
    _validate_run(case.run)
    if case.motion.kind == "table":
        from .motion import read_motion_table  # noqa: PLC0415
        t = read_motion_table(case.motion.file)["t"]
        if t[0] > 0 or t[-1] < case.run.duration:
            raise CaseError("run.duration", case.run.duration, f"the motion table ({case.motion.file}) covers "
                            f"{t[0]:g} to {t[-1]:g} s: the run must lie inside it (from 0 s)")
    _validate_mps(case)
    _validate_obstacle_resolution(case)
    names = [p.name for p in case.probes] + [g.name for g in case.gauges]
    if len(set(names)) != len(names):
        raise CaseError("probes/gauges.name", names, "names must be unique")
    for k, p in enumerate(case.probes):
        _validate_probe(f"probes[{k}]", p, case)
    for k, g in enumerate(case.gauges):
        _validate_gauge(f"gauges[{k}]", g, case)


def _validate_baffle(prefix: str, b: Baffle, tank: Tank) -> None:
    if b.orientation not in BAFFLE_ORIENTATIONS:
        raise CaseError(f"{prefix}.orientation", b.orientation, f"allowed: {', '.join(BAFFLE_ORIENTATIONS)}")
    if b.thickness < 0 or b.size <= 0:
        raise CaseError(f"{prefix}.size", b.size, "size must be > 0 and thickness >= 0")
    if b.orientation in ("bottom", "roof"):
        if not 0 < b.position < tank.length:
            raise CaseError(f"{prefix}.position", b.position, f"x of a vertical baffle must lie in (0, {tank.length}) m")
        if b.size >= tank.height:
            raise CaseError(f"{prefix}.size", b.size, f"a vertical baffle must be shorter than the tank height {tank.height} m")
        across = ("x", b.position, tank.length)
    else:
        if not 0 < b.position < tank.height:
            raise CaseError(f"{prefix}.position", b.position, f"y of a horizontal baffle must lie in (0, {tank.height}) m")
        if b.start < 0 or b.start + b.size > tank.length + 1e-12:
            raise CaseError(f"{prefix}.start", b.start, f"the plate [start, start + size] must lie in [0, {tank.length}] m")
        across = ("y", b.position, tank.height)
    axis, centre, extent = across
    if centre - b.thickness / 2 < -1e-12 or centre + b.thickness / 2 > extent + 1e-12:
        raise CaseError(f"{prefix}.thickness", b.thickness, f"the plate {axis} = {centre:g} +- thickness / 2 must lie "
                        f"inside the tank, [0, {extent:g}] m")


def _validate_obstacle(prefix: str, o: Obstacle, tank: Tank) -> None:
    if tank.dimension == 2 and o.z is not None:
        raise CaseError(f"{prefix}.z", list(o.z), "a 2D tank has no width to place an obstacle in: remove z")
    for axis, value in (("x", o.x), ("y", o.y), ("z", o.z)):
        if value is not None and len(value) != 2:
            raise CaseError(f"{prefix}.{axis}", list(value), "expected [low, high] in m")
    sizes = {"x": tank.length, "y": tank.height, "z": tank.width}
    bounds = o.bounds(tank)
    for axis, (low, high) in zip("xyz", bounds):
        if not 0 <= low < high <= sizes[axis]:
            raise CaseError(f"{prefix}.{axis}", [low, high], f"must be [low, high] with 0 <= low < high <= "
                            f"{sizes[axis]} m (inside the tank)")
    if all(low <= 0 and high >= sizes[axis] for axis, (low, high) in zip("xyz", bounds)):
        raise CaseError(prefix, dataclasses.asdict(o), "the obstacle fills the tank")


def enclosed_thicknesses(tank: Tank):
    """``(index, axis, low, high)`` of every obstacle extent with liquid on both sides
    (neither end on the tank's wall): where no particle interaction may reach through."""
    sizes = {"x": tank.length, "y": tank.height, "z": tank.width}
    for k, o in enumerate(tank.obstacles):
        for axis, (low, high) in zip("xyz", o.bounds(tank)):
            if low > 0 and high < sizes[axis]:
                yield k, axis, low, high


def obstacle_spacing_limit(case: Case) -> float:
    """The largest ``mps.spacing`` the obstacles allow: each at least ``mps.re_laplacian``
    spacings thick between liquid on both sides (baffles are thickened to six lattice
    layers for the same reason); infinite without obstacles."""
    return min(((high - low) / case.mps.re_laplacian for _, _, low, high in enclosed_thicknesses(case.tank)),
               default=math.inf)


#: the fewest particle layers an MPS plate has: a wall and two dummy layers for each face
#: (``mps.particles``); a thinner baffle is modelled this thick
MIN_BAFFLE_LAYERS = 6


def baffle_spacing_limit(case: Case) -> float:
    """The largest ``mps.spacing`` at which the MPS plates are as thick as the case's
    baffles (``thickness / MIN_BAFFLE_LAYERS``; a plate of no thickness sets no limit: it
    is modelled six layers thick at any spacing); infinite without thick baffles."""
    return min((b.thickness / MIN_BAFFLE_LAYERS for b in case.tank.baffles if b.thickness > 0), default=math.inf)


def _validate_obstacle_resolution(case: Case) -> None:
    need = case.mps.re_laplacian * case.mps.spacing
    for k, axis, low, high in enclosed_thicknesses(case.tank):
        if high - low < need:
            raise CaseError(f"tank.obstacles[{k}].{axis}", [low, high], f"{high - low:.4g} m thick: at mps.spacing = "
                            f"{case.mps.spacing:g} m an obstacle must be at least mps.re_laplacian spacings "
                            f"({need:.4g} m) thick between liquid on both sides; use a finer spacing")


def _validate_run(run: RunConfig) -> None:
    if run.duration <= 0:
        raise CaseError("run.duration", run.duration, "must be > 0 s")
    for key in ("probe_interval", "frame_interval", "checkpoint_interval"):
        if getattr(run, key) < 0:
            raise CaseError(f"run.{key}", getattr(run, key), "must be >= 0 s (0 = every step / never)")


def _validate_mps(case: Case) -> None:
    from mps.variants import REGISTRIES, PRESSURE_SOLVERS  # noqa: PLC0415
    m = case.mps
    for key, registry in REGISTRIES.items():
        name = getattr(m, key)
        if name not in registry:
            raise CaseError(f"mps.{key}", name, f"unknown variant; valid names: {', '.join(registry)}")
    if m.pressure_solver not in PRESSURE_SOLVERS:
        raise CaseError("mps.pressure_solver", m.pressure_solver, f"valid names: {', '.join(PRESSURE_SOLVERS)}")
    for key, allowed in REGISTRIES["pressure_equation"][m.pressure_equation].requires.items():
        if getattr(m, key) not in allowed:
            raise CaseError(f"mps.{key}", getattr(m, key), f"mps.pressure_equation = {m.pressure_equation} needs "
                            f"{' or '.join(allowed)}")
    if m.spacing <= 0:
        raise CaseError("mps.spacing", m.spacing, "must be > 0 m")
    smallest = min(case.depth, case.liquid.column.width if case.liquid.column else case.depth)
    if smallest / m.spacing < 8:
        raise CaseError("mps.spacing", m.spacing, f"too coarse: the liquid depth {smallest:g} m needs at least 8 "
                        f"particles, i.e. spacing <= {smallest / 8:.4g} m")
    checks = {"gamma": (0.0, 1.0), "beta": (0.5, 1.0), "beta_low": (0.3, 1.0), "beta_count": (0.3, 1.0), "count_asymmetry": (0.0, 1.0), "alpha_ratio": (0.1, 2.0),
              "courant": (0.0, 1.0), "courant_advection": (0.0, 1.0), "collision_distance": (0.0, 1.0), "wall_collision_distance": (0.0, 1.0), "collision_restitution": (0.0, 1.0)}
    for key, (lo, hi) in checks.items():
        v = getattr(m, key)
        if not lo <= v <= hi:
            raise CaseError(f"mps.{key}", v, f"must lie in [{lo}, {hi}]")
    if not 0 <= m.max_correction_displacement <= 10:
        raise CaseError("mps.max_correction_displacement", m.max_correction_displacement,
                        "0 (off) or a positive number of spacings up to 10")
    if m.beta_low > m.beta:
        raise CaseError("mps.beta_low", m.beta_low, f"must not exceed mps.beta = {m.beta}")
    if not 1.0 < m.re_number_density <= m.re_laplacian <= 6.0:
        raise CaseError("mps.re_laplacian", m.re_laplacian, "need 1 < re_number_density <= re_laplacian <= 6 (in spacings)")
    if not 0.0 <= m.preconditioner_drop < 1.0:
        raise CaseError("mps.preconditioner_drop", m.preconditioner_drop,
                        "must lie in [0, 1): couplings weaker than this fraction of the strongest (of the two rows) "
                        "are lumped out of the amg-cg preconditioner; 0 keeps them all")
    if m.preconditioner_reuse < 1:
        raise CaseError("mps.preconditioner_reuse", m.preconditioner_reuse,
                        "must be >= 1 (steps an amg-cg hierarchy is kept; 1 rebuilds it every step)")
    if not 0.0 <= m.verlet_skin <= 2.0:
        raise CaseError("mps.verlet_skin", m.verlet_skin,
                        "must lie in [0, 2] spacings (0 searches neighbours every step)")
    if m.preconditioner_refresh and m.pressure_solver not in ("amg-cg", "amg-bicgstab"):
        raise CaseError("mps.preconditioner_refresh", m.preconditioner_refresh,
                        f"applies to the multigrid solvers amg-cg and amg-bicgstab only, not mps.pressure_solver = "
                        f"{m.pressure_solver!r}")
    if m.neighbour_prefetch and m.verlet_skin == 0:
        raise CaseError("mps.neighbour_prefetch", m.neighbour_prefetch,
                        "needs mps.verlet_skin > 0: a prefetched list is searched with part of the skin, "
                        "which absorbs the error of the predicted positions")
    if m.reorder_interval < 0:
        raise CaseError("mps.reorder_interval", m.reorder_interval,
                        "must be >= 0 (steps between sorts of the fluid particles by cell; 0 never sorts)")
    if m.dt < 0 or m.dt_max <= 0 or m.solver_tolerance <= 0 or m.compressibility < 0:
        raise CaseError("mps.dt", m.dt, "dt >= 0 (0 = adaptive), dt_max > 0, solver_tolerance > 0, compressibility >= 0")


def _validate_probe(prefix: str, p: Probe, case: Case) -> None:
    from .geometry import distance_to_walls  # noqa: PLC0415
    point = (p.x, p.y) if case.dimension == 2 else (p.x, p.y, p.z if p.z is not None else case.tank.width / 2)
    d = distance_to_walls(case.tank, point)
    tol = max(1e-6, 1e-3 * case.tank.length)
    if d > tol:
        raise CaseError(prefix, {"name": p.name, "x": p.x, "y": p.y},
                        f"a probe must lie on a wall, baffle or obstacle face (it is {d:.4g} m from the nearest, tolerance {tol:.2g} m)")


def _validate_gauge(prefix: str, g: Gauge, case: Case) -> None:
    if not 0 < g.x < case.tank.length:
        raise CaseError(f"{prefix}.x", g.x, f"must lie inside the tank, in (0, {case.tank.length}) m")
    if case.dimension == 3 and g.z is not None and not 0 < g.z < case.tank.width:
        raise CaseError(f"{prefix}.z", g.z, f"must lie inside the tank, in (0, {case.tank.width}) m")


def _strip_none(obj):
    if isinstance(obj, dict):
        return {k: _strip_none(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple)):
        return [_strip_none(v) for v in obj]
    return obj
