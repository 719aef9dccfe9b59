"""Reading interFoam's log: the time steps taken, and watching a run as it goes.

interFoam prints, per step, ``deltaT = <dt>`` then ``Time = <t>``, and at the end
of each step ``ExecutionTime = <cpu> s  ClockTime = <wall> s``.  A resumed run
writes ``log.interFoam.1``, ``.2``, ...; steps of an earlier log past the start of
the next one were recomputed and are dropped.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

_TIME = re.compile(r"^Time = ([-+0-9.eE]+)\s*$")
_DT = re.compile(r"^deltaT = ([-+0-9.eE]+)\s*$")
_CLOCK = re.compile(r"ClockTime = ([0-9.eE+]+) s")
_START = re.compile(r"^Starting time loop")


@dataclass
class LogState:
    """Incremental parse of one solver log."""

    times: list[float] = field(default_factory=list)
    dts: list[float] = field(default_factory=list)
    clock: float = 0.0
    started: bool = False
    _dt: float = float("nan")
    _partial: str = ""

    def feed(self, text: str) -> None:
        text = self._partial + text
        lines = text.split("\n")
        self._partial = lines.pop()
        for line in lines:
            self.line(line)

    def line(self, line: str) -> None:
        if not self.started:
            self.started = bool(_START.match(line))
            return
        m = _DT.match(line)
        if m:
            self._dt = float(m.group(1))
            return
        m = _TIME.match(line)
        if m:
            self.times.append(float(m.group(1)))
            self.dts.append(self._dt)
            return
        m = _CLOCK.search(line)
        if m:
            self.clock = float(m.group(1))


def parse_log(path: Path) -> LogState:
    state = LogState()
    with open(path, errors="replace") as fh:
        state.feed(fh.read() + "\n")
    return state


def solver_logs(foam_dir: Path) -> list[Path]:
    """``log.interFoam``, ``log.interFoam.1``, ... in run order."""
    logs = [p for p in Path(foam_dir).glob("log.interFoam*")]

    def order(p: Path) -> int:
        suffix = p.name[len("log.interFoam"):].lstrip(".")
        return int(suffix) if suffix.isdigit() else 0
    return sorted(logs, key=order)


def step_statistics(foam_dir: Path) -> dict:
    """Time steps over all (resumed) runs: count, dt min / max / mean, end time, and the sum of
    the logs' final ``ClockTime`` (whole seconds)."""
    states = [parse_log(p) for p in solver_logs(foam_dir)]
    ts, dts = [], []
    for k, s in enumerate(states):
        t, dt = np.array(s.times), np.array(s.dts)
        if k + 1 < len(states) and states[k + 1].times:
            nxt = states[k + 1]
            start = nxt.times[0] - (nxt.dts[0] if np.isfinite(nxt.dts[0]) else 0.0)
            keep = t <= start + 1e-12
            t, dt = t[keep], dt[keep]
        ts.append(t)
        dts.append(dt)
    t = np.concatenate(ts) if ts else np.zeros(0)
    dt = np.concatenate(dts) if dts else np.zeros(0)
    dt = dt[np.isfinite(dt)]
    stats = {"min": float(dt.min()), "max": float(dt.max()), "mean": float(dt.mean())} if len(dt) else \
        {"min": None, "max": None, "mean": None}
    return {"time_steps": int(len(t)), "dt": stats, "end_time": float(t[-1]) if len(t) else 0.0,
            "log_clock_time_s": float(sum(s.clock for s in states))}
