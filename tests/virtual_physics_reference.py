"""The virtual bench's physics as it was coupled before it ran on the engine: Acrobot.fmu and
ServoPID.fmu stepped by fmpy directly, with a loop of its own (``t += h``).

Why keep it: it is the independent reference the engine-run physics (hil/virtual_bench/plant.py)
is checked against (tests/test_virtual_bench_physics.py), and the "before" of
benchmarks/bench_virtual_physics.py. It computes its numbers; none are stored.
"""

from __future__ import annotations

import shutil
import tempfile
from collections import deque
from pathlib import Path

import fmpy
from fmpy.fmi2 import FMU2Slave


class ReferencePhysics:
    """``step(goals, torque_on)`` -> (q_u, q_a, dq_u, dq_a, tau) after len(goals) inner steps, each
    as the old loop made it: servo inputs (goal or, limp, the hip angle; the hip angle), servo
    torque read (0 when limp) and given to the plant, both FMUs stepped by h, t += h."""

    def __init__(self, fmu_dir: Path, inner_step: float = 0.0005, start: dict[str, float] | None = None,
                 plant_parameters: dict[str, float] | None = None, dead_time: float = 0.0) -> None:
        self.h, self.t = inner_step, 0.0
        self.tmp = Path(tempfile.mkdtemp(prefix="reference_physics_"))
        self.fmus, self.vr = {}, {}
        for name, file, values in (("plant", "Acrobot.fmu", {**(plant_parameters or {}), **(start or {})}),
                                   ("servo", "ServoPID.fmu", {})):
            md = fmpy.read_model_description(fmu_dir / file)
            vr = {v.name: v.valueReference for v in md.modelVariables}
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(fmu_dir / file, unzipdir=self.tmp / name),
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            fmu.instantiate()
            values = {"max_internal_step": inner_step, **values}
            fmu.setReal([vr[k] for k in values], list(values.values()))
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            self.fmus[name], self.vr[name] = fmu, vr
        self.delay: deque[float] = deque([0.0] * max(0, round(dead_time / inner_step)))
        self.q_a = self.fmus["plant"].getReal([self.vr["plant"]["q_a"]])[0]

    def step(self, goals: list[float], torque_on: bool) -> tuple[float, float, float, float, float]:
        plant, servo = self.fmus["plant"], self.fmus["servo"]
        pv, sv = self.vr["plant"], self.vr["servo"]
        out = [pv[n] for n in ("q_u", "q_a", "dq_u", "dq_a")]
        q_a = self.q_a
        tau = 0.0
        for goal in goals:
            if self.delay:
                self.delay.append(goal)
                goal = self.delay.popleft()
            servo.setReal([sv["q_ref"], sv["q_meas"]], [goal if torque_on else q_a, q_a])
            tau = servo.getReal([sv["tau"]])[0] if torque_on else 0.0
            plant.setReal([pv["tau"]], [tau])
            servo.doStep(self.t, self.h)
            plant.doStep(self.t, self.h)
            self.t += self.h
            q_u, q_a, dq_u, dq_a = plant.getReal(out)
        self.q_a = q_a
        return q_u, q_a, dq_u, dq_a, tau

    def close(self) -> None:
        for fmu in self.fmus.values():
            fmu.terminate()
            fmu.freeInstance()
        shutil.rmtree(self.tmp, ignore_errors=True)
