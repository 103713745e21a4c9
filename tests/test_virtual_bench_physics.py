"""The virtual bench's physics, run by the engine (hil/virtual_bench/plant.py), against the loop it
replaced: the two FMUs stepped by fmpy directly (tests/virtual_physics_reference.py), both real,
with the same device registers tick by tick.

What "the same" means: bit for bit while the engine's step t_k - t_(k-1) is exactly h (the old
loop stepped by h and let its clock t += h drift), then within far less than the sensors'
quantization (the encoder's 2 pi / 4096, the servo's 0.29 degree count)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.virtual_bench.plant import BenchPhysics, PhysicsEnded, bench_system
from tests.virtual_physics_reference import ReferencePhysics

ROOT = Path(__file__).resolve().parent.parent
H = 0.0005
PER_TICK = 4
ENCODER_QUANTUM = 2 * math.pi / 4096
SERVO_QUANTUM = math.radians(0.29)
START = {"q_u": 0.4, "q_a": 0.1}
PLANT = {"b_u": 0.01, "c_u": 0.002}


def registers(k: int) -> tuple[list[float], bool]:
    """Tick k's goals (one per inner step) and torque switch: limp for 10 ticks (the hip at 0.1 rad,
    off its goal), then a fixed setpoint, a change inside tick 600 and a short limp spell."""
    torque_on = 10 <= k < 1200 or k >= 1210
    if k == 600:
        return [0.3, -0.2, -0.2, -0.2], torque_on
    return [0.3 if k < 600 else -0.2] * PER_TICK, torque_on


def run_both(fmu_dir, ticks: int, dead_time: float = 0.0, with_then: bool = True) -> tuple[np.ndarray, np.ndarray]:
    old = ReferencePhysics(fmu_dir, H, START, PLANT, dead_time)
    new = BenchPhysics(H, START, PLANT, dead_time=dead_time, directory=fmu_dir, goal=0.0, torque_on=False,
                       stop_time=(ticks + 1) * PER_TICK * H)
    a, b = [], []
    try:
        for k in range(ticks):
            goals, on = registers(k)
            next_goals, next_on = registers(k + 1)
            a.append(old.step(goals, on))
            s = new.step(goals, on, then=(next_goals[0], next_on) if with_then else None)
            b.append((s.q_u, s.q_a, s.dq_u, s.dq_a, s.tau))
    finally:
        old.close()
        new.close()
    return np.array(a), np.array(b)


def first_inexact_step(h: float) -> int:
    """The first inner step k whose engine step k*h - (k-1)*h is not h."""
    return next(k for k in range(1, 10_000) if k * h - (k - 1) * h != h)


def test_engine_physics_matches_the_old_coupling(fmu_dir):
    ticks = 1500  # 3 s
    a, b = run_both(fmu_dir, ticks)
    exact_ticks = (first_inexact_step(H) - 1) // PER_TICK
    assert exact_ticks >= 1
    assert np.array_equal(a[:exact_ticks], b[:exact_ticks]), "bit for bit while the engine's step is h"
    dq = np.abs(a - b).max(axis=0)
    assert dq[0] < ENCODER_QUANTUM * 1e-6 and dq[1] < SERVO_QUANTUM * 1e-6, dq
    assert dq[4] < 1e-6, dq  # the torque reported as the servo's load
    # the run did what it says: the hip moved to both setpoints and the bar swung
    assert abs(a[590, 1] - 0.3) < 0.05 and abs(a[1190, 1] + 0.2) < 0.05 and np.ptp(a[:, 0]) > 0.05
    assert a[1205, 4] == b[1205, 4] == 0.0  # limp: no torque


def test_a_dead_time_needs_no_look_ahead_for_the_goal(fmu_dir):
    """With a servo dead time the goal of the next tick's first inner step is already in the delay
    line, so ``then`` only has to say the torque switch. Without it, a switch (here on at tick 10,
    the hip 0.2 rad off its goal) takes effect one inner step late: the engine sets an inner step's
    inputs at its first tick, which the previous call had already computed."""
    a, b = run_both(fmu_dir, 300, dead_time=0.0015)
    assert np.abs(a - b).max() < 1e-9
    a, b = run_both(fmu_dir, 300, dead_time=0.0015, with_then=False)
    assert np.abs(a[:10] - b[:10]).max() < 1e-12
    assert abs(a[10, 3] - b[10, 3]) > 0.1  # dq_a after 0.5 ms less of the servo's saturated torque


def test_the_system_is_two_fmus_and_three_blocks(fmu_dir):
    """The coupling is the system's connections, not a loop of the bench's."""
    data = bench_system(H, 1.0, fmu_dir)
    assert set(data["components"]) == {"plant", "servo", "drive", "enable", "sensors"}
    wires = {(c["from"], c["to"]) for c in data["connections"]}
    assert {("plant.q_a", "servo.q_meas"), ("drive.q_ref", "servo.q_ref"), ("servo.tau", "enable.tau_pid"),
            ("enable.tau", "plant.tau")} <= wires
    assert data["simulation"]["step"] == H


def test_the_physics_ends_at_its_horizon(fmu_dir):
    p = BenchPhysics(H, directory=fmu_dir, stop_time=10 * H)
    try:
        p.step([0.0] * PER_TICK, False)
        assert p.t == 4 * H
        with pytest.raises(PhysicsEnded, match=r"stop_time = 0\.005 s \(BenchConfig.duration sets it\)"):
            for _ in range(3):
                p.step([0.0] * PER_TICK, False)
    finally:
        p.close()


def test_sigterm_during_a_step_is_a_stop(fmu_dir):
    """The engine turns SIGTERM inside a step into the end of its run; the bench must see that as
    the stop its own handler would make (exit "stopped", code 0), not as a crash. A child steps the
    physics back to back with a handler of its own outside the steps (as the bench has) and is
    signalled every 10 ms until a signal lands inside a step."""
    code = ("import os, signal, threading, time\n"
            "from hil.virtual_bench.plant import BenchPhysics, PhysicsStopped\n"
            "outside = []\n"
            "signal.signal(signal.SIGTERM, lambda *a: outside.append(1))\n"
            "p = BenchPhysics()\n"
            "def kick():\n"
            "    for _ in range(500):\n"
            "        time.sleep(0.01)\n"
            "        os.kill(os.getpid(), signal.SIGTERM)\n"
            "threading.Thread(target=kick, daemon=True).start()\n"
            "try:\n"
            "    for _ in range(200_000):\n"
            "        p.step([0.1] * 4, True)\n"
            "except PhysicsStopped as e:\n"
            "    print('stopped:', e)\n"
            "p.close()\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": str(ROOT), "PYSIM_FMU_DIR": str(fmu_dir)})
    assert res.returncode == 0, res.stderr
    assert "stopped: the physics was stopped by SIGTERM at t = " in res.stdout


def test_goal_changes_do_not_pile_up_as_run_events(fmu_dir):
    """Each goal change is a ``Simulation.set``, an event of the run; a bench runs for hours with a
    new goal every tick, so the physics drops them (it writes no run folder)."""
    p = BenchPhysics(H, directory=fmu_dir, stop_time=1.0)
    try:
        for k in range(200):
            p.step([0.001 * k] * PER_TICK, True, then=(0.001 * (k + 1), True))
        assert p.sim.master.events == []
        assert p.state.tau != 0.0 and p.t == pytest.approx(200 * PER_TICK * H)
    finally:
        p.close()
