"""The in-memory trace: chunks allocated as the run reaches them, read back as one table."""

from __future__ import annotations

import numpy as np
import pytest

from pysim.cosim.trace_buffer import TraceBuffer


def filled(n_rows: int, chunk_rows: int, h: float = 0.002) -> tuple[TraceBuffer, np.ndarray]:
    """A buffer with every row written as a loop would (row k into the chunk holding it)."""
    buf = TraceBuffer(["time", "a", "b"], n_rows, h, chunk_rows)
    for k in range(n_rows):
        if k > buf.last_row:
            buf.next_chunk()
        buf.current[k - buf.row0, 1:] = (k, -k)
    ref = np.column_stack([np.arange(n_rows) * h, np.arange(n_rows), -np.arange(n_rows)]).astype(float)
    return buf, ref


@pytest.mark.parametrize("chunk_rows", [1, 7, 100, 4096])
def test_rows_read_back_bit_for_bit_across_chunks(chunk_rows):
    buf, ref = filled(1001, chunk_rows)
    assert buf.rows(0, 1001).tobytes() == ref.tobytes()  # the time column too: k * h, as np.arange(n) * h
    for a, b in [(0, 0), (0, 1), (5, 9), (6, 8), (99, 203), (1000, 1001), (0, 1001)]:
        assert np.array_equal(buf[a:b], ref[a:b]), (a, b)
    assert len(buf.chunks) == -(-1001 // chunk_rows)
    assert sum(len(c) for c in buf.chunks) == 1001  # the last chunk is cut to the planned rows


def test_chunks_are_allocated_only_as_the_run_reaches_them():
    buf = TraceBuffer(["time", "x"], 1_800_001, 0.002)  # an hour at 500 Hz
    assert len(buf.chunks) == 1 and buf.current.nbytes == 4096 * 2 * 8
    assert buf.current.flags.c_contiguous and buf.current.dtype == np.float64  # what the native core needs


def test_reading_rows_not_yet_allocated_and_going_past_the_end_are_errors():
    buf = TraceBuffer(["time", "x"], 10, 0.1, 4)
    with pytest.raises(IndexError, match="not all allocated"):
        buf.rows(0, 5)
    buf.next_chunk()
    buf.next_chunk()
    assert buf.last_row == 9
    with pytest.raises(IndexError, match="no chunk after row 9"):
        buf.next_chunk()
    with pytest.raises(TypeError, match="row slices"):
        buf[3]
    with pytest.raises(ValueError, match="at least 1"):
        TraceBuffer(["time"], 10, 0.1, 0)


def test_a_short_run_is_one_chunk_read_back_without_a_copy():
    """Fig. 6's 50 s (25,001 rows of 12 columns, 2.4 MB) fits WHOLE_RUN_BYTES: one chunk, and the
    rows are a view of it, with the same time column as the chunked buffer's."""
    short = TraceBuffer([f"c{j}" for j in range(12)], 25_001, 0.002)
    assert len(short.chunks) == 1 and short.last_row == 25_000
    whole = short.rows(0, 25_001)
    assert np.shares_memory(whole, short.current)
    chunked = TraceBuffer([f"c{j}" for j in range(12)], 25_001, 0.002, 4096)
    while chunked.last_row < 25_000:
        chunked.next_chunk()
    assert whole[:, 0].tobytes() == chunked.rows(0, 25_001)[:, 0].tobytes()
