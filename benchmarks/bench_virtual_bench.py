"""Run the virtual bench for N seconds against a simple host loop (answer every telemetry with a
setpoint) and print the device's period error and the round-trip latency, with the bench at
SCHED_FIFO priority and, as the baseline in the same run, at normal priority.

    python benchmarks/bench_virtual_bench.py [-n 10]

Round trip (device clock): telemetry k sent at tick k -> setpoint k applied; the device reports
the age of the last applied command at tick k+1, so rtt = period - age. Host compute: telemetry
arrival -> setpoint written, on the host's clock. The machine is shared (2 cores): noisy numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hil.client import BenchClient, LinkTimeout  # noqa: E402
from hil.protocol import Mode, Setpoint, Telemetry  # noqa: E402
from hil.virtual_bench import spawn  # noqa: E402


def pct(x) -> str:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return "n/a"
    p = np.percentile(x, [50, 99, 99.9])
    return f"p50 {p[0]:7.1f}  p99 {p[1]:7.1f}  p99.9 {p[2]:7.1f}  max {x.max():7.1f}"


def session(seconds: float, priority: int) -> dict:
    bench = spawn(realtime_priority=priority)
    try:
        c = BenchClient(bench.path)
        c.handshake()
        c.mode(Mode.ARM)
        rtt, compute, misses, late = [], [], 0, 0
        answered: dict[int, int] = {}  # tick -> setpoint seq
        t0 = time.monotonic()
        prev = None
        while time.monotonic() - t0 < seconds:
            try:
                arrived, tel = c.wait_for(lambda m: isinstance(m, Telemetry), 0.1)
            except LinkTimeout:
                misses += 1
                continue
            if prev is not None and tel.tick == prev.tick + 1:
                if answered.get(prev.tick) == tel.last_cmd_seq:
                    rtt.append((tel.timestamp_us - prev.timestamp_us) - tel.last_cmd_age_us)
                else:
                    late += 1  # the answer to tick k was not applied by tick k+1
            sent = c.send(Setpoint(goal_position=512, answers_tick=tel.tick))
            answered[tel.tick] = c.seq - 1 & 0xFFFF
            compute.append((sent - arrived) * 1e6)
            prev = tel
        c.mode(Mode.SAFE)
        c.mode(Mode.TORQUE_OFF)
        c.close()
    finally:
        bench.stop()
    stats = json.loads(bench.log_text().split("STATS ", 1)[1].splitlines()[0])
    os.unlink(bench.log_path)
    return {"period": stats["period_error"], "rtt": rtt, "compute": compute, "misses": misses, "late": late, "physics": stats["physics"], "work": stats["tick_work"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=float, default=10.0, help="seconds per session (default 10)")
    args = ap.parse_args()
    print(f"virtual bench, {args.n:g} s per session, load average {os.getloadavg()[0]:.2f} (2 shared cores: noisy)")
    for label, prio in (("SCHED_FIFO 10", 10), ("normal priority (baseline)", 0)):
        r = session(args.n, prio)
        p = r["period"]
        print(f"\n{label}: {p['ticks']} ticks, {p['overruns']} overruns, {r['misses']} telemetry timeouts (100 ms), {r['late']} setpoints not applied by the next tick")
        print(f"  device period error [us]   p50 {p.get('p50_us', 0):7.1f}  p99 {p.get('p99_us', 0):7.1f}  p99.9 {p.get('p999_us', 0):7.1f}  max {p.get('max_us', 0):7.1f}")
        w, ph = r["work"], r["physics"]
        print(f"  tick to telemetry sent [us] p50 {w.get('p50_us', 0):6.1f}  p99 {w.get('p99_us', 0):7.1f}  p99.9 {w.get('p999_us', 0):7.1f}  max {w.get('max_us', 0):7.1f}  (physics p50 {ph.get('p50_us', 0):.0f}, max {ph.get('max_us', 0):.0f})")
        print(f"  round trip [us, device]    {pct(r['rtt'])}  ({len(r['rtt'])} samples)")
        print(f"  host compute [us]          {pct(r['compute'])}")


if __name__ == "__main__":
    main()
