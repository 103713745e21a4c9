"""Firmware in the loop vs the virtual bench: the same host loop (answer every telemetry with a
setpoint) for N seconds against each, side by side; and the emulator's raw speed unthrottled.

    python benchmarks/bench_emulator.py [-n 10]

Printed per target: telemetry inter-arrival on the host [us], the device's tick-to-tick timestamp
gap [us] (the firmware's own clock), the round trip telemetry k -> setpoint k applied, on the
device's clock (period - age of the last command at tick k+1) [us], late answers, and for the
emulator its lag behind real time and its slips (backlogs dropped instead of caught up). The
machine is shared (2 cores, other jobs): noisy numbers, report them as such.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hil.client import BenchClient, LinkTimeout  # noqa: E402
from hil.protocol import Mode, Setpoint, Telemetry  # noqa: E402


def pct(x) -> str:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return "n/a"
    p = np.percentile(x, [50, 99, 99.9])
    return f"p50 {p[0]:7.0f}  p99 {p[1]:7.0f}  p99.9 {p[2]:7.0f}  max {x.max():7.0f}"


def session(target, seconds: float) -> dict:
    c = BenchClient(target.path)
    c.handshake(timeout=3.0)
    c.mode(Mode.ARM)
    arrivals, gaps, rtt, late, misses = [], [], [], 0, 0
    answered: dict[int, int] = {}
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
        c.send(Setpoint(goal_position=512, answers_tick=tel.tick))
        answered[tel.tick] = (c.seq - 1) & 0xFFFF
        prev = tel
    c.close()
    return {"inter_arrival_us": np.diff(arrivals) * 1e6, "tick_gap_us": gaps, "rtt_us": rtt, "late": late, "misses": misses, "n": len(arrivals)}


def emulator_stats(log: str) -> dict:
    line = next(l for l in reversed(log.splitlines()) if " STATS " in l)
    return json.loads(line.split(" STATS ", 1)[1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=float, default=10.0, help="seconds per session (default 10)")
    a = ap.parse_args()
    from hil.emulator import spawn as spawn_emulator
    from hil.virtual_bench import spawn as spawn_bench

    e = spawn_emulator(no_throttle=True, duration=5.0)
    e.proc.wait(60)
    raw = emulator_stats(e.log_text())
    e.cleanup()
    print(f"emulator unthrottled, no host: {raw['emulated_s']:.1f} s emulated in {raw['wall_s']:.2f} s wall = {raw['speed']:.2f}x real time")
    results = {}
    for name, spawn in (("virtual bench", spawn_bench), ("emulated firmware", spawn_emulator)):
        target = spawn()
        try:
            results[name] = session(target, a.n)
        finally:
            target.stop()
        if name == "emulated firmware":
            s = emulator_stats(target.log_text())
            results[name]["emulator"] = s
            target.cleanup()
    for name, r in results.items():
        print(f"\n{name}: {r['n']} telemetry frames, {r['late']} late answers, {r['misses']} 100-ms gaps")
        print(f"  host inter-arrival [us]  {pct(r['inter_arrival_us'])}")
        print(f"  device tick gap [us]     {pct(r['tick_gap_us'])}")
        print(f"  round trip (device) [us] {pct(r['rtt_us'])}")
        if "emulator" in r:
            s = r["emulator"]
            print(f"  emulator lag: mean {s['lag_mean_ms']:.3f} ms, p99 {s['lag_p99_ms']:.1f} ms, max {s['lag_max_ms']:.1f} ms; "
                  f"{s['slips']} slips ({s['slipped_ms']:.0f} ms dropped); bus contention {s['servo']['bus_contention']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
