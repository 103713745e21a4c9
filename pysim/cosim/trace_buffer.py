"""The trace in memory: preallocated chunks of rows, allocated as the run reaches them.

Why chunks rather than one array of the whole run: a run's array was allocated for its planned
length at the start, so a long soak run (an hour at 500 Hz is 1.8 million rows) took all its
memory before its first tick, and a run that failed early had allocated it for nothing.  A chunk
is allocated when the run reaches it, with its time column already filled; the loops (Python or
native) record row k straight into its chunk, and a flush writes the rows since the last one.

A buffer slices like the array it stands for: ``buffer[a:b]`` is rows a..b-1, a view when they lie
in one chunk, else a copy joining the pieces; :meth:`rows` is the same with bounds.
"""

from __future__ import annotations

import numpy as np

# 4096 rows of Fig. 5's 12 columns are 384 KiB: one allocation per ~8 s simulated at 2 ms, and
# a chunk ends seldom enough that the loops' extra checkpoint costs nothing measurable.
CHUNK_ROWS = 4096
# A run whose whole trace takes at most this much is one chunk, allocated at the start: the
# trace is then read back as a view, where joining the chunks of a 50 s Fig. 6 run (25,001 rows
# of 12 columns, 2.4 MB in 7 chunks) copied it once more at the end, ~0.4 ms of a batch run
# (measured); a failed run has allocated at most this much for nothing.
WHOLE_RUN_BYTES = 4 * 2**20


class TraceBuffer:
    """Rows 0..n_rows-1 of ``columns`` (time first, t_k = k * h), in chunks of ``chunk_rows``
    (by default one chunk if the whole trace fits in WHOLE_RUN_BYTES, else CHUNK_ROWS)."""

    def __init__(self, columns: list[str], n_rows: int, h: float, chunk_rows: int | None = None) -> None:
        if chunk_rows is None:
            whole = 0 < n_rows * len(columns) * 8 <= WHOLE_RUN_BYTES
            chunk_rows = n_rows if whole else CHUNK_ROWS
        if chunk_rows < 1:
            raise ValueError(f"chunk_rows must be at least 1, not {chunk_rows}")
        self.columns = list(columns)
        self.n_rows, self.h, self.chunk_rows = n_rows, h, chunk_rows
        self.chunks: list[np.ndarray] = []
        self.next_chunk()

    @property
    def current(self) -> np.ndarray:
        """The newest chunk (C-contiguous float64, rows ``row0`` ..)."""
        return self.chunks[-1]

    @property
    def row0(self) -> int:
        """The index of the newest chunk's first row."""
        return (len(self.chunks) - 1) * self.chunk_rows

    @property
    def last_row(self) -> int:
        """The index of the newest chunk's last row: a loop calls :meth:`next_chunk` after it."""
        return self.allocated - 1

    @property
    def allocated(self) -> int:
        """Rows held by the chunks so far (recorded or not)."""
        return self.row0 + len(self.current)

    def next_chunk(self) -> np.ndarray:
        """Allocate the chunk after the newest one, its time column filled as ``k * h``."""
        row0 = len(self.chunks) * self.chunk_rows
        n = min(self.chunk_rows, self.n_rows - row0)
        if n <= 0:
            raise IndexError(f"the trace has {self.n_rows} rows; there is no chunk after row {self.n_rows - 1}")
        chunk = np.empty((n, len(self.columns)))
        chunk[:, 0] = np.arange(row0, row0 + n) * self.h  # the same bits as np.arange(n_rows) * h
        self.chunks.append(chunk)
        return chunk

    def rows(self, a: int, b: int) -> np.ndarray:
        """Rows a..b-1 (within the allocated chunks): a view of one chunk, or a joined copy."""
        c = self.chunk_rows
        if not 0 <= a <= b <= self.allocated:
            raise IndexError(f"rows {a}..{b - 1} are not all allocated (chunks cover 0..{self.last_row})")
        if b - a == 0:
            return self.chunks[0][:0]
        first, last = a // c, (b - 1) // c
        if first == last:
            return self.chunks[first][a - first * c:b - first * c]
        pieces = [self.chunks[first][a - first * c:]] + self.chunks[first + 1:last] + \
            [self.chunks[last][:b - last * c]]
        return np.concatenate(pieces)

    def __getitem__(self, index: slice) -> np.ndarray:
        if not isinstance(index, slice) or index.step not in (None, 1):
            raise TypeError("a TraceBuffer takes row slices buffer[a:b] only")
        a, b, _ = index.indices(self.allocated)
        return self.rows(a, max(a, b))
