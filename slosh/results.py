"""The on-disk result format shared by every method (MPS, VOF, linear).

A run directory holds

- ``run.json``: the manifest (method, resolved case, status, versions, timings),
- ``probes.csv``: ``t`` then one column per probe, gauge pressure in Pa,
- ``gauges.csv``: ``t`` then one column per gauge, liquid column height in m,
- ``forces.csv``: ``t`` then the force and moment the tank's contents exert on the
  tank (its walls, baffles and obstacles), :func:`force_columns`: ``Fx, Fy, Mz`` in
  2D, ``Fx, Fy, Fz, Mx, My, Mz`` in 3D.  Inertial axes (``x`` along the tank at rest,
  ``y`` up, ``z`` across), N and N m, the moment about the motion's pivot where it is
  at ``t`` (it moves with surge, heave and sway); the weight is included (a tank at
  rest reads ``Fy = -M g``).  A 2D run reports the force on a tank of the case's
  ``tank.width`` (a 2D section extruded across it).  Each method says how it measures
  them in ``run.json`` (``outputs.force_method``).

Everything is written atomically (a temporary file in the same directory, then
``os.replace``), so a reader never sees half a file.  Comparators read runs only
through :func:`load_run`.
"""
from __future__ import annotations

import json
import os
import platform
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MANIFEST = "run.json"
PROBES = "probes.csv"
GAUGES = "gauges.csv"
FORCES = "forces.csv"


def force_columns(dimension: int) -> list[str]:
    """The columns of ``forces.csv`` after ``t`` (see the module's docstring)."""
    return ["Fx", "Fy", "Mz"] if dimension == 2 else ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: str | Path, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, default=_json_default) + "\n").encode())


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj)}")


def write_table(path: str | Path, t, columns: dict[str, np.ndarray]) -> None:
    """Write ``t`` and named columns as CSV (header ``t,name1,name2,...``)."""
    t = np.asarray(t, dtype=float)
    names = list(columns)
    data = np.column_stack([t] + [np.asarray(columns[n], dtype=float) for n in names]) if len(t) else \
        np.zeros((0, 1 + len(names)))
    lines = [",".join(["t"] + names)]
    lines += [",".join(f"{v:.9g}" for v in row) for row in data]
    atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())


def read_table(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    path = Path(path)
    with open(path) as fh:
        header = fh.readline().strip().split(",")
        empty = not fh.readline().strip()      # a header alone: no rows written (or no columns)
    if header[0] != "t":
        raise ValueError(f"{path}: first column must be 't', got {header[0]!r}")
    data = np.zeros((0, len(header))) if empty else np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], {name: data[:, k + 1] for k, name in enumerate(header[1:])}


def versions() -> dict[str, str]:
    """Versions of the interpreter and of the numerical packages in use."""
    import importlib.metadata as md  # noqa: PLC0415
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("slosh-verify", "numpy", "scipy", "pyamg", "scikit-fem", "meshio"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


@dataclass
class RunResult:
    """A stored run of one method, as the comparators see it."""

    path: Path
    manifest: dict
    probe_t: np.ndarray
    probes: dict[str, np.ndarray]
    gauge_t: np.ndarray
    gauges: dict[str, np.ndarray]
    extra: dict = field(default_factory=dict)
    force_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    forces: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def method(self) -> str:
        return self.manifest.get("method", "unknown")

    @property
    def label(self) -> str:
        return self.manifest.get("label") or self.method

    @property
    def complete(self) -> bool:
        return self.manifest.get("status") == "complete"


def load_run(path: str | Path) -> RunResult:
    """Read a run directory written by any method."""
    path = Path(path)
    manifest_path = path / MANIFEST
    if not manifest_path.exists():
        raise FileNotFoundError(f"{path}: no {MANIFEST}; not a run directory")
    manifest = json.loads(manifest_path.read_text())
    empty = (np.zeros(0), {})
    pt, probes = read_table(path / PROBES) if (path / PROBES).exists() else empty
    gt, gauges = read_table(path / GAUGES) if (path / GAUGES).exists() else empty
    ft, forces = read_table(path / FORCES) if (path / FORCES).exists() else empty
    return RunResult(path, manifest, pt, probes, gt, gauges, force_t=ft, forces=forces)
