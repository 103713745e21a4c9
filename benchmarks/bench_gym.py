"""Env steps per second of pysim/Acrobot-v0 beside Gymnasium's own Acrobot-v1, in the same run.

Why: an RL user compares environments by steps per second.  Acrobot-v1 integrates its
equations with an RK4 in Python (one 0.2 s step per env step, no sub-steps); pysim/Acrobot-v0
steps the Acrobot FMU through the whole engine, 25 ticks of 2 ms per 0.05 s env step.  Cases:

  (g)    Gymnasium Acrobot-v1 (gymnasium.make, its TimeLimit and checkers included)
  (e)    pysim/Acrobot-v0, native core (gymnasium.make, the same wrappers)
  (e-py) the same, the pure-Python loop
  (s)    the stepwise API by hand: set the torque, step(25), get the four states (the env's floor)
  (t)    the engine alone: one step(25000) with no set/get (the per-tick floor)

Each env case runs --steps steps of a fixed random action sequence, resetting when an episode
ends (500 steps), so resets are included; the cost per 2 ms tick is the step's wall time / 25.
Then the cost of one reset (a new run of the system: load with the start values, start, close)
beside Acrobot-v1's, and what reusing the FMU instance (fmi2Reset) instead of a new one would
save, measured with fmpy's FMU2Slave.  The cases run round-robin, --repeat times; the MEDIAN is
reported (the best in brackets): the machine may be shared.  Nothing fails on time.

Run: ``python benchmarks/bench_gym.py [--steps N] [--repeat N]``.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

import gymnasium
import numpy as np
import typer

import pysim
import pysim.gym  # registers pysim/Acrobot-v0
from benchmarks.call_timer import timed_calls
from pysim.cosim.system import default_fmu_dir
from pysim.gym.acrobot import SCENARIO, STATES

TICKS = 25  # 2 ms ticks per 0.05 s env step


def run_env(env: gymnasium.Env, actions: np.ndarray) -> float:
    """Seconds for len(actions) steps, resetting at each episode's end."""
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - t0


def run_stepwise(actions: np.ndarray) -> float:
    system = pysim.load(SCENARIO, stop_time=len(actions) * TICKS * 0.002)
    torque = (-0.0329, 0.0, 0.0329)
    with pysim.start(system) as sim:
        t0 = time.perf_counter()
        for a in actions:
            sim.set("plant.tau", torque[a])
            sim.step(TICKS)
            [sim.get(s) for s in STATES]
        return time.perf_counter() - t0


def run_engine(actions: np.ndarray) -> float:
    system = pysim.load(SCENARIO, stop_time=len(actions) * TICKS * 0.002)
    with pysim.start(system) as sim:
        t0 = time.perf_counter()
        sim.step(len(actions) * TICKS)
        return time.perf_counter() - t0


def reset_cost(make: Callable[[], gymnasium.Env], n: int) -> float:
    env = make()
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n):
        env.reset()
    seconds = (time.perf_counter() - t0) / n
    env.close()
    return seconds


def instance_share(make: Callable[[], gymnasium.Env], n: int) -> float:
    """Seconds per reset spent in the engine's FMU instantiate and close (fmi2Instantiate on the
    library it keeps loaded, fmi2Terminate and fmi2FreeInstance): what fmi2Reset could save at most."""
    from pysim.cosim.fmu_component import FMUComponent

    env = make()
    env.reset(seed=0)
    with timed_calls([("instance", FMUComponent, "instantiate"), ("instance", FMUComponent, "close")]) as spent:
        for _ in range(n):
            env.reset()
    env.close()
    return spent.get("instance", 0.0) / n


def fmpy_instance_costs(n: int) -> tuple[float, float]:
    """(a new instance: free + instantiate + set up + initialize, fmi2Reset + set up + initialize), s each."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = str(default_fmu_dir() / "Acrobot.fmu")
    md, unzipped = read_model_description(fmu), extract(fmu)

    def new() -> FMU2Slave:
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="plant")
        s.instantiate()
        return s

    def init(s: FMU2Slave) -> None:
        s.setupExperiment(startTime=0.0, stopTime=100.0)
        s.enterInitializationMode()
        s.exitInitializationMode()

    s = new()
    init(s)
    t0 = time.perf_counter()
    for _ in range(n):
        s.terminate()
        s.freeInstance()
        s = new()
        init(s)
    fresh = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n):
        s.reset()
        init(s)
    reused = (time.perf_counter() - t0) / n
    s.terminate()
    s.freeInstance()
    return fresh, reused


def main(steps: Annotated[int, typer.Option(help="env steps per case and repeat")] = 2000,
         repeat: Annotated[int, typer.Option(help="round-robin repeats (median reported)")] = 3) -> None:
    actions = np.random.default_rng(0).integers(0, 3, size=steps)
    envs = {"g": gymnasium.make("Acrobot-v1"), "e": gymnasium.make("pysim/Acrobot-v0"),
            "e-py": gymnasium.make("pysim/Acrobot-v0", native=False)}
    cases: dict[str, Callable[[], float]] = {
        "g": lambda: run_env(envs["g"], actions), "e": lambda: run_env(envs["e"], actions),
        "e-py": lambda: run_env(envs["e-py"], actions), "s": lambda: run_stepwise(actions),
        "t": lambda: run_engine(actions)}
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(repeat):
        for name, case in cases.items():
            times[name].append(case())
    for env in envs.values():
        env.close()
    labels = {"g": "Gymnasium Acrobot-v1 (RK4 in Python, 0.2 s/step)", "e": "pysim/Acrobot-v0, native core",
              "e-py": "pysim/Acrobot-v0, Python loop", "s": "stepwise API by hand (set, step(25), 4 get)",
              "t": "engine alone, one step(25000 ticks)"}
    print(f"{steps} env steps per case, {repeat} round-robin repeats, median [best]; the machine may be shared\n")
    print(f"{'case':<6} {'':<48} {'env steps/s':>14} {'us/step':>10} {'us/2 ms tick':>13}")
    for name, ts in times.items():
        med, best = statistics.median(ts), min(ts)
        per_step = med / steps * 1e6
        tick = f"{per_step / TICKS:13.2f}" if name != "g" else f"{'-':>13}"
        print(f"({name}){'':<{4 - len(name)}} {labels[name]:<48} {steps / med:9.0f} [{steps / best:.0f}] {per_step:10.1f} {tick}")
    g, e = statistics.median(times["g"]), statistics.median(times["e"])
    print(f"\npysim/Acrobot-v0 (native) runs {g / e:.2f}x Acrobot-v1's env steps per second "
          f"({'slower' if e > g else 'faster'}), simulating 0.05 s per step at 2 ms against 0.2 s in one RK4 step")

    n = 30
    ours = reset_cost(lambda: gymnasium.make("pysim/Acrobot-v0"), n)
    theirs = reset_cost(lambda: gymnasium.make("Acrobot-v1"), n)
    share = instance_share(lambda: gymnasium.make("pysim/Acrobot-v0"), n)
    fresh, reused = fmpy_instance_costs(n)
    episode = statistics.median(times["e"]) / steps * 500
    print(f"\nreset (a new run: load with the start values, start, close the last): {ours * 1e3:.2f} ms "
          f"= {100 * ours / (episode + ours):.1f}% of a 500-step episode ({episode * 1e3:.0f} ms); "
          f"Acrobot-v1's reset: {theirs * 1e6:.0f} us")
    print(f"  of which the engine's FMU instantiate and close: {share * 1e3:.2f} ms (it keeps the library loaded): "
          f"reusing the instance (fmi2Reset, {reused * 1e3:.2f} ms) would save at most that")
    print(f"the FMU alone through fmpy, loading its library each time: a new instance {fresh * 1e3:.2f} ms")


if __name__ == "__main__":
    typer.run(main)
