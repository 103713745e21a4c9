"""The virtual bench's physics per 2 ms tick (4 inner steps of 0.5 ms): on the engine through
``pysim.start`` (hil/virtual_bench/plant.py; the native core, and the Python loop) beside the fmpy
loop it replaced (tests/virtual_physics_reference.py), in the same run, rounds interleaved.

    python benchmarks/bench_virtual_physics.py [-n 2000] [--rounds 3]

Each round steps every variant for n ticks, the torque on throughout as on an armed bench, in two
cases: the goal held (a host repeating its setpoint: the goal changes inside every 50th tick only),
and the goal changing inside every tick, at its second inner step (a controller's setpoints, each
arriving within 0.5-1 ms of the telemetry). No host, no pty, no pacing: this is the CPU a tick's
physics costs, which the bench must fit into its 2 ms period (beside the telemetry).
The machine is shared (2 cores): p50 is the figure to compare, p99 is the machine's.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hil.virtual_bench.plant import BenchPhysics
from pysim.cosim.system import default_fmu_dir
from tests.virtual_physics_reference import ReferencePhysics

H = 0.0005
START = {"q_u": 0.4}


def held(k: int) -> list[float]:
    g = 0.1 if (k // 50) % 2 else -0.1
    return [-g, g, g, g] if k % 50 == 0 else [g] * 4


def changing(k: int) -> list[float]:
    g = 0.1 * np.sin(2 * np.pi * k / 500)
    return [0.1 * np.sin(2 * np.pi * (k - 1) / 500)] + [g] * 3


def before(n: int, goals_of: Callable[[int], list[float]]) -> np.ndarray:
    p = ReferencePhysics(default_fmu_dir(), H, START)
    return _time(n, lambda k: p.step(goals_of(k), True), p.close)


def after(n: int, goals_of: Callable[[int], list[float]], native: bool) -> np.ndarray:
    p = BenchPhysics(H, START, native=native, stop_time=(n + 2) * 4 * H)
    return _time(n, lambda k: p.step(goals_of(k), True, then=(goals_of(k + 1)[0], True)), p.close)


def _time(n: int, step: Callable[[int], object], close: Callable[[], None]) -> np.ndarray:
    out = np.empty(n)
    try:
        for k in range(n):
            t = time.perf_counter()
            step(k)
            out[k] = time.perf_counter() - t
    finally:
        close()
    return out * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=2000, help="ticks per variant and round (default 2000: 4 s)")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    variants = {}
    for case, goals_of in (("goal held", held), ("goal changing", changing)):
        variants[f"{case}: fmpy loop (before)"] = lambda g=goals_of: before(args.n, g)
        variants[f"{case}: engine, native core"] = lambda g=goals_of: after(args.n, g, True)
        variants[f"{case}: engine, Python loop"] = lambda g=goals_of: after(args.n, g, False)
    times: dict[str, list[np.ndarray]] = {name: [] for name in variants}
    for _ in range(args.rounds):
        for name, run in variants.items():
            times[name].append(run())
    print(f"virtual bench physics: {args.n} ticks x {args.rounds} rounds, 4 inner steps of {H * 1e3:g} ms a tick")
    print(f"{'':37s} {'tick p50 [us]':>14s} {'tick p99 [us]':>14s} {'inner step p50 [us]':>20s} {'of the 2 ms period':>19s}")
    for name, parts in times.items():
        t = np.concatenate(parts)
        p50, p99 = np.percentile(t, [50, 99])
        print(f"{name:37s} {p50:14.1f} {p99:14.1f} {p50 / 4:20.1f} {p50 / 2000:18.1%}")


if __name__ == "__main__":
    main()
