"""Particle frames (VTU via meshio, compressed binary) and the ParaView collection file."""
from __future__ import annotations

import os
from pathlib import Path

import meshio
import numpy as np

from slosh.results import atomic_write_bytes


def write_frame(path: Path, position: np.ndarray, point_data: dict[str, np.ndarray]) -> None:
    """One frame of particles as VTK vertices, written to a temporary name then renamed."""
    points = position if position.shape[1] == 3 else np.column_stack([position, np.zeros(len(position))])
    cells = [("vertex", np.arange(len(points), dtype=np.int64).reshape(-1, 1))]
    data = {}
    for k, v in point_data.items():
        v = np.asarray(v)
        if v.ndim == 2 and v.shape[1] == 2:
            v = np.column_stack([v, np.zeros(len(v))])
        data[k] = v
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    meshio.write_points_cells(str(tmp), points, cells, point_data=data, binary=True, compression="zlib")
    os.replace(tmp, path)


def write_pvd(path: Path, frames: list[tuple[float, str]]) -> None:
    """ParaView collection listing each frame file with its time."""
    rows = "\n".join(f'    <DataSet timestep="{t:.9g}" part="0" file="{name}"/>' for t, name in frames)
    text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
            f"{rows}\n  </Collection>\n</VTKFile>\n")
    atomic_write_bytes(path, text.encode())


def read_pvd(path: Path) -> list[tuple[float, Path]]:
    """``(time, file)`` pairs of a collection written by :func:`write_pvd`."""
    import re  # noqa: PLC0415
    text = Path(path).read_text()
    return [(float(t), Path(path).parent / f) for t, f in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', text)]
