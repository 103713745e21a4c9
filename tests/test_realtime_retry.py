"""tests/realtime.py's retry: a failure is repeated only with a machine stall as evidence.

The stall is made for real: the monitor processes are stopped (SIGSTOP) for 30 ms and resumed,
so they wake 30 ms late, as when the VM stops them."""

from __future__ import annotations

import os
import signal
import time
import warnings

import pytest

from tests.realtime import MachineStall, monitor, realtime


def stop_the_monitors(seconds: float) -> None:
    mon = monitor()
    for pid in mon.pids:
        os.kill(pid, signal.SIGSTOP)
    time.sleep(seconds)
    for pid in mon.pids:
        os.kill(pid, signal.SIGCONT)


def test_a_failure_during_a_stall_is_repeated_and_reported(tmp_path):
    calls = []

    @realtime(stall_ms=10, attempts=3)
    def flaky(tmp_path):
        calls.append(tmp_path)
        if len(calls) == 1:
            stop_the_monitors(0.03)
            assert False, "missed the deadline"

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        flaky(tmp_path=tmp_path)
    assert len(calls) == 2 and calls[1] == tmp_path / "attempt2" and calls[1].is_dir()
    stalls = [w for w in seen if issubclass(w.category, MachineStall)]
    assert len(stalls) == 1 and "missed the deadline" in str(stalls[0].message) and "the machine stopped" in str(stalls[0].message)


def test_a_failure_without_a_stall_fails_at_once(tmp_path):
    calls = []
    monitor()
    time.sleep(0.1)  # the monitors' start is behind us

    @realtime(stall_ms=40, attempts=3)
    def broken(tmp_path):
        calls.append(1)
        raise ValueError("wrong answer")

    with pytest.raises(ValueError, match="wrong answer") as info:
        broken(tmp_path=tmp_path)
    assert calls == [1]
    assert any("so the failure is the test's own" in n for n in info.value.__notes__)


def test_stalls_in_every_attempt_fail_with_all_reasons(tmp_path):
    @realtime(stall_ms=10, attempts=2)
    def always(tmp_path):
        stop_the_monitors(0.03)
        pytest.fail("link lost")

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        with pytest.raises(pytest.fail.Exception) as info:
            always(tmp_path=tmp_path)
    notes = info.value.__notes__
    assert any("earlier attempt repeated after a machine stall: attempt 1" in n for n in notes)
    assert any("all 2 attempts failed during machine stalls" in n for n in notes)
