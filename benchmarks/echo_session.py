"""The host loop the HIL benchmarks time a stand-in device with: answer every telemetry with a
setpoint, as the bridge does, for N seconds; then the safe shutdown (SAFE, TORQUE_OFF).

Why a module: bench_virtual_bench.py and bench_emulator.py time the same loop against different
devices, so their figures compare only if it is one loop.

Round trip, on the device's clock: telemetry k sent at tick k -> setpoint k applied; the device
reports the age of the last applied command at tick k+1, so rtt = tick gap - age. A setpoint not
applied by the next tick is counted as late instead.
"""

from __future__ import annotations

import time

import numpy as np

from hil.client import BenchClient, LinkTimeout
from hil.protocol import Mode, Setpoint, Telemetry


def pct(x, digits: int = 1) -> str:
    """p50, p99, p99.9 and max of ``x`` on one line (``n/a`` for none)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return "n/a"
    p = np.percentile(x, [50, 99, 99.9])
    w = 7
    return f"p50 {p[0]:{w}.{digits}f}  p99 {p[1]:{w}.{digits}f}  p99.9 {p[2]:{w}.{digits}f}  max {x.max():{w}.{digits}f}"


def echo(port: str, seconds: float, handshake_timeout: float = 3.0) -> dict:
    """The loop against the device at ``port``. Returns the telemetry count ``n``, the host's
    inter-arrival times, the device's tick-to-tick gaps, the round trips and the host's compute
    time (arrival -> setpoint written), all in us; ``late`` answers and ``misses`` (100 ms with no
    telemetry)."""
    c = BenchClient(port)
    try:
        c.handshake(timeout=handshake_timeout)
        c.mode(Mode.ARM)
        arrivals, gaps, rtt, compute, late, misses = [], [], [], [], 0, 0
        answered: dict[int, int] = {}  # tick -> the seq of the setpoint that answered it
        prev = None
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            try:
                arrived, tel = c.wait_for(lambda m: isinstance(m, Telemetry), 0.1)
            except LinkTimeout:
                misses += 1
                continue
            arrivals.append(arrived)
            if prev is not None and tel.tick == prev.tick + 1:
                gaps.append(tel.timestamp_us - prev.timestamp_us)
                if answered.get(prev.tick) == tel.last_cmd_seq:
                    rtt.append((tel.timestamp_us - prev.timestamp_us) - tel.last_cmd_age_us)
                else:
                    late += 1
            sent = c.send(Setpoint(goal_position=512, answers_tick=tel.tick))
            answered[tel.tick] = (c.seq - 1) & 0xFFFF
            compute.append((sent - arrived) * 1e6)
            prev = tel
        c.mode(Mode.SAFE)
        c.mode(Mode.TORQUE_OFF)
    finally:
        c.close()
    return {"n": len(arrivals), "inter_arrival_us": np.diff(arrivals) * 1e6, "tick_gap_us": gaps, "rtt_us": rtt,
            "compute_us": compute, "late": late, "misses": misses}
