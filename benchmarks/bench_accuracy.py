"""What a coarser sub-step buys and costs: speed against accuracy, per integrator setting.

Why: an exported FMU integrates a communication step in ceil(h / max_internal_step) Runge-Kutta
sub-steps (RK4 at 0.5 ms by default, 4 per 2 ms tick; integrator_order = 6 for Butcher's RK6), and
on this machine that arithmetic is most of a run.  A user running 10^4 co-simulations overnight may
trade accuracy for speed with one setting; this prints both sides of the trade, measured in the
same run:

  * the Acrobot FMU alone, free swing from q_u = 0.3 (as bench_loops.py (a0)): µs/step on the native
    core, its ratio to fmpy.simulate_fmu at the default in this run, and the largest error of q_u
    and q_a over 10 s against scipy's DOP853 (rtol = atol = 1e-12) on pysim.acrobot.dynamics;
  * the bench chain with native blocks (scenarios/bench_servo.toml, its Acrobot at the row's
    setting; ServoPID and WashoutFilter by their exact step, their default, unless the row sets RK4
    for them too): µs/step, ratio to fmpy, and the largest difference of q_u and p_u over its 30 s
    from the same chain with the Acrobot by RK4 at 1/32 of the default, 1/64 ms (RK4's error falls
    as the 4th power of the step, so that run is ~10^6 times closer to the exact chain than the
    default).

The cases run round-robin, --repeat times, and the median is reported.  Nothing fails on time.

Run: ``python benchmarks/bench_accuracy.py [--repeat N]``.
"""

from __future__ import annotations

import statistics
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

import numpy as np
import typer
from scipy.integrate import solve_ivp

from benchmarks.bench_loops import REPO, STEP, alone, timings
from pysim.acrobot.dynamics import AcrobotParams, dynamics, momenta
from pysim.cosim.master import Master
from pysim.cosim.spec import SystemDescription
from pysim.cosim.system import build_system, default_fmu_dir, load_system

DEFAULT = 0.5e-3
REFERENCE_SUB_STEP = DEFAULT / 32
SWING_S, CHAIN_S = 10.0, 30.0
Q_U0 = 0.3
CHAIN_FMUS = ("plant", "servo", "washout")


@dataclass(frozen=True)
class Setting:
    """A row: the Acrobot's (``plant``) integrator_order and max_internal_step, and ServoPID's and
    WashoutFilter's max_internal_step by RK4 (``others``), or None for their exact step."""

    order: int
    plant: float
    others: float | None = None

    @property
    def label(self) -> str:
        steps = f"{self.plant * 1e3:g} ms" if self.others is None else \
            f"{self.plant * 1e3:g} / {self.others * 1e3:g} ms"
        return f"RK{self.order} {steps}" + (" (default)" if self == DEFAULT_SETTING else "")

    def parameters(self, component: str) -> dict[str, float]:
        if component == "plant":
            return {"integrator_order": float(self.order), "max_internal_step": self.plant}
        return {} if self.others is None else {"integrator_order": 4.0, "max_internal_step": self.others}


DEFAULT_SETTING = Setting(4, DEFAULT)
SETTINGS = (Setting(4, 0.25e-3), DEFAULT_SETTING, Setting(4, 1e-3), Setting(4, 2e-3), Setting(6, 1e-3),
            Setting(6, 2e-3), Setting(4, DEFAULT, DEFAULT))
STAGES = {4: 4, 6: 7}


def acrobot_alone(setting: Setting, seconds: float) -> SystemDescription:
    spec = alone()
    spec["simulation"]["stop_time"] = seconds
    spec["components"]["plant"]["parameters"] = setting.parameters("plant")
    return build_system(spec, REPO)


def chain(setting: Setting, seconds: float = CHAIN_S) -> SystemDescription:
    overrides: dict[str, object] = {f"{c}.{k}": v for c in CHAIN_FMUS for k, v in setting.parameters(c).items()}
    overrides["controller.generated"] = True
    return load_system(REPO / "scenarios" / "bench_servo.toml", overrides, STEP, seconds)


def traced(system: SystemDescription) -> dict[str, np.ndarray]:
    trace = Master(system).run(None)
    if trace.exception is not None:
        raise trace.exception
    return {name: trace.data[:, j] for j, name in enumerate(trace.columns)}


def swing_reference(seconds: float) -> np.ndarray:
    """(q_u, q_a) every 2 ms of the frictionless free swing, from the project's Python model of the
    paper's Hamiltonian equations (not the FMU's Modelica path), integrated by DOP853."""
    P = AcrobotParams.table_one()
    p0 = momenta(P, Q_U0, 0.0, 0.0, 0.0)  # released at rest
    t = np.arange(round(seconds / STEP) + 1) * STEP
    sol = solve_ivp(lambda _t, x: dynamics(P, *x, 0.0), (0.0, seconds), [Q_U0, 0.0, *p0], method="DOP853",
                    rtol=1e-12, atol=1e-12, t_eval=t)
    return sol.y[:2].T


def main(repeat: Annotated[int, typer.Option(help="Runs per case; the median is reported.")] = 5) -> None:
    """Print the speed and the error of each integrator setting side by side."""
    from fmpy import simulate_fmu

    fmu = default_fmu_dir() / "Acrobot.fmu"
    if not fmu.is_file():
        raise SystemExit(f"{fmu} not found: build the FMUs first (python -m fmus build)")
    n = round(CHAIN_S / STEP)
    reference = swing_reference(SWING_S)
    chain_ref = traced(chain(Setting(4, REFERENCE_SUB_STEP)))
    swing_err, chain_dev = {}, {}
    for st in SETTINGS:
        out = traced(acrobot_alone(st, SWING_S))
        swing_err[st] = np.max(np.abs(np.column_stack([out["plant.q_u"], out["plant.q_a"]]) - reference), axis=0)
        c = traced(chain(st))
        chain_dev[st] = (np.max(np.abs(c["plant.q_u"] - chain_ref["plant.q_u"])),
                         np.max(np.abs(c["plant.p_u"] - chain_ref["plant.p_u"])))
    cases = [("fmpy", lambda: simulate_fmu(str(fmu), step_size=STEP, stop_time=CHAIN_S, output_interval=STEP,
                                           start_values={"q_u": Q_U0}))]
    for st in SETTINGS:
        alone_s, chain_s = acrobot_alone(st, CHAIN_S), chain(st)
        cases += [(f"alone {st}", lambda s=alone_s: Master(s).run(None)), (f"chain {st}", lambda s=chain_s: Master(s).run(None))]
    walls: dict[str, list[float]] = {name: [] for name, _ in cases}
    for _ in range(repeat):  # round-robin: the machine's speed drifts
        for name, fn in cases:
            walls[name] += timings(1, fn)
    us = {name: statistics.median(w) / n * 1e6 for name, w in walls.items()}
    base = us["fmpy"]
    print(f"{n} steps of {STEP * 1e3:g} ms, median of {repeat}; x fmpy = µs/step / fmpy.simulate_fmu's "
          f"({base:.2f} µs/step, the Acrobot at the default RK4 {DEFAULT * 1e3:g} ms, in this run)")
    print(f"{'method, sub-step(s)':24s} {'evals':>5s} | {'Acrobot alone':>13s} {'x fmpy':>6s} "
          f"{'q_u err 10 s':>12s} {'q_a err 10 s':>12s} | {'chain, nb':>9s} {'x fmpy':>6s} "
          f"{'|dq_u| 30 s':>11s} {'|dp_u| 30 s':>11s}")
    for st in SETTINGS:
        a, c = us[f"alone {st}"], us[f"chain {st}"]
        evals = STAGES[st.order] * round(STEP / st.plant)
        print(f"{st.label:24s} {evals:>5d} | {a:>10.2f} µs {a / base:>6.3f} "
              f"{swing_err[st][0]:>12.2e} {swing_err[st][1]:>12.2e} | {c:>6.2f} µs {c / base:>6.3f} "
              f"{chain_dev[st][0]:>11.2e} {chain_dev[st][1]:>11.2e}")
    print("the chain's ServoPID and WashoutFilter by their exact step (their default), except where a / b: the "
          "Acrobot's sub-step a, theirs b by RK4 (as before the exact step); evals: the Acrobot's derivative "
          "evaluations a 2 ms tick")
    print(f"errors: the swing against scipy DOP853 (rtol = atol = 1e-12); the chain against itself with the Acrobot "
          f"by RK4 at max_internal_step = {REFERENCE_SUB_STEP * 1e3:g} ms (rad, kg m^2/s)")


if __name__ == "__main__":
    typer.run(main)
