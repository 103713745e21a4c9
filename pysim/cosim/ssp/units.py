"""SSP unit definitions and what a connection does to a value: unit conversion, then the
connection's linear transformation (SSP 1.0, ssc:LinearTransformation: "conversions based on
different units are performed, unless prevented by suppressUnitConversion, prior to the
application of the transformation").

A connection's arithmetic is kept as a list of stages ``(a, b, c, d)``, each ``y = (x*a + b - c)/d``,
applied in order: a unit conversion is ``(factor_src, offset_src, offset_dst, factor_dst)`` (to
SI and back, as the SSP's BaseUnit defines them), a linear transformation ``(factor, offset, 0, 1)``
(exactly ``factor*x + offset``: subtracting 0.0 and dividing by 1.0 change no bit).  Stages
compose hop by hop when a nested system's connectors pass a signal on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
Stage = tuple[float, float, float, float]


@dataclass(frozen=True)
class Unit:
    name: str
    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0


def conversion(src: Unit, dst: Unit) -> Stage | None:
    """The stage that converts a value in ``src`` to ``dst``; None when the dimensions differ."""
    if src.exponents != dst.exponents:
        return None
    return (src.factor, src.offset, dst.offset, dst.factor)


def linear(factor: float, offset: float) -> Stage:
    return (float(factor), float(offset), 0.0, 1.0)


def apply(stages: list[Stage] | list[list[float]], x: float) -> float:
    """What the connection delivers for ``x`` (the same arithmetic as :class:`ConnectionTransform`)."""
    for a, b, c, d in stages:
        x = (x * a + b - c) / d
    return x


def dimension(unit: Unit) -> str:
    parts = [f"{n}^{e}" if e != 1 else n for n, e in zip(EXPONENTS, unit.exponents, strict=True) if e]
    return ".".join(parts) or "1"


class ConnectionTransform:
    """The block that carries an SSP connection's unit conversion and linear transformation.

    Why a block: a block runs after the stepped components' outputs are read and before their
    inputs are written, in the same tick, so the transformed value reaches its input exactly
    when the plain connection's would; the master needs no arithmetic on connections."""

    inputs = ("u",)
    outputs = ("y",)

    def __init__(self, stages: list[list[float]], unit_in: str = "", unit_out: str = "") -> None:
        self.stages = [tuple(float(v) for v in s) for s in stages]
        self.units = {"u": unit_in, "y": unit_out}

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        x = float(u[0])
        for a, b, c, d in self.stages:
            x = (x * a + b - c) / d
        y[0] = x
