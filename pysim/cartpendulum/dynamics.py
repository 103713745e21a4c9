"""Cart-pendulum, eq. (36) with masses and length kept: q = (x, theta), theta = 0 upright, CCW positive.

The point mass sits at (x + l sin theta, l cos theta); V = m_p g l cos theta (the paper's F of eq. 35
with m_p = l = 1 and g written out: eq. 36 has g sin theta).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from pysim.icpm.plant import Matrix, Vector, lagrange_bias


class CartPendulum:
    parameters: ClassVar[tuple[str, ...]] = ("m_c", "m_p", "l", "g", "b_x")
    positions: ClassVar[tuple[str, ...]] = ("x", "theta")
    velocities: ClassVar[tuple[str, ...]] = ("dx", "dtheta")
    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_units: ClassVar[tuple[str, ...]] = ("N",)
    section_state: ClassVar[tuple[str, ...]] = ("x", "dx", "dtheta")  # z = [x, dx, dtheta] (Sec. 4.2)

    def __init__(self, m_c: float = 1.0, m_p: float = 1.0, l: float = 1.0, g: float = 9.81, b_x: float = 0.0) -> None:
        self.m_c, self.m_p, self.l, self.g, self.b_x = m_c, m_p, l, g, b_x

    def mass_matrix(self, q: Sequence[float]) -> Matrix:
        c = self.m_p * self.l * math.cos(q[1])
        return [[self.m_c + self.m_p, c], [c, self.m_p * self.l ** 2]]

    def bias(self, q: Sequence[float], dq: Sequence[float]) -> Vector:
        s = self.m_p * self.l * math.sin(q[1])
        h = lagrange_bias({(0, 1, 1): -s, (1, 0, 1): -s}, dq, (0.0, -self.g * s))  # dM_01/dtheta, dV/dq
        h[0] += self.b_x * dq[0]
        return h

    def energy(self, q: Sequence[float], dq: Sequence[float]) -> float:
        """Zero upright at rest, like the FMU's E."""
        M = np.asarray(self.mass_matrix(q))
        return 0.5 * np.asarray(dq) @ M @ np.asarray(dq) + self.m_p * self.g * self.l * (math.cos(q[1]) - 1.0)
