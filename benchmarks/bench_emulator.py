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
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.echo_session import echo, pct
from hil.stand_in import last_stats


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=float, default=10.0, help="seconds per session (default 10)")
    a = ap.parse_args()
    from hil.emulator import spawn as spawn_emulator
    from hil.virtual_bench import spawn as spawn_bench

    e = spawn_emulator(no_throttle=True, duration=5.0)
    e.proc.wait(60)
    raw = last_stats(e.log_text())
    e.cleanup()
    print(f"emulator unthrottled, no host: {raw['emulated_s']:.1f} s emulated in {raw['wall_s']:.2f} s wall "
          f"= {raw['speed']:.2f}x real time")
    results = {}
    for name, spawn in (("virtual bench", spawn_bench), ("emulated firmware", spawn_emulator)):
        target = spawn()
        try:
            results[name] = echo(target.path, a.n)
        finally:
            target.stop()
        if name == "emulated firmware":
            s = last_stats(target.log_text())
            results[name]["emulator"] = s
            target.cleanup()
    for name, r in results.items():
        print(f"\n{name}: {r['n']} telemetry frames, {r['late']} late answers, {r['misses']} 100-ms gaps")
        print(f"  host inter-arrival [us]  {pct(r['inter_arrival_us'], 0)}")
        print(f"  device tick gap [us]     {pct(r['tick_gap_us'], 0)}")
        print(f"  round trip (device) [us] {pct(r['rtt_us'], 0)}")
        if "emulator" in r:
            s = r["emulator"]
            print(f"  emulator lag: mean {s['lag_mean_ms']:.3f} ms, p99 {s['lag_p99_ms']:.1f} ms, max {s['lag_max_ms']:.1f} ms; "
                  f"{s['slips']} slips ({s['slipped_ms']:.0f} ms dropped); bus contention {s['servo']['bus_contention']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
