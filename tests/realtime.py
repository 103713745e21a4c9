"""Real-time tests on a machine that sometimes stops: a stall monitor, and a retry that needs its evidence.

Why: the HIL tests run a 2 ms device clock against a host on a shared 2-core VM. The VM itself
stops now and then: a process at SCHED_FIFO 50, above every process of the tests, pinned to one
CPU and waking every 1 ms, saw gaps of up to 8 ms in 14 s here (hypervisor preemption), and the
kernel logged "sched: RT throttling activated" during a CI run (a CPU's real-time tasks are then
frozen for up to 50 ms of each second). A stall longer than what a test's limits allow (a 10 ms
firmware watchdog, a 20 ms link timeout) ends the run as the product must end it, and says
nothing about the code under test.

So a test marked ``@realtime(stall_ms=...)`` is repeated, up to ``attempts`` times in all, only when
an attempt failed *and* the monitor saw the machine stall for at least ``stall_ms`` during it.
A failure without such a stall fails at once; every repeat is reported as a warning naming the
stall and the failure (so CI's summary shows it); a failure in the last attempt fails with the
earlier attempts' reasons attached. A test that fails for a reason of its own fails in every
attempt, stall or not.

The monitor: one process per CPU, pinned, at SCHED_FIFO 50 where permitted (else at normal
priority, where a "stall" is also ordinary load: then more attempts are repeated, never fewer
failures seen). Each prints the end time (CLOCK_MONOTONIC, shared by all processes) and length
of every wake-up more than 2 ms late. Run alone, it is ``python tests/realtime.py CPU``.
"""

from __future__ import annotations

import atexit
import functools
import os
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path

SLEEP_S = 0.001
REPORT_S = 0.002  # a wake-up this much later than asked is a stall worth recording
PRIORITY = 50


class MachineStall(UserWarning):
    """A real-time test's attempt failed while the machine was stopped; the test was repeated."""


class StallMonitor:
    """The per-CPU monitor processes, started on first use and ended with the test session."""

    def __init__(self) -> None:
        self.pids: list[int] = []
        self._stalls: list[tuple[float, float, int]] = []  # (end time, length [s], cpu)
        self._lock = threading.Lock()
        self._procs: list[subprocess.Popen] = []
        self.priority_note = ""
        for cpu in sorted(os.sched_getaffinity(0)):
            p = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), str(cpu)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            self._procs.append(p)
            self.pids.append(p.pid)
            threading.Thread(target=self._read, args=(p, cpu), daemon=True).start()
        for p in self._procs:  # each says once how it runs: the monitor is measuring only after that
            line = p.stderr.readline().strip()
            if "normal priority" in line:
                self.priority_note = line
        atexit.register(self.close)

    def _read(self, proc: subprocess.Popen, cpu: int) -> None:
        for line in proc.stdout:
            end, length = map(float, line.split())
            with self._lock:
                self._stalls.append((end, length, cpu))

    def worst(self, t0: float, t1: float) -> tuple[float, int] | None:
        """The longest stall [s] that ended within [t0, t1], and its CPU."""
        time.sleep(3 * SLEEP_S)  # a stall that ended at t1 is reported by its next wake-up
        with self._lock:
            seen = [(length, cpu) for end, length, cpu in self._stalls if t0 <= end <= t1 + 0.05]
        return max(seen) if seen else None

    def close(self) -> None:
        for p in self._procs:
            p.terminate()
        for p in self._procs:
            p.wait(5)
        self._procs.clear()


_monitor: StallMonitor | None = None


def monitor() -> StallMonitor:
    global _monitor
    if _monitor is None:
        _monitor = StallMonitor()
    return _monitor


def realtime(stall_ms: float = 5.0, attempts: int = 3) -> Callable:
    """Repeat the test when an attempt failed during a machine stall of ``stall_ms`` or more (see the
    module's docstring). ``stall_ms``: the shortest stop of the machine that can break the test's
    own limits. Each repeat gets a fresh ``tmp_path`` (a subfolder), so nothing of an earlier
    attempt is read again."""

    import pytest  # here, not at the top: the monitor processes run this file and need no pytest

    def wrap(test: Callable) -> Callable:
        @functools.wraps(test)
        def run(*args, **kwargs):
            mon = monitor()
            reasons: list[str] = []
            for attempt in range(1, attempts + 1):
                if attempt > 1 and "tmp_path" in kwargs:
                    kwargs["tmp_path"] = kwargs["tmp_path"] / f"attempt{attempt}"
                    kwargs["tmp_path"].mkdir()
                t0 = time.monotonic()
                try:
                    return test(*args, **kwargs)
                except (Exception, pytest.fail.Exception) as e:
                    stall = mon.worst(t0, time.monotonic())
                    what = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"[:300]
                    for r in reasons:
                        e.add_note(f"earlier attempt repeated after a machine stall: {r}")
                    if stall is None or stall[0] * 1e3 < stall_ms:
                        seen = "no stall" if stall is None else f"its longest stall {stall[0] * 1e3:.1f} ms"
                        e.add_note(f"attempt {attempt} of {attempts}: {seen} (limit {stall_ms:g} ms), so the failure is the test's own {mon.priority_note}".rstrip())
                        raise
                    reason = f"attempt {attempt}: {what} (the machine stopped {stall[0] * 1e3:.1f} ms on CPU {stall[1]})"
                    if attempt == attempts:
                        e.add_note(f"all {attempts} attempts failed during machine stalls of {stall_ms:g} ms or more; the last: {reason}")
                        raise
                    reasons.append(reason)
                    warnings.warn(MachineStall(f"{test.__name__} repeated: {reason}"), stacklevel=1)

        return run

    return wrap


def _monitor_main(cpu: int) -> None:
    """Pinned to ``cpu``; print every late wake-up until the parent (the test session) is gone."""
    os.sched_setaffinity(0, {cpu})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
        print(f"cpu {cpu}: SCHED_FIFO {PRIORITY}", file=sys.stderr, flush=True)
    except (PermissionError, OSError) as e:
        print(f"(the stall monitor runs at normal priority: {e})", file=sys.stderr, flush=True)
    parent = os.getppid()
    last = time.monotonic()
    checked = last
    while True:
        time.sleep(SLEEP_S)
        now = time.monotonic()
        late = now - last - SLEEP_S
        if late > REPORT_S:
            print(f"{now:.6f} {late:.6f}", flush=True)
        last = now
        if now - checked > 1.0:
            checked = now
            if os.getppid() != parent:
                return


if __name__ == "__main__":
    _monitor_main(int(sys.argv[1]))
