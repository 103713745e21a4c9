"""A stall of the host, told apart from the link's and the device's faults when a run ends.

Why: a 100 ms stop of the host process ended a run as "20 consecutive missed ticks", which
reads like a bad link or a slow device, while the figures said otherwise: the telemetry had
waited 100 ms in the OS buffer (its arrival against the earliest arrival the device's stamps
allow, :class:`hil.bridge.timing.ArrivalClock`), and the frames read after it showed the device's
watchdog trip. Both come from what the bridge already keeps (timing.csv's rows, the telemetry
not yet consumed), so the error can say who stalled, and what the device did and when.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hil.protocol import Status, Telemetry

from .timing import TimingLog

STALL_PERIODS = 2  # a frame that waited this many periods to be read: the host was not reading, it stalled
AGE_SATURATED = 0xFFFF  # the device's command age saturates at 65535 us
ADVICE = ("The host must read and answer every tick within the deadline: a stop of this process (a debugger, SIGSTOP, "
          "a VM pause, swapping) or other work on its CPU does this; run it again on a quiet machine")


def _since(stamp_us: int, origin_us: int) -> float:
    """Seconds from ``origin_us`` to ``stamp_us`` on the device's 32-bit microsecond clock (it wraps)."""
    return ((stamp_us - origin_us) % 2**32) * 1e-6


def _age(us: int) -> str:
    return f"over {AGE_SATURATED // 1000} ms" if us >= AGE_SATURATED else f"{us / 1e3:.1f} ms"


def host_stall(log: TimingLog, recent: int, period: float, armed_us: int, watchdog_ticks: int,
               later: Sequence[Telemetry]) -> str | None:
    """What the last ``recent`` rows say about a host stall, with the device's view from the
    telemetry read after them (``later``, oldest first); None if no frame of those rows waited
    ``STALL_PERIODS`` periods or more. ``armed_us``: the device's stamp of the first armed tick."""
    lo = max(0, log.n - recent)
    arrival, earliest = log.column("arrival_s")[lo:], log.column("earliest_arrival_s")[lo:]
    wait = arrival - earliest
    if not np.isfinite(wait).any() or np.nanmax(wait) < STALL_PERIODS * period:
        return None
    i = int(np.nanargmax(wait))
    tick, stamp = int(log.column("device_tick")[lo + i]), int(log.column("device_time_us")[lo + i])
    text = (f"this host process stalled: the telemetry of device tick {tick} ({_since(stamp, armed_us):.3f} s after ARM "
            f"on the device's clock) waited {wait[i] * 1e3:.0f} ms to be read, with the frames the device sent meanwhile, "
            "too late to answer (timing.json: host_wait_bound)")
    limit = f"its limit is {watchdog_ticks} periods, {watchdog_ticks * period * 1e3:.0f} ms"
    trip = next((m for m in later if m.status & Status.WATCHDOG), None)
    if trip is not None:
        when = _since(trip.timestamp_us, armed_us)
        return (text + f"; meanwhile the device's watchdog tripped at its tick {trip.tick} ({when:.3f} s after ARM, the "
                f"last command it applied {_age(trip.last_cmd_age_us)} old; {limit}) and it went to SAFE, legs straight. "
                f"{ADVICE}")
    last = later[-1] if later else None
    seen = (f"; the device's watchdog had not tripped by its tick {last.tick} (the last command it applied "
            f"{_age(last.last_cmd_age_us)} old; {limit})") if last is not None else ""
    return f"{text}{seen}. {ADVICE}"
