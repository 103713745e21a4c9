"""trace.csv, written so that it is never torn and never mixes two runs.

Why so careful: the trace is what a user keeps from a failed run, and a half-written last line
makes pandas reject the whole file or, worse, read a wrong number.  Each flush appends whole
lines with one ``os.write`` loop on a descriptor opened by this writer alone; if the disk is
full midway, the file is truncated back to the last complete line (``ftruncate`` needs no free
space) and the error says so.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np


class TraceWriteError(OSError):
    """Writing trace.csv failed (disk full, folder gone, ...); the file ends at a complete line."""


class TraceWriter:
    """Appends rows ``data[written:upto]`` to a CSV file (header written at creation)."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = Path(path)
        self.written = 0
        self.rows_on_disk = 0
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._size = 0
        self._append((",".join(columns) + "\n").encode())

    def _append(self, payload: bytes) -> None:
        view = memoryview(payload)
        try:
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
        except OSError as exc:
            os.ftruncate(self._fd, self._size)  # back to the last complete line
            what = "the disk is full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else exc.strerror
            raise TraceWriteError(exc.errno, f"cannot write {self.path}: {what}; the trace keeps its "
                                             f"{self.rows_on_disk} complete rows") from None
        self._size += len(payload)

    def flush(self, data: np.ndarray, upto: int) -> None:
        if upto <= self.written:
            return
        # repr is the shortest string that round-trips, so the CSV is exact.
        chunk = data[self.written:upto].tolist()
        self._append("".join(",".join(map(repr, row)) + "\n" for row in chunk).encode())
        self.rows_on_disk += upto - self.written
        self.written = upto

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
