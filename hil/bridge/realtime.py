"""SCHED_FIFO for the host process while a HIL run is on, if permitted.

Why: the host must answer every telemetry frame within 1 ms on a machine that runs other work;
under the default scheduler a busy machine delays the loop by several ms (measured on this
2-core machine at load 4: host latency p99.9 2.6 ms). The priority (default 5) stays below the
virtual bench's (10): the device is the clock. It is given back at the end of the run, since the
same process may go on (a batch, a notebook). Linux's RT throttling (95%) keeps the machine usable.
"""

from __future__ import annotations

import gc
import os


def enter(priority: int, log: list[str]) -> tuple[int, int] | None:
    """Switch to SCHED_FIFO ``priority``; returns what to restore (None: nothing changed).

    Also stops the garbage collector for the run (after one collection, the survivors frozen):
    a full collection in a process holding many objects took 55 ms (measured, in a pytest
    process), 27 ticks. The loop allocates no cycles (frames and messages are freed by
    reference counting), so nothing accumulates; the collector is back on at the end."""
    gc.collect()
    gc.freeze()
    gc.disable()
    if priority <= 0:
        return None
    try:
        before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError, AttributeError) as exc:
        log.append(f"realtime priority not available ({exc}): host latency will follow the machine's load")
        return None
    log.append(f"host process at SCHED_FIFO {priority} for the run")
    return before


def leave(saved: tuple[int, int] | None, log: list[str]) -> None:
    gc.enable()
    gc.unfreeze()
    if saved is None:
        return
    try:
        os.sched_setscheduler(0, saved[0], os.sched_param(saved[1]))
    except (PermissionError, OSError) as exc:  # pragma: no cover - giving up a priority is always allowed
        log.append(f"could not restore the scheduler: {exc}")
