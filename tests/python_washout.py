"""A washout filter written as a Python *component* (not a block): the stand-in for any
device or model that implements pysim.cosim.component itself, e.g. the HIL bench.

It discretizes s/(T s + 1) exactly for inputs held over the step (zero-order hold), which is
what the WashoutFilter FMU integrates with RK4, so the two agree to the FMU's RK4 error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pysim.cosim.component import Variable

INSTANTIATED: list[str] = []  # names of instances whose instantiate() ran (the tests check "no I/O at load")


class PythonWashout:
    direct_feedthrough = True  # dq = (q - x)/T, as the FMU twin's ModelStructure says
    feedthrough = {"dq_u": ("q_u",), "dq_a": ("q_a",)}

    def __init__(self, name: str, T: float = 0.01) -> None:
        self.name = name
        self.T = float(T)
        self.variables = {
            "T": Variable("T", "Real", "parameter", "fixed", "exact", "s", self.T),
            "q_u": Variable("q_u", "Real", "input", unit="rad", start=0.0),
            "q_a": Variable("q_a", "Real", "input", unit="rad", start=0.0),
            "dq_u": Variable("dq_u", "Real", "output", unit="rad/s"),
            "dq_a": Variable("dq_a", "Real", "output", unit="rad/s"),
        }
        self.log: list[str] = []

    def instantiate(self) -> None:
        INSTANTIATED.append(self.name)
        self.u = np.zeros(2)
        self.x = np.zeros(2)
        self.init = False

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        self.init = True
        for i, k in enumerate(("q_u", "q_a")):
            self.u[i] = values.get(k, 0.0)
        self.x[:] = self.u

    def get(self, names: Sequence[str]) -> list[Any]:
        y = (self.u - self.x) / self.T
        values = {"T": self.T, "q_u": self.u[0], "q_a": self.u[1], "dq_u": y[0], "dq_a": y[1]}
        return [float(values[n]) for n in names]

    def set(self, values: Mapping[str, Any]) -> None:
        raise NotImplementedError

    def bind(self, signals: np.ndarray, outputs: Sequence[str], out_start: int, inputs: Sequence[str],
             in_slots: Sequence[int]) -> None:
        self.s = signals
        self.out = [(out_start + i, ("dq_u", "dq_a").index(n)) for i, n in enumerate(outputs)]
        self.inp = [(slot, ("q_u", "q_a").index(n)) for n, slot in zip(inputs, in_slots, strict=True)]

    def exit_initialization(self) -> None:
        self.init = False

    def read_outputs(self, t: float) -> None:
        y = (self.u - self.x) / self.T
        for slot, i in self.out:
            self.s[slot] = y[i]

    def write_inputs(self, t: float) -> None:
        for slot, i in self.inp:
            self.u[i] = self.s[slot]
        if self.init:  # initial equation x = q
            self.x[:] = self.u

    def do_step(self, t: float, h: float) -> None:
        self.x = self.u + (self.x - self.u) * math.exp(-h / self.T)

    def close(self) -> None:
        pass


class HalfDone:
    """Declares variables but none of the life cycle: the loader must say what is missing."""

    direct_feedthrough = False

    def __init__(self, name: str) -> None:
        self.name = name
        self.variables = {}

    def instantiate(self) -> None:
        INSTANTIATED.append(self.name)


class SundialWashout(PythonWashout):
    """Declares a clock the protocol does not know: the loader must name it."""

    clock = "sundial"
