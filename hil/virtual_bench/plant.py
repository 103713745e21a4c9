"""The bench's physics: Acrobot.fmu and ServoPID.fmu stepped together at a fine inner step.

Why a fine inner step (0.5 ms) inside each 2 ms tick: the real servo closes its PID loop far faster
than the host loop, so the servo here reads the hip angle every inner step (a 0.5 ms Jacobi
coupling), not with the co-simulated chain's 2 ms delay. Why fmpy's own FMU2Slave: it is what the
engine loads FMUs with too, and 2 FMUs x 4 inner steps cost 77 us per 2 ms tick (measured here).
"""

from __future__ import annotations

import shutil
import tempfile
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import fmpy
from fmpy.fmi2 import FMU2Slave

from pysim.cosim.system import FMU_DIR_ENV, default_fmu_dir  # ${FMU_DIR}: one rule for engine and bench


class _Slave:
    """One FMU instance with its Real variables by name."""

    def __init__(self, path: Path, tmp: Path, name: str) -> None:
        if not path.is_file():
            raise FileNotFoundError(f"no FMU {path} (build the project's FMUs with: python -m fmus build, or set {FMU_DIR_ENV})")
        md = fmpy.read_model_description(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        unzip = fmpy.extract(path, unzipdir=tmp / name)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate()

    def set(self, values: dict[str, float]) -> None:
        unknown = sorted(set(values) - set(self.vr))
        if unknown:
            raise KeyError(f"no variable {', '.join(unknown)} in {self.fmu.instanceName}; "
                           f"variables: {', '.join(sorted(self.vr))}")
        reals = {k: v for k, v in values.items() if self.types[k] == "Real"}
        ints = {k: int(v) for k, v in values.items() if self.types[k] == "Integer"}
        if reals:
            self.fmu.setReal([self.vr[k] for k in reals], list(reals.values()))
        if ints:
            self.fmu.setInteger([self.vr[k] for k in ints], list(ints.values()))

    def vrs(self, *names: str) -> list[int]:
        return [self.vr[n] for n in names]


@dataclass
class PlantState:
    q_u: float
    q_a: float
    dq_u: float
    dq_a: float
    tau: float


class BenchPhysics:
    """Plant + servo. ``step(goals, torque_on)`` advances one tick; ``goals`` gives the servo goal
    [rad] for each inner step (the device's goal changes at the inner step after a command arrives).
    With torque off the servo's torque is not applied and its setpoint follows the hip, so its
    integrator does not wind up while limp."""

    def __init__(
        self,
        inner_step: float = 0.0005,
        start: dict[str, float] | None = None,
        plant_parameters: dict[str, float] | None = None,
        servo_parameters: dict[str, float] | None = None,
        dead_time: float = 0.0,
        directory: Path | None = None,
    ) -> None:
        self.h = inner_step
        self._tmp = Path(tempfile.mkdtemp(prefix="virtual_bench_"))
        d = directory or default_fmu_dir()
        try:
            self.plant = _Slave(d / "Acrobot.fmu", self._tmp, "plant")
            self.servo = _Slave(d / "ServoPID.fmu", self._tmp, "servo")
            # one RK4 step per inner step (the FMUs' max_internal_step defaults to 0.5 ms too)
            self.plant.set({"max_internal_step": inner_step, **(plant_parameters or {}), **(start or {})})
            self.servo.set({"max_internal_step": inner_step, **(servo_parameters or {})})
            for s in (self.plant, self.servo):
                s.fmu.setupExperiment(startTime=0.0)
                s.fmu.enterInitializationMode()
                s.fmu.exitInitializationMode()
        except Exception:
            self.close()  # free what was instantiated, remove the unzipped FMUs
            raise
        self.t = 0.0
        self._out = self.plant.vrs("q_u", "q_a", "dq_u", "dq_a")
        self._tau_vr = self.plant.vrs("tau")
        self._servo_in = self.servo.vrs("q_ref", "q_meas")
        self._servo_tau = self.servo.vrs("tau")
        self.state = PlantState(*self.plant.fmu.getReal(self._out), tau=0.0)
        # the servo's dead time: its goal reaches the PID this many inner steps late
        self._delay: deque[float] = deque([0.0] * max(0, round(dead_time / inner_step)))

    def step(self, goals: list[float], torque_on: bool, hold: bool = False) -> PlantState:
        """Advance len(goals) inner steps. ``hold`` freezes the plant (held by hand before the first
        ARM): its time does not advance either (``t`` is the plant's own time since release)."""
        if hold:
            return self.state
        q_u, q_a, dq_u, dq_a = self.state.q_u, self.state.q_a, self.state.dq_u, self.state.dq_a
        tau = 0.0
        for goal in goals:
            if self._delay:
                self._delay.append(goal)
                goal = self._delay.popleft()
            self.servo.fmu.setReal(self._servo_in, [goal if torque_on else q_a, q_a])
            tau = self.servo.fmu.getReal(self._servo_tau)[0] if torque_on else 0.0
            self.plant.fmu.setReal(self._tau_vr, [tau])
            self.servo.fmu.doStep(self.t, self.h)
            self.plant.fmu.doStep(self.t, self.h)
            self.t += self.h
            q_u, q_a, dq_u, dq_a = self.plant.fmu.getReal(self._out)
        self.state = PlantState(q_u, q_a, dq_u, dq_a, tau)
        return self.state

    def close(self) -> None:
        for s in (getattr(self, "servo", None), getattr(self, "plant", None)):
            if s is not None:
                try:
                    s.fmu.terminate()
                    s.fmu.freeInstance()
                except Exception:  # closing must not mask the error that led here
                    pass
        shutil.rmtree(self._tmp, ignore_errors=True)
