"""Per-run set-up cost of the Python API when one loaded system is run many times (a batch worker).

Why: a 1000-run study pays the set-up 1000 times.  Printed side by side in one run:
  (s1) pysim.simulate of a reused system for one 2 ms step: instantiate, initialize, free
  (s2) the same with fmi2Reset of kept instances instead of a fresh instantiate
  (s3) pysim.load of a variant (typed overrides, [initial] provider re-run) from the loaded system
  (s0) fmpy.simulate_fmu of the Acrobot FMU for one step (baseline: fmpy's own set-up)

Run: ``python benchmarks/bench_api.py [--repeat N]``.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

import typer

import pysim
from pysim.cosim.fmu_component import FMUComponent
from pysim.cosim.system import default_fmu_dir

REPO = Path(__file__).resolve().parent.parent


def timed(fn, repeat: int) -> tuple[float, float]:
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples), min(samples)


def main(repeat: int = 50) -> None:
    from fmpy import simulate_fmu

    fig5 = REPO / "scenarios" / "fig5_injection.toml"
    system = pysim.load(fig5, stop_time=0.002)
    pysim.simulate(system)  # warm: extraction and the binary probe happen once per process

    spec = system.fmus["plant"]
    kept = FMUComponent("plant", spec.path, spec.md)
    kept.instantiate()

    def reset_cycle() -> None:
        kept.reset()
        kept.setup(0.0, 0.002, spec.initial_values)
        kept.exit_initialization()

    fmu = default_fmu_dir() / "Acrobot.fmu"
    rows = [
        ("(s1) simulate, reused system, fresh instances", timed(lambda: pysim.simulate(system), repeat)),
        ("(s2) fmi2Reset + setup of a kept instance", timed(reset_cycle, repeat)),
        ("(s3) load a variant from the loaded system", timed(lambda: pysim.load(system, {"initial.q_u": 0.2}), repeat)),
        ("(s0) fmpy.simulate_fmu, one step (baseline)",
         timed(lambda: simulate_fmu(str(fmu), step_size=0.002, stop_time=0.002), max(5, repeat // 5))),
    ]
    kept.close()
    print(f"per-run set-up, median and best of {repeat} (ms)")
    for name, (median, best) in rows:
        print(f"{name:48s} {median * 1e3:8.2f} {best * 1e3:8.2f}")


if __name__ == "__main__":
    typer.run(main)
