"""When a loop flushes the trace, reports progress and moves to the next trace chunk: one schedule
for every loop of the master.

Why one class: the Python loop and the native core's loops all flush every ~1 s of simulated
time, report progress every N ticks (the flush first) and start a new chunk of the trace buffer
after the last row of the current one; copies of that bookkeeping could drift.  A loop keeps one
comparison per tick (``if k >= checkpoints.next``) and calls :meth:`reach` only when something is
due, so the hot path gets no extra call; after it, the loop records into ``buffer.current``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pysim.cosim.trace_buffer import TraceBuffer

Flush = Callable[[TraceBuffer, int, list[str]], None]


class Checkpoints:
    """The flush, progress and chunk points of a run of ``n`` ticks over the trace ``buffer``."""

    def __init__(self, n: int, buffer: TraceBuffer, flush: Flush | None, flush_every: int,
                 progress: Callable[[int, int], None] | None, progress_every: int) -> None:
        self.n, self.buffer = n, buffer
        self.flush, self.flush_every = flush, flush_every
        # Without a flush (a run that writes no trace as it goes, e.g. a batch run) the loop need not
        # stop every flush_every ticks: 50 s at 2 ms was 56 stretches instead of 7 (measured).
        self.next_flush = flush_every if flush is not None else math.inf
        self.progress, self.progress_every = progress, progress_every
        self.next_progress = progress_every if progress is not None else math.inf
        self._chunk_after(0)  # row 0 is recorded before the loop: it may have filled the first chunk
        self.next = min(self.next_flush, self.next_progress, buffer.last_row)

    def _chunk_after(self, k: int) -> None:
        """Row ``k`` is recorded: start the next chunk if it was the current one's last row."""
        if k >= self.buffer.last_row and k < self.n:
            self.buffer.next_chunk()

    def reach(self, k: int) -> int:
        """Do what is due once tick ``k`` is recorded (the flush first); return the next point."""
        buffer = self.buffer
        if k >= self.next_flush:
            if self.flush is not None:
                self.flush(buffer, k + 1, buffer.columns)
            self.next_flush += self.flush_every
        if k >= self.next_progress:
            self.progress(k, self.n)
            self.next_progress += self.progress_every
        self._chunk_after(k)
        self.next = min(self.next_flush, self.next_progress, buffer.last_row)
        return self.next

    def finish(self) -> None:
        """The last progress report (the loop ran to the end)."""
        if self.progress is not None:
            self.progress(self.n, self.n)
