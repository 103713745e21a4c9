"""When a loop flushes the trace and reports progress: one schedule for every loop of the master.

Why one class: the Python loop and the native core's three loops all flush every ~1 s of simulated
time and report progress every N ticks, flush first; four copies of that bookkeeping could drift.
A loop keeps one comparison per tick (``if k >= checkpoints.next``) and calls :meth:`reach` only
when something is due, so the hot path gets no extra call.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


class Checkpoints:
    """The flush and progress points of a run of ``n`` ticks over the trace array ``data``."""

    def __init__(self, n: int, data: np.ndarray, columns: list[str],
                 flush: Callable[[np.ndarray, int, list[str]], None] | None, flush_every: int,
                 progress: Callable[[int, int], None] | None, progress_every: int) -> None:
        self.n, self.data, self.columns = n, data, columns
        self.flush, self.flush_every, self.next_flush = flush, flush_every, flush_every
        self.progress, self.progress_every = progress, progress_every
        self.next_progress = progress_every if progress is not None else math.inf
        self.next = min(self.next_flush, self.next_progress)

    def reach(self, k: int) -> int:
        """Do what is due once tick ``k`` is recorded (the flush first); return the next point."""
        if k >= self.next_flush:
            if self.flush is not None:
                self.flush(self.data, k + 1, self.columns)
            self.next_flush += self.flush_every
        if k >= self.next_progress:
            self.progress(k, self.n)
            self.next_progress += self.progress_every
        self.next = min(self.next_flush, self.next_progress)
        return self.next

    def finish(self) -> None:
        """The last progress report (the loop ran to the end)."""
        if self.progress is not None:
            self.progress(self.n, self.n)
