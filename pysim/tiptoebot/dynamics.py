"""Tiptoebot, eq. (45) in the paper's ordering q = (theta2, theta3, theta1): knee, hip active, toe passive.

F of eq. (45) is the potential energy (maximal upright, theta = 0): the paper's Lagrangian has the sign
typo L = T + F; with V = F the upright posture is unstable and the VHC (46) makes it a centre, as its
Fig. 6 shows (docs/icpm.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from pysim.icpm.plant import Matrix, Vector, lagrange_bias

TABLE_1 = dict(alpha1=0.386, alpha2=0.217, alpha3=0.247, alpha4=0.065, alpha5=0.054, alpha6=0.104,
               beta1=4.307, beta2=1.102, beta3=1.764)


class Tiptoebot:
    parameters: ClassVar[tuple[str, ...]] = tuple(TABLE_1)
    positions: ClassVar[tuple[str, ...]] = ("theta2", "theta3", "theta1")
    velocities: ClassVar[tuple[str, ...]] = ("dtheta2", "dtheta3", "dtheta1")
    inputs: ClassVar[tuple[str, ...]] = ("tau2", "tau3")
    input_units: ClassVar[tuple[str, ...]] = ("N.m", "N.m")
    # z = [theta2 theta3 dtheta1 dtheta2 dtheta3] as printed in Sec. 5.3 (note: dtheta1 first)
    section_state: ClassVar[tuple[str, ...]] = ("theta2", "theta3", "dtheta1", "dtheta2", "dtheta3")

    def __init__(self, **model: float) -> None:
        p = {**TABLE_1, **model}
        self.a = [p[f"alpha{i}"] for i in range(1, 7)]
        self.b = [p[f"beta{i}"] for i in range(1, 4)]

    def mass_matrix(self, q: Sequence[float]) -> Matrix:
        a1, a2, a3, a4, a5, a6 = self.a
        th2, th3 = q[0], q[1]
        c2, c3, c23 = math.cos(th2), math.cos(th3), math.cos(th2 + th3)
        M11 = [[a2 + a3 + 2 * a5 * c3, a3 + a5 * c3], [a3 + a5 * c3, a3]]
        M12 = [a2 + a3 + a4 * c2 + 2 * a5 * c3 + a6 * c23, a3 + a5 * c3 + a6 * c23]
        M22 = a1 + a2 + a3 + 2 * (a4 * c2 + a5 * c3 + a6 * c23)
        return [[M11[0][0], M11[0][1], M12[0]], [M11[1][0], M11[1][1], M12[1]], [M12[0], M12[1], M22]]

    def bias(self, q: Sequence[float], dq: Sequence[float]) -> Vector:
        _, _, _, a4, a5, a6 = self.a
        b1, b2, b3 = self.b
        th2, th3, th1 = q
        s2, s3, s23 = math.sin(th2), math.sin(th3), math.sin(th2 + th3)
        d2_02, d2_12, d2_22 = -a4 * s2 - a6 * s23, -a6 * s23, -2 * (a4 * s2 + a6 * s23)
        d3_00, d3_01 = -2 * a5 * s3, -a5 * s3
        d3_02, d3_12, d3_22 = -2 * a5 * s3 - a6 * s23, -a5 * s3 - a6 * s23, -2 * (a5 * s3 + a6 * s23)
        dM = {  # dM[(i, j, k)] = d M_ij / d q_k; k = 0: theta2, k = 1: theta3 (M does not depend on theta1)
            (0, 2, 0): d2_02, (2, 0, 0): d2_02, (1, 2, 0): d2_12, (2, 1, 0): d2_12, (2, 2, 0): d2_22,
            (0, 0, 1): d3_00, (0, 1, 1): d3_01, (1, 0, 1): d3_01, (0, 2, 1): d3_02, (2, 0, 1): d3_02,
            (1, 2, 1): d3_12, (2, 1, 1): d3_12, (2, 2, 1): d3_22,
        }
        s1, s12, s123 = math.sin(th1), math.sin(th1 + th2), math.sin(th1 + th2 + th3)
        dV = (-(b2 * s12 + b3 * s123), -b3 * s123, -(b1 * s1 + b2 * s12 + b3 * s123))
        return lagrange_bias(dM, dq, dV)

    def energy(self, q: Sequence[float], dq: Sequence[float]) -> float:
        b1, b2, b3 = self.b
        th2, th3, th1 = q
        M, v = np.asarray(self.mass_matrix(q)), np.asarray(dq)
        return 0.5 * v @ M @ v + b1 * math.cos(th1) + b2 * math.cos(th1 + th2) + b3 * math.cos(th1 + th2 + th3)
