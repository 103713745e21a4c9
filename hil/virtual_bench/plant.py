"""The bench's physics: Acrobot.fmu and ServoPID.fmu as a system, run through ``pysim.start``.

Why a fine step (0.5 ms) inside each 2 ms tick: the real servo closes its PID loop far faster
than the host loop, so the servo here reads the hip angle every 0.5 ms (the system's step), not
with the co-simulated chain's 2 ms delay. Why a system run by the engine rather than a loop of its
own: the engine's master owns time as integer ticks (no ``t += h`` drift) and orders the servo's
direct feedthrough (its torque is read after its setpoint and hip angle are set), the same master
every scenario runs on.

The system (:func:`bench_system`): the plant, the servo and two blocks for the device's registers,
``drive`` (the servo's goal while the torque is on; the hip angle while limp, so the integrator
does not wind up) and ``enable`` (the servo's torque, or 0 while limp); a third, ``sensors``, only
takes the state in, so that the run holds it::

    plant.q_a -> servo.q_meas, drive.q_a      drive.q_ref -> servo.q_ref
    servo.tau -> enable.tau_pid               enable.tau  -> plant.tau

The goal and the torque switch are the blocks' constant inputs, changed by ``Simulation.set`` only
when they change. A block input set at tick k is seen at tick k's successor, and an inner step's
inputs are those set at its first tick: so the inputs of an inner step are set before the step
that ends at its start, and those of the next call's first inner step at the end of a call (its
``then``; see :meth:`BenchPhysics.step`). What the device only learns after that (a command
handled after the tick's physics) takes effect one inner step later than in the fmpy loop this
replaced, which applied a tick's torque switch from the tick's first inner step. With the same
registers both agree bit for bit while the engine's step ``t_k - t_(k-1)`` is exactly ``h``
(tests/test_virtual_bench_physics.py).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import pysim
from pysim.cosim.errors import RunInterrupted
from pysim.cosim.system import FMU_DIR_ENV, default_fmu_dir  # ${FMU_DIR}: one rule for engine and bench

#: the physics' planned length when the bench runs until stopped: the engine's trace keeps one
#: time value per step (16 kB per second of bench, 58 MB an hour), so a run must have an end
HORIZON = 24 * 3600.0


class ServoDrive:
    """The servo's setpoint: the goal while the torque is on, the measured hip angle while limp."""

    inputs: tuple[str, ...] = ("goal", "torque_on", "q_a")
    outputs: tuple[str, ...] = ("q_ref",)
    units = {"goal": "rad", "torque_on": "1", "q_a": "rad", "q_ref": "rad"}

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        y[0] = u[0] if u[1] else u[2]


class TorqueEnable:
    """The torque applied to the hip: the servo's while the torque is on, 0 while limp."""

    inputs: tuple[str, ...] = ("tau_pid", "torque_on")
    outputs: tuple[str, ...] = ("tau",)
    units = {"tau_pid": "N.m", "torque_on": "1", "tau": "N.m"}

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        y[0] = u[0] if u[1] else 0.0


class Sensors:
    """What the device reads of the plant each tick, as inputs: so the run holds these values and
    ``Simulation.get`` reads them from its signal vector (a variable the run does not hold is asked
    of the FMU, ~20 us a value). It computes nothing."""

    inputs: tuple[str, ...] = ("q_u", "q_a", "dq_u", "dq_a", "tau")
    outputs: tuple[str, ...] = ()
    units = {"q_u": "rad", "q_a": "rad", "dq_u": "rad/s", "dq_a": "rad/s", "tau": "N.m"}

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        pass


def bench_system(inner_step: float = 0.0005, stop_time: float = HORIZON, directory: Path | None = None,
                 goal: float = 0.0, torque_on: bool = False) -> dict[str, Any]:
    """The physics as a system dict (for ``pysim.load``): step ``inner_step``, nothing recorded
    (the bench reads the state through ``Simulation.get``). ``goal`` and ``torque_on``: the
    device's registers for the first inner step. Both FMUs take ``max_internal_step =
    inner_step``: one RK4 step per inner step."""
    d = directory or default_fmu_dir()
    for name in ("Acrobot", "ServoPID"):
        if not (d / f"{name}.fmu").is_file():
            raise FileNotFoundError(f"no FMU {d / name}.fmu (build the project's FMUs with: python -m fmus build, "
                                    f"or set {FMU_DIR_ENV})")
    here = f"{__name__}:"
    return {
        "simulation": {"step": inner_step, "stop_time": stop_time},
        "order": ["drive", "enable", "sensors"],
        "components": {
            "plant": {"fmu": str(d / "Acrobot.fmu"), "parameters": {"max_internal_step": inner_step}},
            "servo": {"fmu": str(d / "ServoPID.fmu"), "parameters": {"max_internal_step": inner_step}},
            "drive": {"block": here + "ServoDrive", "inputs": {"goal": goal, "torque_on": float(torque_on)}},
            "enable": {"block": here + "TorqueEnable", "inputs": {"torque_on": float(torque_on)}},
            "sensors": {"block": here + "Sensors"},
        },
        "connections": [
            {"from": "plant.q_a", "to": "servo.q_meas"},
            {"from": "plant.q_a", "to": "drive.q_a"},
            {"from": "drive.q_ref", "to": "servo.q_ref"},
            {"from": "servo.tau", "to": "enable.tau_pid"},
            {"from": "enable.tau", "to": "plant.tau"},
        ] + [{"from": f"plant.{v}", "to": f"sensors.{v}"} for v in ("q_u", "q_a", "dq_u", "dq_a")] + [
            {"from": "enable.tau", "to": "sensors.tau"},
        ],
        "recording": {"signals": []},
    }


@dataclass
class PlantState:
    q_u: float
    q_a: float
    dq_u: float
    dq_a: float
    tau: float


class PhysicsEnded(RuntimeError):
    """The physics' run is over: it reached its horizon, or was stopped (PhysicsStopped)."""


class PhysicsStopped(PhysicsEnded):
    """SIGTERM or SIGHUP arrived during a step: the engine handles them while it steps (as for a
    run of ``pysim run``) and ends the run, so the bench stops as its own SIGTERM handler would."""


STATE = ("plant.q_u", "plant.q_a", "plant.dq_u", "plant.dq_a")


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
        goal: float = 0.0,
        torque_on: bool = False,
        stop_time: float = HORIZON,
        native: bool | None = None,
    ) -> None:
        """``goal``, ``torque_on``: the registers of the first inner step (before the first
        :meth:`step`, the engine has set that step's inputs already)."""
        self.h = inner_step
        overrides = {f"plant.{k}": v for k, v in {**(plant_parameters or {}), **(start or {})}.items()}
        overrides |= {f"servo.{k}": v for k, v in (servo_parameters or {}).items()}
        system = pysim.load(bench_system(inner_step, stop_time, directory, goal, torque_on), overrides)
        self.sim = pysim.start(system, native=native)
        self._inputs = (goal, bool(torque_on))  # what the blocks hold now
        self.state = PlantState(*(self.sim.get(v) for v in STATE), tau=0.0)
        # the servo's dead time: its goal reaches the PID this many inner steps late
        self._delay: deque[float] = deque([0.0] * max(0, round(dead_time / inner_step)))

    @property
    def t(self) -> float:
        """The plant's own time since release [s]: the engine's ``ticks * inner_step``."""
        return self.sim.time

    def _running(self) -> None:
        """PhysicsEnded once the run is over: nothing can be set or stepped then."""
        sim = self.sim
        if sim.status != "running":
            raise PhysicsEnded(f"the physics' run ended at t = {sim.time:.6g} s ({sim.status}): its horizon is "
                               f"stop_time = {sim.system.stop_time:g} s (BenchConfig.duration sets it)")

    def _advance(self, n: int) -> None:
        """``n`` inner steps (SIGTERM/SIGHUP inside one ends the run: PhysicsEnded)."""
        sim = self.sim
        self._running()
        try:
            sim.step(n)
        except RunInterrupted as exc:
            raise PhysicsStopped(f"the physics was stopped by {exc.signal_name} at t = {sim.time:.6g} s") from exc

    def _set(self, goal: float, torque_on: bool) -> None:
        self._running()
        g, on = self._inputs
        if goal != g:
            self.sim.set("drive.goal", goal)
        if torque_on != on:
            self.sim.set("drive.torque_on", float(torque_on))
            self.sim.set("enable.torque_on", float(torque_on))
        self._inputs = (goal, torque_on)

    def step(self, goals: list[float], torque_on: bool, hold: bool = False,
             then: tuple[float, bool] | None = None) -> PlantState:
        """Advance len(goals) inner steps. ``hold`` freezes the plant (held by hand before the first
        ARM): its time does not advance either (``t`` is the plant's own time since release).

        ``then``: the (goal, torque_on) of the next call's first inner step, as far as the device
        knows them now; the engine sets that step's inputs at the end of this call. Default: this
        call's last goal and ``torque_on``. A dead time makes the goal part exact."""
        if hold:
            return self.state
        self._running()
        pid_goals = []
        for goal in goals:
            if self._delay:
                self._delay.append(goal)
                goal = self._delay.popleft()
            pid_goals.append(goal)
        next_goal, next_on = then if then is not None else (goals[-1], torque_on)
        if self._delay:
            next_goal = self._delay[0]
        # the inputs for inner steps 1..n-1, then the next call's first: each set before the step
        # that ends where it starts (inner step 0's were set at the end of the previous call)
        wanted = [(g, torque_on) for g in pid_goals[1:]]
        tau = self.sim.get("plant.tau") if len(goals) == 1 else None
        i = 0
        while i < len(wanted):
            j = i + 1
            while j < len(wanted) and wanted[j] == wanted[i]:
                j += 1
            self._set(*wanted[i])
            self._advance(j - i)
            i = j
        if tau is None:
            tau = self.sim.get("plant.tau")  # the torque over the last inner step
        self._set(next_goal, bool(next_on))
        self._advance(1)
        # every set is an event of the run (for its events.json); this run writes no folder, and
        # a host changing the goal every tick would add 500 a second for as long as the bench runs
        self.sim.master.events.clear()
        self.state = PlantState(*(self.sim.get(v) for v in STATE), tau=tau)
        return self.state

    def close(self) -> None:
        """End the run and free the FMUs (safe to call twice, and after a failure)."""
        sim = getattr(self, "sim", None)
        if sim is not None:
            try:
                sim.close()
            except Exception:  # closing must not mask the error that led here
                pass
