"""VNHC of the variable-length pendulum: l = l_avg (1 - a sin 2 theta), theta = atan2(p, q) (thesis Ch. 3).

Theorem 2: l = l(theta) injects energy (E_avg non-decreasing) if (l(theta) - l_avg) sin 2 theta <= 0, strictly
for almost every theta. Here (l - l_avg) sin 2 theta = -a l_avg sin^2 2 theta: a > 0 injects energy, a < 0
dissipates it (the inequality reversed), a = 0 leaves the length constant.

sin 2 theta = 2 p q / (p^2 + q^2) needs no atan2 and is continuous except at the origin (0 there). The
angle q is wrapped to (-pi, pi] first: Theorem 2's sign argument, sgn(sin(q) p) = sgn(sin 2 theta),
holds only for |q| < pi, and a pendulum pumped to rotation keeps counting turns.
"""

from __future__ import annotations

import math

import numpy as np


def wrap(q: float) -> float:
    return math.atan2(math.sin(q), math.cos(q))


def vnhc_length(q: float, p: float, l_avg: float, a: float) -> float:
    qw = wrap(q)
    r2 = p * p + qw * qw
    s2 = 2.0 * p * qw / r2 if r2 > 0.0 else 0.0
    return l_avg * (1.0 - a * s2)


class VLPConstraint:
    """Block: inputs q (rad), p (kg.m2/s); outputs l_cmd (m) and theta (rad, the VNHC's phase angle)."""

    inputs: tuple[str, ...] = ("q", "p")
    outputs: tuple[str, ...] = ("l_cmd", "theta")

    def __init__(self, l_avg: float = 1.0, a: float = 0.1) -> None:
        if l_avg <= 0:
            raise ValueError(f"l_avg must be > 0 m; got {l_avg!r}")
        if not abs(a) < 1:
            raise ValueError(f"|a| must be < 1 so that the length stays positive; got {a!r}")
        self.l_avg, self.a = float(l_avg), float(a)
        self.units = {"q": "rad", "p": "kg.m2/s", "l_cmd": "m", "theta": "rad"}

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        q, p = float(u[0]), float(u[1])
        y[0] = vnhc_length(q, p, self.l_avg, self.a)
        y[1] = math.atan2(p, wrap(q))
