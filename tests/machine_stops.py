"""A stand-in for a shared VM's stops, to try the real-time tests against them on a quieter machine.

Why: a shared VM stops for 6-12 ms several times a second (its hypervisor runs other guests), and a
quieter machine may show no such stop, so there a test says nothing of how it stands them. A stop
halts every CPU at once; so does this: on each CPU a SCHED_FIFO 99 process (above the virtual
bench's 10, the emulator's 10 and the host's 5) spins through the same windows, at random times
(``every`` s apart on average, uniformly 0.5-1.5x that) and of random length (``ms`` = lo-hi). The
stand-ins then see what they see on a shared VM: under ``--every 0.2 --ms 5-9`` the virtual bench
logs "7.0-9.8 ms late", and the disconnect test on a 6 ms link timeout fails all 5 attempts. Linux's
RT throttling (95%) bounds what a spinner can take.

    python -m tests.machine_stops --every 0.2 --ms 5-9 -- .venv/bin/python -m pytest tests/test_hil_bridge.py

Needs root (SCHED_FIFO); the command runs at the caller's priority, and the stops end with it.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator


def windows(every: float, lo_ms: float, hi_ms: float, start: float, seed: int) -> Iterator[tuple[float, float]]:
    """The stops' (start, end) on the monotonic clock, without end: the same for every CPU's
    spinner, as each draws them from the same seed."""
    rng = random.Random(seed)
    t = start
    while True:
        t += rng.uniform(0.5, 1.5) * every
        yield t, t + rng.uniform(lo_ms, hi_ms) / 1000.0


def spin_through(stops: Iterable[tuple[float, float]], cpu: int) -> None:
    """One CPU's spinner (a forked child): sleeps to each window, then takes the CPU until its end."""
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
    for a, b in stops:
        while (left := a - time.monotonic()) > 0:
            time.sleep(left)
        while time.monotonic() < b:
            pass


def start_stops(every: float, lo_ms: float, hi_ms: float, seed: int = 1) -> list[int]:
    """Forks one spinner per CPU, stopping until ``stop_stops``; returns their pids."""
    if os.geteuid() != 0:
        raise PermissionError("machine stops need SCHED_FIFO 99: run as root")
    start = time.monotonic() + 0.2
    pids = []
    for cpu in sorted(os.sched_getaffinity(0)):
        pid = os.fork()
        if pid == 0:
            try:
                spin_through(windows(every, lo_ms, hi_ms, start, seed), cpu)
            finally:
                os._exit(0)
        pids.append(pid)
    return pids


def stop_stops(pids: list[int]) -> None:
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):
            pass


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.machine_stops", description=__doc__.split("\n\n")[0])
    ap.add_argument("--every", type=float, default=0.2, help="mean seconds between stops (default 0.2)")
    ap.add_argument("--ms", default="5-9", help="a stop's length in ms, lo-hi (default 5-9)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("command", nargs=argparse.REMAINDER, help="-- the command to run under the stops")
    a = ap.parse_args(argv)
    command = a.command[1:] if a.command[:1] == ["--"] else a.command
    if not command:
        ap.error("no command: put it after --")
    lo, _, hi = a.ms.partition("-")
    pids = start_stops(a.every, float(lo), float(hi or lo), a.seed)
    try:
        return subprocess.call(command)
    finally:
        stop_stops(pids)


if __name__ == "__main__":
    sys.exit(main())
