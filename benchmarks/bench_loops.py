"""Side-by-side cost of our master and of fmpy's own loop.

Why: the master is pure Python; this shows what the per-tick overhead is
(µs/step) and how much faster than real time (real-time factor, simulated
seconds per wall second) a scenario runs, against ``fmpy.simulate_fmu`` on the
same FMU as the reference point.  Cases:

  (a)  our master on the injection scenario (Acrobot FMU + Python blocks)
  (a0) our master on the Acrobot FMU alone (same work as (b))
  (b)  fmpy.simulate_fmu(Acrobot.fmu, step 2 ms, output every 2 ms)
  (c)  our master on the three-FMU bench chain (Acrobot + ServoPID + WashoutFilter + Python blocks)

Run: ``python benchmarks/bench_loops.py [--fig5 PATH] [--bench PATH]``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated, Callable

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import typer  # noqa: E402

from pysim.cosim.master import Master  # noqa: E402
from pysim.cosim.spec import SystemDescription  # noqa: E402
from pysim.cosim.system import build_system, default_fmu_dir, load_system  # noqa: E402

STEP, STOP = 0.002, 30.0


def alone() -> dict:
    return {"simulation": {"step": STEP, "stop_time": STOP},
            "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 0.3}}}}


def system_for(path: Path) -> tuple[SystemDescription, str]:
    return load_system(path, stop_time=STOP, step=STEP), str(path.relative_to(REPO) if path.is_relative_to(REPO) else path)


def best_of(repeat: int, fn: Callable[[], object]) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def time_master(system: SystemDescription, repeat: int) -> float:
    def once() -> None:
        trace = Master(system).run(None)
        if trace.exception is not None:
            raise trace.exception

    return best_of(repeat, once)


def main(
    fig5: Annotated[Path, typer.Option(help="Scenario for case (a).")] = REPO / "scenarios/fig5_injection.toml",
    bench: Annotated[Path, typer.Option(help="Scenario for case (c).")] = REPO / "scenarios/bench_servo.toml",
    repeat: Annotated[int, typer.Option(help="Runs per case; the best is reported.")] = 3,
) -> None:
    """Print µs/step and real-time factor for the four cases (30 s at 2 ms = 15,000 steps)."""
    from fmpy import simulate_fmu

    fmu = default_fmu_dir() / "Acrobot.fmu"
    if not fmu.is_file():
        raise SystemExit(f"{fmu} not found: build the FMUs first (python -m fmus build)")
    n = round(STOP / STEP)
    sys_a, label_a = system_for(fig5)
    sys_c, label_c = system_for(bench)
    rows = [
        ("(a)  our master, injection scenario", label_a, time_master(sys_a, repeat)),
        ("(a0) our master, Acrobot FMU alone", "no blocks", time_master(build_system(alone(), REPO), repeat)),
        ("(b)  fmpy.simulate_fmu, Acrobot", "output_interval 2 ms",
         best_of(repeat, lambda: simulate_fmu(str(fmu), step_size=STEP, stop_time=STOP, output_interval=STEP,
                                              start_values={"q_u": 0.3}))),
        ("(c)  our master, 3-FMU bench chain", label_c, time_master(sys_c, repeat)),
    ]
    print(f"{n} steps of {STEP * 1e3:g} ms ({STOP:g} s simulated), best of {repeat}")
    print(f"{'case':38s} {'µs/step':>9s} {'RT factor':>10s} {'wall s':>8s}  system")
    for name, label, wall in rows:
        print(f"{name:38s} {wall / n * 1e6:9.2f} {STOP / wall:10.1f} {wall:8.3f}  {label}")


if __name__ == "__main__":
    typer.run(main)
