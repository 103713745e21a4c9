"""tests/machine_stops.py, the stand-in for a shared VM's stops, does stop the machine: a SCHED_FIFO 10
sleeper (the virtual bench's priority) wakes late by about a stop, and the spinners are gone after."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys

import pytest

from tests.machine_stops import start_stops, stop_stops, windows

pytestmark = pytest.mark.realtime

SLEEPER = """
import os, time
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
late, end = 0.0, time.monotonic() + 1.0
while (t := time.monotonic()) < end:
    time.sleep(0.001)
    late = max(late, time.monotonic() - t - 0.001)
print(late * 1000)
"""


def test_windows_are_the_same_for_each_cpu_and_within_bounds():
    a = list(itertools.islice(windows(0.1, 5, 9, 100.0, seed=3), 200))
    assert a == list(itertools.islice(windows(0.1, 5, 9, 100.0, seed=3), 200))
    starts = [100.0] + [w[0] for w in a]
    assert all(0.05 <= b - s <= 0.15 for s, b in itertools.pairwise(starts))
    assert all(0.005 <= b - s <= 0.009 for s, b in a)


@pytest.mark.skipif(os.geteuid() != 0, reason="machine stops need SCHED_FIFO 99: root")
def test_a_stop_delays_a_realtime_sleeper_and_ends_with_its_spinners():
    pids = start_stops(every=0.1, lo_ms=8, hi_ms=8, seed=1)
    try:
        out = subprocess.run([sys.executable, "-c", SLEEPER], capture_output=True, text=True, timeout=30, check=True)
    finally:
        stop_stops(pids)
    late_ms = float(out.stdout)
    assert 6.0 < late_ms < 100.0, late_ms  # an 8 ms stop, less the sleep it overlapped (at most 1 ms and a wake-up)
    for pid in pids:
        assert not os.path.exists(f"/proc/{pid}"), f"spinner {pid} still there"
