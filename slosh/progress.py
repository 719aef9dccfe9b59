"""Progress reporting for long runs: a bar on a terminal, plain log lines otherwise.

Solvers call ``progress(t, step, info)`` on a schedule; this module decides how
to show it.  Library code never prints: the bar writes to stderr only when the
CLI created it for an interactive terminal.
"""
from __future__ import annotations

import logging
import sys
import time

log = logging.getLogger("slosh.progress")


class Progress:
    def __init__(self, duration: float, stream=None, min_interval: float = 0.5):
        self.duration = duration
        self.stream = stream
        self.start = time.perf_counter()
        self.last = -1e9
        self.min_interval = min_interval if stream else 10.0

    def __call__(self, t: float, step: int, info: str = "") -> None:
        now = time.perf_counter()
        if now - self.last < self.min_interval and t < self.duration:
            return
        self.last = now
        elapsed = now - self.start
        frac = min(max(t / self.duration, 0.0), 1.0) if self.duration > 0 else 1.0
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        rate = step / elapsed if elapsed > 0 else 0.0
        if self.stream is not None:
            bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
            self.stream.write(f"\r[{bar}] t={t:.3f}/{self.duration:g} s  {rate:.1f} steps/s  ETA {eta:.0f} s {info}   ")
            if frac >= 1:
                self.stream.write("\n")
            self.stream.flush()
        else:
            log.info("t = %.3f / %g s, step %d, %.1f steps/s, ETA %.0f s %s", t, self.duration, step, rate, eta, info)


def make_progress(duration: float) -> Progress:
    return Progress(duration, stream=sys.stderr if sys.stderr.isatty() else None)
