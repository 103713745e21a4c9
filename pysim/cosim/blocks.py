"""The Python block protocol, and a few generic source blocks.

Why a protocol and not a base class: controllers and supervisors are written
by people who think in control terms, not in terms of our master.  Any plain
class with the attributes below can be wired into a system file; the master
only ever touches these names, so a block stays testable on its own
(construct it, call ``step`` with a numpy array, look at ``y``).

A block is a discrete-time function evaluated once per master tick::

    class Block:
        inputs: tuple[str, ...]            # input port names
        outputs: tuple[str, ...]           # output port names
        units: dict[str, str]              # port -> unit ("rad", "rad/s", "N.m", "1", "kg.m2/s")
        model_parameters: tuple[str, ...]  # plant parameters it needs (role names), optional
        def __init__(self, **params)       # + model=dict(role -> float) if model_parameters
        def reset(self, t0: float, u: np.ndarray) -> None
        def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None   # fill y IN PLACE
        def events(self) -> list[dict]     # optional decision log
        def native_step(self) -> NativeStep | None  # optional: a C step (pysim.cosim.native_block)

``u`` and ``y`` are float64 arrays ordered like ``inputs`` / ``outputs``.
``y`` is a view into the master's signal vector: a block must write into it
(``y[0] = ...``) and never rebind it, and must not keep references to ``u``
between calls (the master refills it every tick).  ``inputs``/``outputs`` may
be set per instance in ``__init__`` (e.g. a controller whose ports depend on
its mode); the loader instantiates blocks once to learn their ports.

The blocks defined here are deliberately generic signal sources: a constant,
a step (also used to inject a fault, e.g. a NaN torque, into a plant at a
given time) and a sine (a cheap torque for benchmarks).
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Block(Protocol):
    """Structural type of a Python block (see module docstring)."""

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    units: dict[str, str]

    def reset(self, t0: float, u: np.ndarray) -> None: ...

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None: ...


REQUIRED_METHODS = ("reset", "step")


def check_block_instance(block: Any) -> list[str]:
    """Return the protocol violations of ``block`` (empty when it conforms).

    Why not ``isinstance(block, Block)``: a runtime Protocol check only says
    yes/no, and a user whose controller is rejected needs to know *which*
    attribute is missing or malformed.
    """
    problems: list[str] = []
    for attr in ("inputs", "outputs"):
        value = getattr(block, attr, None)
        if not isinstance(value, (tuple, list)) or not all(isinstance(p, str) for p in value):
            problems.append(f"'{attr}' must be a tuple of port names, got {value!r}")
    units = getattr(block, "units", {})
    if not isinstance(units, dict):
        problems.append(f"'units' must be a dict port -> unit string, got {units!r}")
    for name in REQUIRED_METHODS:
        if not callable(getattr(block, name, None)):
            problems.append(f"method '{name}' is missing")
    if not problems:
        ports = list(block.inputs) + list(block.outputs)
        dup = sorted({p for p in ports if ports.count(p) > 1})
        if dup:
            problems.append(f"port names used twice: {dup}")
    return problems


class StepBlock:
    """One output ``y`` = ``initial`` for t < ``t_step``, ``final`` afterwards.

    ``final`` may be ``nan`` (TOML accepts the literal ``nan``): that is how
    the tests inject a non-finite torque into the plant and check that the
    master stops cleanly with the partial trace on disk.
    """

    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ("y",)

    def __init__(self, t_step: float, initial: float = 0.0, final: float = 1.0, unit: str = "1") -> None:
        self.t_step = float(t_step)
        self.initial = float(initial)
        self.final = float(final)
        self.units = {"y": unit}

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        # The comparison is on the master's exact tick time, so the switch
        # happens on a well-defined tick (no floating drift).
        y[0] = self.final if t >= self.t_step else self.initial


class SineBlock:
    """One output ``y = offset + amplitude * sin(2 pi frequency t)``.

    Meant as the cheapest realistic Python block (one sin per tick), so the
    benchmark measures the master's overhead rather than a controller's.
    """

    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ("y",)

    def __init__(self, amplitude: float = 1.0, frequency: float = 1.0, offset: float = 0.0, unit: str = "1") -> None:
        self.amplitude = float(amplitude)
        self.omega = 2.0 * math.pi * float(frequency)
        self.offset = float(offset)
        self.units = {"y": unit}

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        y[0] = self.offset + self.amplitude * math.sin(self.omega * t)
