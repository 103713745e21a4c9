"""The whole HIL loop against the virtual bench for N seconds (default 60): scenarios/hil_virtual.toml
through pysim.simulate (bench component, washout FMU, VNHC controller, trace), and its timing
figures next to issue 7's targets. As the baseline in the same run: the same loop with the host
at normal priority (the bench component's realtime_priority = 0).

    python benchmarks/bench_hil.py [-n 60] [--no-baseline]

To measure the whole N seconds, the run's miss limits are lifted (max_consecutive_misses 10^6,
the device watchdog 255 ticks, the link timeout 0.5 s; with the defaults a burst of 5 misses or a
6 ms stall of the machine would end the run). Targets
(this machine): device period error p99.9 < 0.5 ms, host latency p99 < 0.5 ms, 0 missed
deadlines. The machine is shared by several agents (2 cores): the numbers are noisy, and the
load average is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

import pysim

ROOT = Path(__file__).resolve().parent.parent

START = {"manifold": {"q_u": 0.39269908169872414, "p_u": 0.0, "I": 10.0}}


def session(seconds: float, priority: int, out: Path) -> dict:
    load_before = os.getloadavg()[0]
    system = pysim.load(ROOT / "scenarios" / "hil_virtual.toml", stop_time=seconds, overrides={
        "bench.realtime_priority": priority,
        "bench.timing": {"max_consecutive_misses": 10**6, "link_timeout": 0.5},
        "bench.virtual": {**START, "watchdog_ticks": 255}})
    result = pysim.simulate(system, out)
    t = json.loads((out / "timing.json").read_text())
    t["status"], t["error"] = result.status, result.error
    t["load"] = (load_before, os.getloadavg()[0])
    return t


def show(name: str, t: dict) -> None:
    def f(d: dict, key: str) -> str:
        return f"{d[key] / 1e3:7.3f}" if key in d else "    n/a"

    dev = t.get("virtual_bench", {}).get("period_error", {})
    c = t["counts"]
    print(f"\n{name}: {t['status']} ({t['ticks'] - 1} ticks), load average {t['load'][0]:.1f} -> {t['load'][1]:.1f}"
          + (f"\n  error: {t['error'].splitlines()[0]}" if t["error"] else ""))
    print("  [ms]                                     p50     p99   p99.9     max   target")
    print(f"  device period error (bench's pacer)  {f(dev, 'p50_us')} {f(dev, 'p99_us')} {f(dev, 'p999_us')} {f(dev, 'max_us')}"
          "   p99.9 < 0.5")
    d = t["device_period_error"]
    print(f"  device period error (its timestamps) {f(d, 'p50_us')} {f(d, 'p99_us')} {f(d, 'p999_us')} {f(d, 'max_us')}")
    d = t["host_arrival_jitter"]
    print(f"  host arrival jitter                  {f(d, 'p50_us')} {f(d, 'p99_us')} {f(d, 'p999_us')} {f(d, 'max_us')}")
    d = t["host_latency"]
    print(f"  host latency (arrival -> command)    {f(d, 'p50_us')} {f(d, 'p99_us')} {f(d, 'p999_us')} {f(d, 'max_us')}"
          "   p99 < 0.5")
    d = t["host_wait_bound"]
    print(f"  host wait bound (read - earliest)    {f(d, 'p50_us')} {f(d, 'p99_us')} {f(d, 'p999_us')} {f(d, 'max_us')}")
    print(f"  commands the device had not applied by its next tick: {c['commands_not_applied_by_next_tick']}")
    print(f"  missed deadlines (late commands) {c['late_commands']}, lost telemetry {c['lost_telemetry']}, longest "
          f"run of misses {c['max_consecutive_misses']}   target: 0 missed; device overruns {dev.get('overruns', 'n/a')}; "
          f"CRC errors {t['link']['crc_errors']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", "--seconds", type=float, default=60.0)
    ap.add_argument("--no-baseline", action="store_true", help="skip the normal-priority run")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_hil_") as tmp:
        show("host at SCHED_FIFO 5 (the default)", session(a.seconds, 5, Path(tmp) / "fifo"))
        if not a.no_baseline:
            show("baseline: host at normal priority", session(a.seconds, 0, Path(tmp) / "normal"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
