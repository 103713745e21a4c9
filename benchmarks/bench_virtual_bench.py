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
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.echo_session import echo, pct
from hil.stand_in import last_stats
from hil.virtual_bench import spawn


def session(seconds: float, priority: int) -> dict:
    bench = spawn(realtime_priority=priority)
    try:
        r = echo(bench.path, seconds, handshake_timeout=1.0)
    finally:
        bench.stop()
    stats = last_stats(bench.log_text())
    os.unlink(bench.log_path)
    return {**r, "period": stats["period_error"], "physics": stats["physics"], "work": stats["tick_work"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=float, default=10.0, help="seconds per session (default 10)")
    args = ap.parse_args()
    print(f"virtual bench, {args.n:g} s per session, load average {os.getloadavg()[0]:.2f} (2 shared cores: noisy)")
    for label, prio in (("SCHED_FIFO 10", 10), ("normal priority (baseline)", 0)):
        r = session(args.n, prio)
        p = r["period"]
        print(f"\n{label}: {p['ticks']} ticks, {p['overruns']} overruns, {r['misses']} telemetry timeouts (100 ms), "
              f"{r['late']} setpoints not applied by the next tick")
        print(f"  device period error [us]   p50 {p.get('p50_us', 0):7.1f}  p99 {p.get('p99_us', 0):7.1f}  "
              f"p99.9 {p.get('p999_us', 0):7.1f}  max {p.get('max_us', 0):7.1f}")
        w, ph = r["work"], r["physics"]
        print(f"  tick to telemetry sent [us] p50 {w.get('p50_us', 0):6.1f}  p99 {w.get('p99_us', 0):7.1f}  "
              f"p99.9 {w.get('p999_us', 0):7.1f}  max {w.get('max_us', 0):7.1f}  "
              f"(physics p50 {ph.get('p50_us', 0):.0f}, max {ph.get('max_us', 0):.0f})")
        print(f"  round trip [us, device]    {pct(r['rtt_us'])}  ({len(r['rtt_us'])} samples)")
        print(f"  host compute [us]          {pct(r['compute_us'])}")


if __name__ == "__main__":
    main()
