"""What the VHC/ICPM blocks need from a plant, and the partition of its dynamics (paper eq. 1-3).

Why a Python model beside the FMU: the controller of eq. (9) and the high-gain law (33) are model
based (they cancel the plant's A(q, dq)), exactly as on a real robot whose controller carries a
model of it. The FMU stays the plant; the fidelity tests hold the two to the same physics.

Why plain floats and lists, not numpy: these functions run every tick (1e6 ticks for a 20 s
tiptoebot run) on 2x2 and 3x3 matrices, where a numpy call costs ~1 us of overhead for a few
nanoseconds of arithmetic. Floats and closed-form solves cut the VHC block from ~65 to ~18 us/tick on
both plants (measured, shared machine: benchmarks/bench_icpm_blocks.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

Vector = list[float]
Matrix = list[list[float]]


class MechanicalPlant(Protocol):
    """An n-DOF Euler-Lagrange plant with one passive joint, coordinates q = (q1 active..., q2 passive).

    ``M(q) ddq + h(q, dq) = (u, 0)``. Names are the FMU's role names, so the blocks' ports match the
    FMU's variables and the TOML wiring reads naturally. q and dq are sequences of floats; M and h
    come back as nested lists (see the module docstring for why).
    """

    parameters: ClassVar[tuple[str, ...]]  # FMU parameters the model reads (role names)
    positions: ClassVar[tuple[str, ...]]  # q in the paper's order: active first, the passive one last
    velocities: ClassVar[tuple[str, ...]]  # dq, same order
    inputs: ClassVar[tuple[str, ...]]  # u (n - 1 actuator inputs of the FMU)
    input_units: ClassVar[tuple[str, ...]]
    section_state: ClassVar[tuple[str, ...]]  # z on the section q2 = q2*, in the paper's order

    def __init__(self, **model: float) -> None: ...

    def mass_matrix(self, q: Sequence[float]) -> Matrix: ...

    def bias(self, q: Sequence[float], dq: Sequence[float]) -> Vector: ...


def lagrange_bias(dM: dict[tuple[int, int, int], float], dq: Sequence[float], dV: Sequence[float]) -> Vector:
    """h = dM/dt dq - 1/2 [dq' dM/dq_i dq]_i + dV/dq from the nonzero dM[(i, j, k)] = d M_ij / d q_k.

    One formula for every plant, so a plant family writes only M, dM/dq and dV/dq; the sparse form
    (a dict of the nonzero entries, both (i, j) and (j, i) listed) is what keeps it cheap.
    """
    h = [float(v) for v in dV]
    for (i, j, k), v in dM.items():
        h[i] += v * dq[j] * dq[k]  # (dM/dt dq)_i = sum_jk dM_ij/dq_k dq_k dq_j
        h[k] -= 0.5 * v * dq[i] * dq[j]  # -1/2 dq' dM/dq_k dq
    return h


def small_inverse(a: Matrix) -> Matrix:
    """Inverse of a 1x1, 2x2 or 3x3 matrix in closed form (adjugate / determinant), else LAPACK."""
    n = len(a)
    if n == 1:
        return [[1.0 / a[0][0]]]
    if n == 2:
        (p, q), (r, s) = a
        d = p * s - q * r
        return [[s / d, -q / d], [-r / d, p / d]]
    if n == 3:
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
        c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
        d = a00 * c00 + a01 * c01 + a02 * c02
        return [[c00 / d, (a02 * a21 - a01 * a22) / d, (a01 * a12 - a02 * a11) / d],
                [c01 / d, (a00 * a22 - a02 * a20) / d, (a02 * a10 - a00 * a12) / d],
                [c02 / d, (a01 * a20 - a00 * a21) / d, (a00 * a11 - a01 * a10) / d]]
    return np.linalg.inv(np.asarray(a, dtype=float)).tolist()


def mat_vec(a: Matrix, x: Sequence[float]) -> Vector:
    """a @ x on lists (2-vectors written out: the tiptoebot's case, every tick)."""
    if len(x) == 2:
        x0, x1 = x
        return [r[0] * x0 + r[1] * x1 for r in a]
    return [sum(aij * xj for aij, xj in zip(row, x, strict=True)) for row in a]


@dataclass(frozen=True, slots=True)
class Partition:
    """Eq. (3): ddq1 = A + B u, ddq2 = C + D u (A, D: m-lists; B: m x m; C a float)."""

    A: Vector
    B: Matrix
    C: float
    D: Vector
    M: Matrix  # n x n


def partition(M: Matrix, h: Sequence[float]) -> Partition:
    """Eliminate the passive acceleration (eq. 3); m = n - 1 active joints.

    From M11 ddq1 + M12 ddq2 + h1 = u and M12' ddq1 + M22 ddq2 + h2 = 0:
    B = (M11 - M12 M12'/M22)^-1, A = B (M12 h2 - h1 M22)/M22, D = -M12' B/M22, C = -(M12' A + h2)/M22.
    m = 1 and m = 2 (the cart-pendulum, the tiptoebot) are written out; they run every tick.
    """
    m = len(M) - 1
    M22, h2 = M[m][m], h[m]
    if m == 1:
        M12 = M[0][1]
        b = 1.0 / (M[0][0] - M12 * M12 / M22)
        A = b * (M12 * h2 - h[0] * M22) / M22
        return Partition([A], [[b]], -(M12 * A + h2) / M22, [-M12 * b / M22], M)
    if m == 2:
        p, q = M[0][2], M[1][2]
        b00, b01, b11 = M[0][0] - p * p / M22, M[0][1] - p * q / M22, M[1][1] - q * q / M22
        det = b00 * b11 - b01 * b01  # the Schur complement is symmetric
        B = [[b11 / det, -b01 / det], [-b01 / det, b00 / det]]
        r0, r1 = (p * h2 - h[0] * M22) / M22, (q * h2 - h[1] * M22) / M22
        A = [B[0][0] * r0 + B[0][1] * r1, B[1][0] * r0 + B[1][1] * r1]
        D = [-(p * B[0][0] + q * B[1][0]) / M22, -(p * B[0][1] + q * B[1][1]) / M22]
        return Partition(A, B, -(p * A[0] + q * A[1] + h2) / M22, D, M)
    M12 = [M[i][m] for i in range(m)]
    B = small_inverse([[M[i][j] - M12[i] * M12[j] / M22 for j in range(m)] for i in range(m)])
    A = mat_vec(B, [(M12[i] * h2 - h[i] * M22) / M22 for i in range(m)])
    D = [-sum(M12[i] * B[i][j] for i in range(m)) / M22 for j in range(m)]
    C = -(sum(M12[i] * A[i] for i in range(m)) + h2) / M22
    return Partition(A, B, C, D, M)


def accelerations(plant: MechanicalPlant, q: Sequence[float], dq: Sequence[float], u: Sequence[float]) -> Vector:
    """ddq from M ddq + h = (u, 0): the continuous model the VHC identity is checked on."""
    h = plant.bias(q, dq)
    rhs = [ui - hi for ui, hi in zip([*u, 0.0], h, strict=True)]
    return mat_vec(small_inverse(plant.mass_matrix(q)), rhs)
