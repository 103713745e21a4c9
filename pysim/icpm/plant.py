"""What the VHC/ICPM blocks need from a plant, and the partition of its dynamics (paper eq. 1-3).

Why a Python model beside the FMU: the controller of eq. (9) and the high-gain law (33) are model
based (they cancel the plant's A(q, dq)), exactly as on a real robot whose controller carries a
model of it. The FMU stays the plant; the fidelity tests hold the two to the same physics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np


class MechanicalPlant(Protocol):
    """An n-DOF Euler-Lagrange plant with one passive joint, coordinates q = (q1 active..., q2 passive).

    ``M(q) ddq + h(q, dq) = (u, 0)``. Names are the FMU's role names, so the blocks' ports match the
    FMU's variables and the TOML wiring reads naturally.
    """

    parameters: ClassVar[tuple[str, ...]]  # FMU parameters the model reads (role names)
    positions: ClassVar[tuple[str, ...]]  # q in the paper's order: active first, the passive one last
    velocities: ClassVar[tuple[str, ...]]  # dq, same order
    inputs: ClassVar[tuple[str, ...]]  # u (n - 1 actuator inputs of the FMU)
    input_units: ClassVar[tuple[str, ...]]
    section_state: ClassVar[tuple[str, ...]]  # z on the section q2 = q2*, in the paper's order

    def __init__(self, **model: float) -> None: ...

    def mass_matrix(self, q: np.ndarray) -> np.ndarray: ...

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray: ...


def lagrange_bias(dM: np.ndarray, dq: np.ndarray, dV: np.ndarray) -> np.ndarray:
    """h = dM/dt dq - 1/2 [dq' dM/dq_i dq]_i + dV/dq from dM[i, j, k] = d M_ij / d q_k.

    One formula for every plant, so a plant family writes only M, dM/dq and dV/dq.
    """
    # matmul, not a 3-operand einsum: 10x cheaper at n = 2..3 (measured), and this runs every tick
    Mdot = dM @ dq
    quad = (dM.transpose(2, 0, 1) @ dq) @ dq
    return Mdot @ dq - 0.5 * quad + dV


def small_inverse(a: np.ndarray) -> np.ndarray:
    """Inverse of a 1x1 or 2x2 matrix in closed form (np.linalg.inv costs ~10 us per call), else LAPACK."""
    if a.shape == (1, 1):
        return np.array([[1.0 / a[0, 0]]])
    if a.shape == (2, 2):
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        return np.array([[a[1, 1], -a[0, 1]], [-a[1, 0], a[0, 0]]]) / det
    return np.linalg.inv(a)


@dataclass(frozen=True)
class Partition:
    """Eq. (3): ddq1 = A + B u, ddq2 = C + D u (A, B, D as arrays; C a float)."""

    A: np.ndarray  # (m,)
    B: np.ndarray  # (m, m)
    C: float
    D: np.ndarray  # (m,)
    M: np.ndarray  # (n, n)


def partition(M: np.ndarray, h: np.ndarray) -> Partition:
    """Eliminate the passive acceleration (eq. 3); m = n - 1 active joints."""
    m = M.shape[0] - 1
    M11, M12, M22 = M[:m, :m], M[:m, m], M[m, m]
    h1, h2 = h[:m], h[m]
    B = small_inverse(M11 - np.outer(M12, M12) / M22)
    A = B @ (M12 * h2 - h1 * M22) / M22
    D = -(M12 @ B) / M22
    C = -(M12 @ A + h2) / M22
    return Partition(A, B, float(C), D, M)


def accelerations(plant: MechanicalPlant, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
    """ddq from M ddq + h = (u, 0): the continuous model the VHC identity is checked on."""
    M = plant.mass_matrix(q)
    return np.linalg.solve(M, np.append(u, 0.0) - plant.bias(q, dq))
