"""tests/realtime.py's retry: a failure is repeated only with the stand-in device's word for a stop.

The evidence is made for real: a virtual bench is stopped (SIGSTOP) for 40 ms and resumed, so that
its own pacer wakes 40 ms late and its STATS line says so, as when the machine stops it."""

from __future__ import annotations

import os
import signal
import time
import warnings
from pathlib import Path

import pytest

from hil.virtual_bench import spawn
from tests.realtime import MachineStall, lateness_since, realtime

pytestmark = pytest.mark.realtime


def bench_stopped_for(folder: Path, seconds: float) -> None:
    """A real virtual bench, run 0.3 s with a stop of ``seconds`` in it, its log in ``folder``."""
    b = spawn(log_path=folder / "bench.log")
    time.sleep(0.1)
    if seconds:
        os.kill(b.proc.pid, signal.SIGSTOP)
        time.sleep(seconds)
        os.kill(b.proc.pid, signal.SIGCONT)
    time.sleep(0.2)
    assert b.stop() == 0


def test_the_bench_reports_its_own_stop(fmu_dir, tmp_path):
    bench_stopped_for(tmp_path, 0.04)
    late, where = lateness_since(tmp_path, {})
    assert 37 <= late < 200 and where == "bench.log"  # the stop less what was left of the tick it fell in
    assert lateness_since(tmp_path, {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()}) is None  # nothing new


def test_a_failure_during_a_stall_is_repeated_and_reported(fmu_dir, tmp_path):
    calls = []

    @realtime(stall_ms=20, attempts=3)
    def flaky(tmp_path):
        calls.append(tmp_path)
        if len(calls) == 1:
            bench_stopped_for(tmp_path, 0.04)
            raise AssertionError("missed the deadline")

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        flaky(tmp_path=tmp_path)
    assert len(calls) == 2 and calls[1] == tmp_path / "attempt2" and calls[1].is_dir()
    stalls = [w for w in seen if issubclass(w.category, MachineStall)]
    assert len(stalls) == 1 and "missed the deadline" in str(stalls[0].message) and "ms late: bench.log" in str(stalls[0].message)


def test_a_failure_without_a_stall_fails_at_once(fmu_dir, tmp_path):
    calls = []

    @realtime(stall_ms=30, attempts=3)
    def broken(tmp_path):
        calls.append(1)
        bench_stopped_for(tmp_path, 0.0)
        raise ValueError("wrong answer")

    with pytest.raises(ValueError, match="wrong answer") as info:
        broken(tmp_path=tmp_path)
    assert calls == [1]
    assert any("so the failure is the test's own" in n and "bench.log" in n for n in info.value.__notes__)


def test_stalls_in_every_attempt_fail_with_all_reasons(fmu_dir, tmp_path):
    @realtime(stall_ms=20, attempts=2)
    def always(tmp_path):
        bench_stopped_for(tmp_path, 0.04)
        pytest.fail("link lost")

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        with pytest.raises(pytest.fail.Exception) as info:
            always(tmp_path=tmp_path)
    notes = info.value.__notes__
    assert any("earlier attempt repeated after a machine stall: attempt 1" in n for n in notes)
    assert any("all 2 attempts failed during machine stalls" in n for n in notes)
