"""The 2 ms device clock in plain Python: sleep until shortly before the deadline, then spin.

Why spin: sleep alone overshoots by up to 2.8 ms at p99.9 on this machine (issue 7's table),
sleep-then-spin held p99.9 at 212 us. The sleep phase is spent in ``idle(timeout)`` so the bench
reads the host's bytes as they arrive, not once per tick.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


class Pacer:
    """Fixed deadlines every ``period`` from the start; a wake-up later than a whole period is an
    overrun: counted, and the deadlines re-anchor to now (the device does not try to catch up)."""

    def __init__(self, period: float, spin: float) -> None:
        self.period = period
        self.spin = spin
        self.deadline = time.monotonic() + period
        self.errors: list[float] = []  # wake-up minus deadline [s], one per tick
        self.overruns = 0

    def wait(self, idle: Callable[[float], None]) -> float:
        """Until the next deadline; returns the wake-up time."""
        while True:
            remaining = self.deadline - time.monotonic() - self.spin
            if remaining <= 0:
                break
            idle(remaining)
        while (now := time.monotonic()) < self.deadline:
            pass
        err = now - self.deadline
        self.errors.append(err)
        if err > self.period:
            self.overruns += 1
            self.deadline = now + self.period
        else:
            self.deadline += self.period
        return now

    def stats(self) -> dict[str, float]:
        """Period error in microseconds (p50, p99, p99.9, max) and counts."""
        return {**summary_us(self.errors), "overruns": self.overruns}


def summary_us(seconds: list[float]) -> dict[str, float]:
    """Count, p50, p99, p99.9 and max of durations given in seconds, in microseconds."""
    e = np.asarray(seconds) * 1e6
    if e.size == 0:
        return {"ticks": 0}
    p = np.percentile(e, [50, 99, 99.9])
    return {"ticks": int(e.size), "p50_us": float(p[0]), "p99_us": float(p[1]), "p999_us": float(p[2]), "max_us": float(e.max())}
