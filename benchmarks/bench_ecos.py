"""This master beside Ecos (``ecospy``, a C++ co-simulation engine), on the same FMUs, in one run.

Why: fmpy's loop is the baseline every other benchmark prints, but it is a Python loop; Ecos
steps its FMUs from C++, so it is the fairer peer for the native core's per-tick cost.  Both
engines get the same FMUs, the same 2 ms step and the same 30 s, with nothing recorded by
Ecos (no CSV writer) while this master keeps its in-memory trace, so the comparison
favours Ecos by the recording.  Each figure is a whole run (loading and instantiating the FMUs,
initialising, 15,000 steps) divided by its steps; Ecos's ``step_until`` alone is printed
beside it.  Cases, run round-robin, medians of --repeat runs:

  (e0) Ecos ``step_until(30)`` on the Acrobot FMU alone
  (a0) this master on the Acrobot FMU alone (native core)
  (e3) Ecos on the FMU-only chain: Acrobot, ServoPID holding the hip at a fixed setpoint,
       WashoutFilter on both angles
  (c3) this master on the same chain

The chain's end state is printed for both engines.  Ecos passes the servo's torque as read right
after its step (from the previous tick's hip angle); this master by default reads it again once
its input is set (docs/ssp.md), so (c3) declares the servo as Ecos couples it
(``feedthrough = { tau = [] }``): the same work, and the same states and washout outputs to
1e-12.  Nothing fails on time.  Needs Debian's libtbb12 (setup.sh installs it).

Run: ``python benchmarks/bench_ecos.py [--repeat N]``.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import typer  # noqa: E402
from ecospy import EcosSimulation, EcosSimulationStructure  # noqa: E402

from pysim.cosim.master import Master  # noqa: E402
from pysim.cosim.system import build_system, default_fmu_dir  # noqa: E402

STEP, STOP = 0.002, 30.0
Q_U0, Q_REF = 0.3, 0.2
CHAIN = [("plant.q_u", "washout.q_u"), ("plant.q_a", "washout.q_a"),
         ("plant.q_a", "servo.q_meas"), ("servo.tau", "plant.tau")]


def ecos_run(fmu_dir: Path, chain: bool, stepping: list[float]) -> Callable[[], dict[str, float]]:
    """One Ecos run; the time of its ``step_until`` alone is appended to ``stepping``."""

    def once() -> dict[str, float]:
        structure = EcosSimulationStructure()
        structure.add_model("plant", str(fmu_dir / "Acrobot.fmu"))
        parameters: dict[str, float] = {"plant::q_u": Q_U0}
        if chain:
            structure.add_model("servo", str(fmu_dir / "ServoPID.fmu"))
            structure.add_model("washout", str(fmu_dir / "WashoutFilter.fmu"))
            for src, dst in CHAIN:
                structure.make_real_connection(src.replace(".", "::"), dst.replace(".", "::"))
            parameters["servo::q_ref"] = Q_REF
        structure.add_parameter_set("start", parameters)
        with EcosSimulation(structure=structure, step_size=STEP) as sim:
            sim.init(parameter_set="start")
            t0 = time.perf_counter()
            sim.step_until(STOP)
            stepping.append(time.perf_counter() - t0)
            names = ["plant::q_u", "plant::q_a"] + (["washout::dq_u"] if chain else [])
            return {n.replace("::", "."): sim.get_real(n) for n in names}

    return once


def master_system(chain: bool) -> dict:
    components: dict[str, dict] = {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": Q_U0}}}
    connections: list[dict[str, str]] = []
    if chain:
        components["servo"] = {"fmu": "${FMU_DIR}/ServoPID.fmu", "start": {"q_ref": Q_REF},
                               "feedthrough": {"tau": []}}  # Ecos's coupling (module docstring)
        components["washout"] = {"fmu": "${FMU_DIR}/WashoutFilter.fmu"}
        connections = [{"from": s, "to": d} for s, d in CHAIN]
    return {"simulation": {"step": STEP, "stop_time": STOP}, "components": components, "connections": connections}


def master_run(chain: bool) -> Callable[[], dict[str, float]]:
    system = build_system(master_system(chain), REPO)

    def once() -> dict[str, float]:
        trace = Master(system, native=True).run(None)
        if trace.exception is not None:
            raise trace.exception
        names = ["plant.q_u", "plant.q_a"] + (["washout.dq_u"] if chain else [])
        return {n: float(trace.data[-1, trace.columns.index(n)]) for n in names}

    return once


def main(repeat: Annotated[int, typer.Option(help="runs of each case; the median is printed")] = 5) -> None:
    fmu_dir = default_fmu_dir()
    stepping: dict[str, list[float]] = {"(e0) Ecos, Acrobot alone": [], "(e3) Ecos, 3-FMU chain": []}
    cases = {"(e0) Ecos, Acrobot alone": ecos_run(fmu_dir, False, stepping["(e0) Ecos, Acrobot alone"]),
             "(a0) this master, Acrobot alone": master_run(chain=False),
             "(e3) Ecos, 3-FMU chain": ecos_run(fmu_dir, True, stepping["(e3) Ecos, 3-FMU chain"]),
             "(c3) this master, 3-FMU chain": master_run(chain=True)}
    times: dict[str, list[float]] = {k: [] for k in cases}
    ends: dict[str, dict[str, float]] = {}
    for _ in range(repeat):
        for name, fn in cases.items():
            t0 = time.perf_counter()
            ends[name] = fn()
            times[name].append(time.perf_counter() - t0)
    steps = round(STOP / STEP)
    per_step = {k: statistics.median(v) / steps * 1e6 for k, v in times.items()}
    print(f"{steps} steps of {STEP * 1e3:g} ms, median of {repeat} (best in brackets)")
    print(f"{'case':36s} {'µs/step':>9s} {'x Ecos':>7s} {'best':>8s} {'step_until only':>16s}")
    for name in cases:
        peer = per_step["(e0) Ecos, Acrobot alone" if "alone" in name else "(e3) Ecos, 3-FMU chain"]
        best = min(times[name]) / steps * 1e6
        inner = f"{statistics.median(stepping[name]) / steps * 1e6:16.2f}" if name in stepping else ""
        print(f"{name:36s} {per_step[name]:9.2f} {per_step[name] / peer:7.2f} {best:8.2f} {inner}")
    for name, end in ends.items():
        print(f"end state {name}: " + ", ".join(f"{k} = {v:.15g}" for k, v in end.items()))


if __name__ == "__main__":
    typer.run(main)
