"""Cart-pendulum, eq. (36) with masses and length kept: q = (x, theta), theta = 0 upright, CCW positive.

The point mass sits at (x + l sin theta, l cos theta); V = m_p g l cos theta (the paper's F of eq. 35
with m_p = l = 1 and g written out: eq. 36 has g sin theta).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from pysim.icpm.plant import lagrange_bias


class CartPendulum:
    parameters: ClassVar[tuple[str, ...]] = ("m_c", "m_p", "l", "g", "b_x")
    positions: ClassVar[tuple[str, ...]] = ("x", "theta")
    velocities: ClassVar[tuple[str, ...]] = ("dx", "dtheta")
    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_units: ClassVar[tuple[str, ...]] = ("N",)
    section_state: ClassVar[tuple[str, ...]] = ("x", "dx", "dtheta")  # z = [x, dx, dtheta] (Sec. 4.2)

    def __init__(self, m_c: float = 1.0, m_p: float = 1.0, l: float = 1.0, g: float = 9.81, b_x: float = 0.0) -> None:
        self.m_c, self.m_p, self.l, self.g, self.b_x = m_c, m_p, l, g, b_x

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        c = self.m_p * self.l * math.cos(q[1])
        return np.array([[self.m_c + self.m_p, c], [c, self.m_p * self.l ** 2]])

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        s = self.m_p * self.l * math.sin(q[1])
        dM = np.zeros((2, 2, 2))
        dM[0, 1, 1] = dM[1, 0, 1] = -s
        dV = np.array([0.0, -self.g * s])
        h = lagrange_bias(dM, dq, dV)
        h[0] += self.b_x * dq[0]
        return h

    def energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Zero upright at rest, like the FMU's E."""
        return 0.5 * dq @ self.mass_matrix(q) @ dq + self.m_p * self.g * self.l * (math.cos(q[1]) - 1.0)
