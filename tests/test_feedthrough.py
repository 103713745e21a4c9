"""Feedthrough-consistent coupling: an output that depends on an input at the same instant is
read after that input is set, in topological order over FMUs and blocks, in both loops; an
algebraic loop is refused at load, naming it, and delay = 1 cuts it.

The oracle is the models' own equations.  The variable-length pendulum with the ideal actuator
(T_l = 0) has l = clip(l_cmd, l_min, l_max): a step of l_cmd at t_k is l at t_k exactly, and a
second pendulum commanded with that l has it at the same t_k too (before this ordering each link
added a tick).  The washout filter's dq = (q - x)/T, with x(0) = q(0) = 0, moves by 1/T at t_k.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pysim
from pysim.cosim import feedthrough

ROOT = Path(__file__).resolve().parent.parent
H, T, T_STEP = 0.002, 0.01, 0.1
LOOPS = [pytest.param(False, id="python"), pytest.param(True, id="native")]


class Hold:
    """y = the state, which takes u at each step: y depends on no input at the same instant."""

    inputs = ("u",)
    outputs = ("y",)
    feedthrough = {"y": ()}

    def reset(self, t0: float, u: np.ndarray) -> None:
        self.x = 0.0

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        y[0] = self.x
        self.x = float(u[0])


def chain(**extra) -> dict:
    vlp = {"fmu": "${FMU_DIR}/VariableLengthPendulum.fmu", "parameters": {"T_l": 0.0}}
    return {"simulation": {"step": H, "stop_time": 0.2},
            "components": {"step": {"block": "pysim.cosim.blocks:StepBlock",
                                    "parameters": {"t_step": T_STEP, "initial": 1.0, "final": 1.25, "unit": "m"}},
                           "p1": dict(vlp), "p2": dict(vlp), **extra},
            "connections": [{"from": "step.y", "to": "p1.l_cmd"}, {"from": "p1.l", "to": "p2.l_cmd"}]}


@pytest.mark.parametrize("native", LOOPS)
def test_a_chain_of_two_feedthrough_fmus_passes_a_step_in_one_tick(fmu_dir, native):
    result = pysim.simulate(pysim.load(chain()), native=native)
    assert result.status == "completed", result.error
    k = round(T_STEP / H)
    step, l1, l2 = result.signal("step.y"), result.signal("p1.l"), result.signal("p2.l")
    assert np.array_equal(l1, step) and np.array_equal(l2, step)  # l = l_cmd at every t_k, both links
    assert step[k - 1] == 1.0 and step[k] == 1.25


def test_both_loops_agree_bit_for_bit_on_the_chain(fmu_dir):
    system = pysim.load(chain())
    a, b = pysim.simulate(system, native=False), pysim.simulate(system, native=True)
    assert a.data.tobytes() == b.data.tobytes()


def test_the_plan_orders_the_tick_and_check_prints_it(fmu_dir):
    system = pysim.load(ROOT / "scenarios" / "bench_servo.toml")
    plan = feedthrough.plan(system)
    # the plant's outputs are states (read right after the step); the washout filter and the servo
    # are set and read where their inputs are ready; only the plant waits for the end of the tick
    assert plan.early_reads == ["plant"] and plan.final_writes == ["plant"]
    assert plan.late == [("stepped", "washout"), ("block", "controller"), ("stepped", "servo")]
    assert "washout (inputs set, outputs read) -> controller -> servo (inputs set, outputs read)" in system.wiring()


def test_a_cycle_without_delay_is_refused_naming_it_and_delay_1_cuts_it(fmu_dir):
    data = chain()
    data["connections"][0] = {"from": "p2.l", "to": "p1.l_cmd"}
    del data["components"]["step"]
    with pytest.raises(pysim.SystemFileError, match=r"algebraic loop p1 -> p2 -> p1: each output depends on the next "
                                                    r"one's input at the same instant \(p1.l -> p2.l_cmd; p2.l -> "
                                                    r"p1.l_cmd\); add delay = 1 to one of these connections"):
        pysim.load(data)
    data["connections"][0]["delay"] = 1
    result = pysim.simulate(pysim.load(data))
    assert result.status == "completed", result.error


@pytest.mark.parametrize("native", LOOPS)
def test_a_loop_through_a_block_is_refused_unless_the_block_declares_no_feedthrough(fmu_dir, native):
    loop = {"simulation": {"step": H, "stop_time": 0.2},
            "components": {"w": {"fmu": "${FMU_DIR}/WashoutFilter.fmu", "parameters": {"T": T}},
                           "hold": {"block": "test_feedthrough:Hold"},
                           "step": {"block": "pysim.cosim.blocks:StepBlock",
                                    "parameters": {"t_step": T_STEP, "unit": "rad"}}},
            "connections": [{"from": "step.y", "to": "w.q_a"}, {"from": "w.dq_u", "to": "hold.u"},
                            {"from": "hold.y", "to": "w.q_u"}]}
    result = pysim.simulate(pysim.load(loop), native=native)  # Hold declares feedthrough = {"y": ()}: no loop
    assert result.status == "completed", result.error
    k = round(T_STEP / H)
    assert np.flatnonzero(result.signal("w.dq_a"))[0] == k
    assert result.signal("w.dq_a")[k] == pytest.approx(1.0 / T, rel=1e-12)  # (q_k - x_k)/T, x_k = 0
    Hold.feedthrough = {"y": ("u",)}
    try:
        with pytest.raises(pysim.SystemFileError, match=r"algebraic loop (w -> hold -> w|hold -> w -> hold)"):
            pysim.load(loop)
    finally:
        Hold.feedthrough = {"y": ()}


def test_an_fmu_without_declared_dependencies_is_assumed_to_feed_through_and_the_file_can_say_otherwise(c_fmu_dir):
    typed1 = str(c_fmu_dir / "TypedIO1.fmu")  # FMI 1.0: no ModelStructure
    data = {"simulation": {"step": 0.01, "stop_time": 0.1},
            "components": {"a": {"fmu": typed1}, "b": {"fmu": typed1}},
            "connections": [{"from": "a.y", "to": "b.u"}, {"from": "b.y", "to": "a.u"}]}
    with pytest.raises(pysim.SystemFileError, match=r"a.y, b.y have no dependencies in the FMU's modelDescription, so "
                                                    r"each is taken to depend on every input \(FMI's rule\): if one does "
                                                    r"not, say so in its component table, e.g. feedthrough = \{ y = \[\] \}"):
        pysim.load(data)
    data["components"]["a"]["feedthrough"] = {"y": []}
    assert pysim.simulate(pysim.load(data)).status == "completed"
    data["components"]["a"]["feedthrough"] = {"nope": []}
    with pytest.raises(pysim.SystemFileError, match=r"feedthrough names 'nope', which is not an output; outputs: y"):
        pysim.load(data)
