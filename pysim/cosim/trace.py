"""The trace on disk (trace.csv or trace.parquet), written so that it is never torn and never
mixes two runs.

Why so careful: the trace is what a user keeps from a failed run, and a half-written last line
makes pandas reject the whole file or, worse, read a wrong number.

* CSV: each flush appends whole lines with one ``os.write`` loop on a descriptor opened by this
  writer alone; if the disk is full midway, the file is truncated back to the last complete
  line (``ftruncate`` needs no free space) and the error says so.  The numbers are formatted
  by orjson (shortest round-trip strings, like ``repr``, so the file reads back bit-identical):
  0.7 us per row of Fig. 5's 12 columns, against 1.4 for pyarrow's CSV writer and 6.2 for
  per-value ``repr`` (measured side by side on this machine).
* Parquet: a Parquet file is only readable once its footer is written, so each flush goes to
  a complete part file of its own (written beside it and renamed into
  ``trace.parquet.parts/``); at the end the parts are joined into ``trace.parquet`` (written
  beside it and renamed) and removed.  A run killed midway leaves the parts folder, which
  pyarrow/pandas read as one table (``pd.read_parquet("trace.parquet.parts")``).

pyarrow is imported on the first Parquet flush, not at import: a CSV run never pays its
~0.05-0.1 s import.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

FORMATS = ("csv", "parquet", "none")
FILE_NAMES = {"csv": "trace.csv", "parquet": "trace.parquet"}
PARTS_SUFFIX = ".parts"
# Float signals seldom repeat: dictionary encoding and statistics cost a third of the write and
# buy nothing here (2.4 -> 1.6 us per row of Fig. 5's trace, measured).
PARQUET_OPTIONS = {"use_dictionary": False, "write_statistics": False}


class TraceWriteError(OSError):
    """Writing the trace failed (disk full, folder gone, ...); the file ends at a complete line."""


def _disk_problem(exc: OSError, path: Path, kept: int) -> TraceWriteError:
    what = "the disk is full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else exc.strerror
    return TraceWriteError(exc.errno, f"cannot write {path}: {what}; the trace keeps its {kept} complete rows")


def _batch(data: np.ndarray, columns: list[str]) -> Any:
    """Rows of ``data`` as an Arrow record batch, one contiguous float64 column per signal.

    From raw buffers, not ``pa.array``: converting a numpy array makes pyarrow import pandas
    (0.4 s on this machine, measured), which a CLI run would pay on its first flush."""
    import pyarrow as pa

    by_column = np.ascontiguousarray(data.T, dtype=np.float64)
    f64, n = pa.float64(), by_column.shape[1]
    return pa.RecordBatch.from_arrays([pa.Array.from_buffers(f64, n, [None, pa.py_buffer(c)]) for c in by_column],
                                      names=columns)


def _csv_name(name: str) -> str:
    """A header field as CSV (RFC 4180) writes it: quoted when it holds a comma or a quote, as an
    FMI 3.0 array element does (``plant.M[1,2]``)."""
    return '"' + name.replace('"', '""') + '"' if ("," in name or '"' in name) else name


class TraceWriter:
    """Appends rows ``data[written:upto]`` to a CSV file (header written at creation); ``data`` is
    the run's :class:`~pysim.cosim.trace_buffer.TraceBuffer` or any array of its rows."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        # orjson imported now, before the run: imported at the first flush, inside an advance, a
        # SIGTERM landing in its initialization raised there and crashed the process (a
        # segmentation fault in 3 of 5 runs of tests/test_stepwise.py's signal test, measured).
        import orjson  # noqa: F401

        self.path = Path(path)
        self.columns = list(columns)
        self.written = 0
        self.rows_on_disk = 0
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._size = 0
        self._append((",".join(map(_csv_name, columns)) + "\n").encode())

    def _append(self, payload: Any) -> None:
        view = memoryview(payload)
        try:
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
        except OSError as exc:
            os.ftruncate(self._fd, self._size)  # back to the last complete line
            if not self._size:  # the header itself: the writer never started (open_writer removes the file)
                self.close()
            raise _disk_problem(exc, self.path, self.rows_on_disk) from None
        self._size += len(payload)

    @staticmethod
    def _format(rows: np.ndarray) -> bytes:
        """CSV lines of ``rows``: orjson's float formatting (Ryu: the shortest string that reads
        back as the same double, as ``repr``) on the whole chunk at once, JSON brackets turned
        into line breaks.  JSON has no NaN or infinity (orjson writes ``null``), so those values,
        found by numpy, are put back in their place as ``nan``, ``inf`` and ``-inf``."""
        import orjson

        rows = np.ascontiguousarray(rows, dtype=np.float64)
        text = orjson.dumps(rows, option=orjson.OPT_SERIALIZE_NUMPY)[2:-2].replace(b"],[", b"\n") + b"\n"
        bad = rows[~np.isfinite(rows)]
        if bad.size:
            pieces = text.split(b"null")
            names = [b"nan" if np.isnan(x) else (b"inf" if x > 0 else b"-inf") for x in bad.tolist()]
            text = b"".join(p + n for p, n in zip(pieces[:-1], names, strict=True)) + pieces[-1]
        return text

    def flush(self, data: np.ndarray, upto: int) -> None:
        if upto <= self.written:
            return
        self._append(self._format(data[self.written:upto]))
        self.rows_on_disk += upto - self.written
        self.written = upto

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def on_disk(self) -> str | None:
        """The name of the file that holds the trace now (None if it is gone)."""
        return self.path.name if self.path.exists() else None


class ParquetTraceWriter:
    """The same contract as :class:`TraceWriter` for ``trace.parquet`` (see module docstring)."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = Path(path)
        self.parts = self.path.with_name(self.path.name + PARTS_SUFFIX)
        self.columns = list(columns)
        self.written = 0
        self.rows_on_disk = 0
        self.join_error: str | None = None
        self._n_parts = 0
        self._closed = False
        self.path.unlink(missing_ok=True)
        shutil.rmtree(self.parts, ignore_errors=True)
        self.parts.mkdir()
        self._write(np.zeros((0, len(columns))))  # a folder with a run in it always has its trace

    def _write(self, rows: np.ndarray) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        final = self.parts / f"part-{self._n_parts:06d}.parquet"
        partial = self.parts / f".{final.name}.partial"
        try:
            pq.write_table(pa.Table.from_batches([_batch(rows, self.columns)]), partial, **PARQUET_OPTIONS)
            os.replace(partial, final)
        except OSError as exc:
            partial.unlink(missing_ok=True)
            raise _disk_problem(exc, self.parts, self.rows_on_disk) from None
        self._n_parts += 1

    def flush(self, data: np.ndarray, upto: int) -> None:
        if upto <= self.written:
            return
        self._write(data[self.written:upto])
        self.rows_on_disk += upto - self.written
        self.written = upto

    def close(self) -> None:
        """Join the parts into trace.parquet; on failure the parts folder stays (nothing lost) and
        ``join_error`` says why."""
        if self._closed or not self.parts.is_dir():
            return
        self._closed = True  # once: a later try that succeeds would change the file under run.json's feet
        import pyarrow as pa
        import pyarrow.parquet as pq

        partial = self.path.with_name(f".{self.path.name}.partial")
        try:
            parts = sorted(self.parts.glob("part-*.parquet"))
            pq.write_table(pa.concat_tables([pq.read_table(p) for p in parts]), partial, **PARQUET_OPTIONS)
            os.replace(partial, self.path)
        except OSError as exc:
            partial.unlink(missing_ok=True)
            what = "the disk is full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else exc.strerror
            self.join_error = (f"{self.path.name} was not written ({what}): the trace's {self.rows_on_disk} rows "
                               f"stay in {self.parts.name}/, which pandas reads as one table "
                               f"(pd.read_parquet(\"{self.parts}\"))")
            return
        shutil.rmtree(self.parts, ignore_errors=True)

    def on_disk(self) -> str | None:
        """The name of what holds the trace now: trace.parquet, its parts folder, or None."""
        if self.path.exists():
            return self.path.name
        return self.parts.name if self.parts.is_dir() else None


def open_writer(folder: Path, columns: list[str], fmt: str) -> TraceWriter | ParquetTraceWriter:
    """The writer for ``fmt`` ("csv" or "parquet") in a run folder."""
    path = Path(folder) / FILE_NAMES[fmt]
    try:
        return TraceWriter(path, columns) if fmt == "csv" else ParquetTraceWriter(path, columns)
    except OSError:  # a writer that could not start leaves nothing (a full disk before the header)
        path.unlink(missing_ok=True)
        shutil.rmtree(path.with_name(path.name + PARTS_SUFFIX), ignore_errors=True)
        raise
