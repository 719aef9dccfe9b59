"""``slosh run CASE --method vof``: generate, run and read an OpenFOAM interFoam case.

Pipeline (every step a subprocess argument list, never a shell; logs in
``DIR/openfoam/log.<tool>``)::

    blockMesh -> [topoSet -> createBaffles -overwrite]      (zero-thickness baffles)
    -> setFields | (postProcess -func writeCellCentres + generated alpha)
    -> [decomposePar] -> interFoam [-parallel under mpirun]

then ``DIR/probes.csv``, ``DIR/gauges.csv``, ``DIR/forces.csv`` and ``DIR/run.json`` in the shared
result format (:mod:`slosh.results`).  A crash of interFoam, or a time step that
collapses below ``vof.min_dt``, raises :class:`~slosh.errors.NumericalFailure`
with the last 30 log lines after writing what was sampled (status ``failed``);
``resume=True`` restarts interFoam from the latest time directory; without it an
existing ``DIR/openfoam`` is deleted and generated afresh.
"""
from __future__ import annotations

import logging
import shutil
import subprocess
import time
from pathlib import Path

from slosh.errors import CaseError, NumericalFailure
from slosh.results import FORCES, GAUGES, MANIFEST, PROBES, versions, write_json, write_table

from . import tools
from .dictionaries import forces_origin
from .foamdict import read_field_values, read_mesh_counts
from .logs import LogState, step_statistics
from .sampling import force_table, gauge_table, probe_table
from .writer import Layout, initial_alpha, prepare, write_case, write_control, write_initial_fields

log = logging.getLogger("slosh.vof")

#: Consecutive steps below ``vof.min_dt`` that count as a collapsed time step.
COLLAPSE_STEPS = 20
POLL_S = 0.5


def run_case(case, out, resume: bool = False, progress=None, n_processes: int | None = None, stop=None,
             **options) -> dict:
    """Run the VOF counterpart of ``case`` into the run directory ``out``; return the manifest.

    ``stop``: a :class:`threading.Event` (:mod:`comparisons.beside`); once it is set,
    interFoam is stopped at the next poll of its log and the run ends as an interrupt
    does (``KeyboardInterrupt``, the manifest saying ``interrupted``)."""
    if options:
        raise TypeError(f"run_case: unknown options {sorted(options)} for the VOF method")
    for program in ("blockMesh", "setFields", "interFoam"):
        tools.find(program)
    n = int(n_processes or case.vof.n_processes)
    if n < 1:
        raise CaseError("--np", n, "must be >= 1")
    if n > 1:
        tools.find("mpirun")
        tools.find("decomposePar")
    out = Path(out)
    foam = out / "openfoam"
    started = time.perf_counter()
    resumed = resume and _resumable(foam, n)
    if resumed:
        layout = _reopen(case, out, foam, n)
    else:
        if resume:
            log.info("nothing to resume in %s: starting afresh", foam)
        layout = _fresh(case, out, foam, n)
    solver_time = [_previous_solver_time(out) if resumed else 0.0]
    manifest = _manifest(layout, n, "running", started)
    write_json(out / MANIFEST, manifest)
    try:
        _solve(layout, n, progress, solver_time, stop)
    except BaseException as exc:
        manifest = _finish(layout, out, n, "failed", started, solver_time[0])
        manifest["error"] = str(exc) if not isinstance(exc, KeyboardInterrupt) else "interrupted"
        write_json(out / MANIFEST, manifest)
        raise
    manifest = _finish(layout, out, n, "complete", started, solver_time[0])
    write_json(out / MANIFEST, manifest)
    return manifest


def _previous_solver_time(out: Path) -> float:
    import json  # noqa: PLC0415
    try:
        return float(json.loads((out / MANIFEST).read_text()).get("solver_wall_time_s") or 0.0)
    except (OSError, ValueError, TypeError):
        return 0.0


# ------------------------------------------------------------------ set-up
def _fresh(case, out: Path, foam: Path, n: int) -> Layout:
    if foam.exists():
        shutil.rmtree(foam)
    for name in (PROBES, GAUGES, FORCES):
        (out / name).unlink(missing_ok=True)
    layout = write_case(case, foam, n_processes=n)
    build_mesh(layout)
    fill(layout)
    if n > 1:
        tools.run_tool("decomposePar", foam, ["-force"])
    return layout


def build_mesh(layout: Layout) -> dict:
    """blockMesh, then topoSet + createBaffles when the case has zero-thickness baffles."""
    foam = layout.foam_dir
    tools.run_tool("blockMesh", foam)
    if layout.has_thin_baffles:
        tools.run_tool("topoSet", foam)
        tools.run_tool("createBaffles", foam, ["-overwrite"])
    return read_mesh_counts(foam / "constant" / "polyMesh")


def fill(layout: Layout) -> None:
    """Write ``0/`` and put the water in."""
    foam = layout.foam_dir
    write_initial_fields(layout)
    if layout.uses_set_fields:
        tools.run_tool("setFields", foam)
        return
    tools.run_tool("postProcess", foam, ["-func", "writeCellCentres", "-time", "0"], log_name="writeCellCentres")
    centres = read_field_values(foam / "0" / "C")
    write_initial_fields(layout, initial_alpha(layout.case, layout.mesh, centres))
    for name in ("C", "Cx", "Cy", "Cz"):
        (foam / "0" / name).unlink(missing_ok=True)


def _resumable(foam: Path, n: int) -> bool:
    root = foam / f"processor{0}" if n > 1 else foam
    return (foam / "constant" / "polyMesh" / "owner").exists() and (root / "0").is_dir()


def _reopen(case, out: Path, foam: Path, n: int) -> Layout:
    import json  # noqa: PLC0415
    try:
        old = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        old = {}
    stored, now = dict(old.get("case", {})), case.to_dict()
    for c in (stored, now):
        c.get("run", {}).pop("duration", None)
    if stored and stored != now:
        raise CaseError("--resume", str(out), "the case differs from the one this run directory was made for "
                        "(only run.duration may change); run without --resume to start again")
    if old.get("n_processes", n) != n:
        raise CaseError("--np", n, f"this run was decomposed for {old.get('n_processes')} processes")
    layout = prepare(case, foam)
    write_control(layout, "latestTime")
    log.info("resuming %s from its latest time directory", foam)
    return layout


# ------------------------------------------------------------------ solving
def _solve(layout: Layout, n: int, progress, solver_time: list[float], stop=None) -> None:
    """Run interFoam, following its log; ``solver_time[0]`` accumulates its wall time."""
    foam = layout.foam_dir
    k = 0
    logfile = foam / "log.interFoam"
    while logfile.exists():
        k += 1
        logfile = foam / f"log.interFoam.{k}"
    cmd = tools.command("interFoam", foam, [], n)
    log.info("running %s (log %s)", " ".join(cmd), logfile)
    min_dt, duration = layout.case.vof.min_dt, layout.case.run.duration
    if stop is not None and stop.is_set():
        raise KeyboardInterrupt("stopped before interFoam started: the runs beside this one were interrupted")
    state, low = LogState(), 0
    with open(logfile, "w") as fh, open(logfile, errors="replace") as reader:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=tools.environment(n, foam), cwd=foam)
        t0, base = time.perf_counter(), solver_time[0]
        try:
            while True:
                rc = proc.poll()
                seen = len(state.times)
                state.feed(reader.read())
                for dt in state.dts[seen:]:
                    low = low + 1 if dt < min_dt else 0
                if low >= COLLAPSE_STEPS:
                    _stop(proc)
                    raise NumericalFailure(
                        f"interFoam time step collapsed below vof.min_dt = {min_dt:g} s for {COLLAPSE_STEPS} steps; "
                        f"last lines of {logfile}:\n" + tools.tail(logfile), state.times[-1], len(state.times))
                if progress is not None and len(state.times) > seen:
                    progress(state.times[-1], len(state.times), f"dt={state.dts[-1]:.2e}")
                solver_time[0] = base + time.perf_counter() - t0
                if rc is not None:
                    break
                if stop is not None and stop.is_set():
                    raise KeyboardInterrupt("stopped: the runs beside this one were interrupted")
                time.sleep(POLL_S)
        except BaseException:
            _stop(proc)
            raise
    if rc != 0:
        t = state.times[-1] if state.times else float("nan")
        raise NumericalFailure(f"interFoam failed (exit {rc}); last lines of {logfile}:\n" + tools.tail(logfile),
                               t, len(state.times))
    if state.times and state.times[-1] < duration * (1 - 1e-6):
        raise NumericalFailure(f"interFoam stopped at t = {state.times[-1]:g} s before the end {duration:g} s; "
                               f"last lines of {logfile}:\n" + tools.tail(logfile), state.times[-1], len(state.times))


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


# ------------------------------------------------------------------ results
def _manifest(layout: Layout, n: int, status: str, started: float) -> dict:
    foam = layout.foam_dir
    counts = read_mesh_counts(foam / "constant" / "polyMesh")
    vers = versions()
    vers.update(tools.version(foam / "log.blockMesh"))
    return {"method": "vof", "status": status, "case": layout.case.to_dict(), "versions": vers,
            "cells": counts.get("nCells"), "points": counts.get("nPoints"), "n_processes": n,
            "openfoam": layout.describe(), "openfoam_dir": "openfoam", "time_steps": 0,
            "dt": {"min": None, "max": None, "mean": None}, "wall_time_s": time.perf_counter() - started,
            "outputs": {"probes": PROBES, "gauges": GAUGES, "forces": FORCES,
                        "units": {"probes": "Pa (gauge)", "gauges": "m (liquid column height)",
                                  "forces": "N and N m, inertial axes, moment about the pivot"},
                        "force_method": FORCE_METHOD}}


FORCE_METHOD = ("OpenFOAM forces function object: pressure p and viscous stress integrated over every wall patch "
                "(tank walls and both sides of every baffle; both phases, the air's weight included), moment "
                "moved from the fixed CofR to the pivot at its current position; a 2D run's one-cell-thick mesh "
                "scaled from vof.empty_thickness to tank.width")


def _finish(layout: Layout, out: Path, n: int, status: str, started: float, solver_time: float) -> dict:
    """Write ``probes.csv``, ``gauges.csv`` and ``forces.csv`` from what OpenFOAM sampled; the manifest."""
    foam = layout.foam_dir
    t, probes = probe_table(foam, layout.plan)
    write_table(out / PROBES, t, probes)
    tg, gauges = gauge_table(foam, layout.plan)
    write_table(out / GAUGES, tg, gauges)
    tf, forces = force_table(foam, layout.case, forces_origin(layout.case))
    write_table(out / FORCES, tf, forces)
    manifest = _manifest(layout, n, status, started)
    stats = step_statistics(foam)
    manifest.update(time_steps=stats["time_steps"], dt=stats["dt"], simulated_time_s=stats["end_time"],
                    solver_wall_time_s=solver_time)
    if stats["end_time"] > 0:
        manifest["solver_wall_time_per_simulated_s"] = solver_time / stats["end_time"]
    return manifest
