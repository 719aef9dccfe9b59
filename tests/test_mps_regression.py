"""Speed-ups keep results: the probe and gauge histories of a fixed 200-step run agree
with the stored history to solver tolerance.

The stored file was written by this module (``python tests/test_mps_regression.py
--write``) and says which commit wrote it.  An optimisation that is meant to leave
results unchanged (reordering sums, caching patterns, a different CSR build) must pass
as it is; a change of the physics (a new default, a new layout) rewrites the file in
the same commit and says so in the message.  ``--write stabilised`` writes one
scheme's file only.
"""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mps.measure import Gauges, Probes  # noqa: E402
from mps.step import MpsSolver  # noqa: E402
from slosh.case import load_case  # noqa: E402

# the default scheme's history, and the stabilised scheme's (shifting, gradient correction)
DATA = {"mlparticle-sjtu": Path(__file__).parent / "data" / "mps-200-steps.csv",
        "stabilised": Path(__file__).parent / "data" / "mps-200-steps-stabilised.csv"}
# spheric10-lateral-water at 11.5 mm (8 particles over the depth) with a fixed step: the
# roll moves every wall, so every phase of the step (walls, neighbours, operators,
# assembly, solve, collisions) enters the pressures
OVERRIDES = ["mps.spacing=0.0115", "mps.dt=0.0005", "run.frame_interval=0",
             # the sine roll the case had when the files were written (it now runs the
             # experiment's tabulated motion): the sine exercises every phase just as well
             "motion.kind='roll'", "motion.amplitude=0.0698", "motion.period=1.6295"]
STEPS = 200


def history(scheme: str) -> tuple[list[str], np.ndarray]:
    solver = MpsSolver(load_case("spheric10-lateral-water", [*OVERRIDES, f"mps.scheme={scheme}"]))
    probes, gauges = Probes(solver), Gauges(solver)
    rows = []
    for _ in range(STEPS):
        solver.step()
        wall = solver.pressure[solver.n_fluid:solver.n_active]
        # the probe (sensor 1, at the still waterline) reads 0 for these 0.1 s: the
        # summed wall-particle pressure and the largest pressure stand in as probes
        loads = [wall.sum(), solver.pressure.max()]
        rows.append(np.concatenate([[solver.t], probes(solver.t), loads, gauges(solver.t, solver.fluid_tank_frame())]))
    return ["t", *probes.names, "wall_sum", "max", *gauges.names], np.array(rows)


@pytest.mark.parametrize("scheme", sorted(DATA))
def test_200_step_history_unchanged(scheme):
    names, now = history(scheme)
    header = [line for line in DATA[scheme].read_text().splitlines() if not line.startswith("#")][0].split(",")
    stored = np.loadtxt(DATA[scheme], delimiter=",", skiprows=2)
    assert header == names and stored.shape == now.shape
    np.testing.assert_array_equal(now[:, 0], stored[:, 0])          # fixed step: the same times
    last_pressure = names.index("max")
    pressure = slice(1, last_pressure + 1)
    gauge = slice(last_pressure + 1, None)
    # Pressures, each column relative to its largest stored value (1 Pa at least): the
    # PPE is solved to a relative residual of 1e-8 each step; 200 steps of round-off
    # from another summation order grow that by orders of magnitude but stay below
    # 1e-5, while any change of the model moves these columns by more than 1e-3.
    scale = np.maximum(np.abs(stored[:, pressure]).max(axis=0), 1.0)
    moved = np.abs(now[:, pressure] - stored[:, pressure]) / scale
    assert moved.max() < 1e-5, f"pressures moved by {moved.max():.3g} of their range ({names[pressure]})"
    # gauges add up particle volumes: positions to the same relative accuracy (1e-6 m
    # is 1e-4 of a spacing)
    assert np.abs(now[:, gauge] - stored[:, gauge]).max() < 1e-6, "gauge heights moved"


@pytest.mark.parametrize("scheme", sorted(DATA))
def test_reordering_the_fluid_keeps_results(scheme):
    """Sorting the fluid by cell every 10 steps (the default is 100) against never: after
    100 steps each particle, found by its id, is where the unsorted run has it.  The two
    runs differ only in summation order and in when the multigrid hierarchy is rebuilt
    (solves to a relative residual of 1e-8 either way).  Measured: positions agree to
    8e-12 m, velocities to 2.3e-10 m/s, pressures to 1.3e-5 Pa of about 1,000 Pa; the
    bounds allow a hundred times that, while a sort that mixed up particles or their
    velocities would move them by a spacing (11.5 mm)."""
    runs = [MpsSolver(load_case("spheric10-lateral-water", [*OVERRIDES, f"mps.scheme={scheme}",
                                                             f"mps.reorder_interval={k}"])) for k in (0, 10)]
    for _ in range(100):
        for solver in runs:
            solver.step()
    plain, sorted_ = runs
    nf = plain.n_fluid
    ids = sorted_.ids[:nf]
    assert np.count_nonzero(ids != np.arange(nf)) > nf // 2, "the sort never moved the particles"
    assert np.array_equal(np.sort(ids), np.arange(nf))
    assert np.abs(plain.position[ids] - sorted_.position[:nf]).max() < 1e-9
    assert np.abs(plain.velocity[ids] - sorted_.velocity[:nf]).max() < 1e-8
    assert np.abs(plain.pressure[ids] - sorted_.pressure[:nf]).max() < 1e-3


def test_neighbour_prefetch_keeps_results():
    """mps.neighbour_prefetch (the next step's search started in a thread at predicted
    positions) against the plain search, on the dam break at 14.6 mm (20 particles over
    the column) with a 0.1 l0 skin, so that lists are searched every few steps and the
    prefetched ones taken: the two runs use lists with different extra pairs (zero
    weights), so they may differ by summation round-off.  Measured (2026-12-22): 86 of
    107 prefetched lists taken in the 120 steps (to t = 0.102 s) at 567da2f, 56 of 100
    with 4ab7104's skin rule, and the two runs the same bit for bit at every step; the
    bounds are the reordering test's, which allow round-off, while a list that missed a
    pair within the radius would change a particle's sums by a whole neighbour's weight,
    and its pressure by far more.  Two runs with prefetch are the same bit for bit: which list a step takes
    depends on positions, never on the thread's timing."""
    base = ["mps.spacing=0.0146", "mps.verlet_skin=0.1", "run.frame_interval=0"]
    runs = [MpsSolver(load_case("dambreak-koshizuka-oka", [*base, f"mps.neighbour_prefetch={on}"]))
            for on in ("false", "true", "true")]
    for _ in range(120):
        for solver in runs:
            solver.step()
    plain, ahead, again = runs
    assert ahead.neighbours.prefetched >= 20, (ahead.neighbours.prefetches, ahead.neighbours.prefetched)
    assert plain.neighbours.prefetches == 0
    assert ahead.t == plain.t
    assert np.abs(ahead.position - plain.position).max() < 1e-9
    assert np.abs(ahead.velocity - plain.velocity).max() < 1e-8
    assert np.abs(ahead.pressure - plain.pressure).max() < 1e-3
    for key in ("position", "velocity", "pressure"):
        assert np.array_equal(getattr(ahead, key), getattr(again, key)), key
    assert again.neighbours.prefetched == ahead.neighbours.prefetched


def test_preconditioner_refresh_keeps_results():
    """mps.preconditioner_refresh (a reused multigrid hierarchy's finest level sweeps
    the current matrix) against the default, over 100 steps of the 200-step case with
    the stabilised scheme: both solve every step to a relative residual of 1e-8, with
    different preconditioners and so different iterates and hierarchy builds, so the
    runs differ by the solver's tolerance, not by round-off alone.  The bounds are the
    reordering test's (positions 1e-9 m, velocities 1e-8 m/s, pressures 1e-3 Pa of
    about 1,000 Pa), which a preconditioner that changed the solution (a wrong
    triangle, a non-symmetric cycle that CG mishandles) would break by orders of
    magnitude.  Measured (2026-12-24): 13 builds in either run, positions 1.6e-11 m,
    velocities 2.4e-10 m/s, pressures 1.2e-5 Pa apart."""
    runs = [MpsSolver(load_case("spheric10-lateral-water", [*OVERRIDES, "mps.scheme=stabilised",
                                                             f"mps.preconditioner_refresh={on}"]))
            for on in ("false", "true")]
    for _ in range(100):
        for solver in runs:
            solver.step()
    plain, refreshed = runs
    assert refreshed.linear_solver.refresh and not plain.linear_solver.refresh
    # every solve but the builds refreshed the finest level, and that changed the iterates
    assert refreshed.linear_solver.refreshes == 100 - refreshed.solver_rebuilds > 50, refreshed.solver_rebuilds
    assert not np.array_equal(refreshed.pressure, plain.pressure)
    assert np.abs(refreshed.position - plain.position).max() < 1e-9
    assert np.abs(refreshed.velocity - plain.velocity).max() < 1e-8
    assert np.abs(refreshed.pressure - plain.pressure).max() < 1e-3


def write(scheme: str) -> None:
    names, rows = history(scheme)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    head = (f"# {STEPS} MPS steps of spheric10-lateral-water with {' '.join(OVERRIDES)} mps.scheme={scheme}; probe pressures (Pa) "
            f"and gauge heights (m) after each step; written by tests/test_mps_regression.py --write on the "
            f"tree of commit {commit or 'unknown'} (plus the working changes it carried)\n")
    DATA[scheme].write_text(head + ",".join(names) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in rows) + "\n")


if __name__ == "__main__":
    if "--write" in sys.argv:
        for name in [a for a in sys.argv[1:] if a in DATA] or sorted(DATA):
            write(name)
            print(f"written: {DATA[name]}")
