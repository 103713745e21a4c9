"""The continuous VHC controller u_c of eq. (9): feedback linearization of rho = q1 - Phi(q2).

With ddq1 = A + B u and ddq2 = C + D u (eq. 3), rho'' = A - Phi'' dq2^2 - Phi' C + (B - Phi' D) u
(eq. 8), so u_c = (B - Phi' D)^-1 (-A + Phi'' dq2^2 + Phi' C - kp rho - kd rho') gives
rho'' = -kp rho - kd rho' (eq. 10) on the continuous model. In the co-simulation the block is
sampled and its output held over the step, so that identity holds up to O(h).

A plant family binds it with a subclass that names its plant model::

    class CartPendulumVHC(VHCController):
        plant_class = CartPendulum
        model_parameters = CartPendulum.parameters
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .constraint import Constraint
from .plant import MechanicalPlant, mat_vec, partition, small_inverse


def gain_matrix(value, m: int, name: str) -> np.ndarray:
    """A scalar, a diagonal (list of m) or an m x m matrix -> m x m array."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return float(a) * np.eye(m)
    if a.ndim == 1 and a.size == m:
        return np.diag(a)
    if a.shape == (m, m):
        return a
    raise ValueError(f"{name} must be a number, a list of {m} (the diagonal) or a {m}x{m} matrix; got {value!r}")


def rho_ports(m: int, prefix: str) -> tuple[str, ...]:
    return (prefix,) if m == 1 else tuple(f"{prefix}{i + 1}" for i in range(m))


class VHCController:
    """Enforces rho = 0 with eq. (9). Inputs: the plant's positions and velocities. Outputs: u_c on
    the plant's input names, rho and drho (for the summary and plots)."""

    plant_class: ClassVar[type[MechanicalPlant]]
    model_parameters: ClassVar[tuple[str, ...]] = ()

    def __init__(self, constraint: str, c, kp=1.0, kd=1.0, model: dict[str, float] | None = None) -> None:
        P = self.plant_class
        self.plant = P(**(model or {}))
        self.m = len(P.positions) - 1
        self.constraint = Constraint(constraint, c)
        if len(self.constraint.c) != self.m:
            raise ValueError(f"c must have {self.m} entries (one per active joint {P.positions[:self.m]}); got {c!r}")
        self.kp = gain_matrix(kp, self.m, "kp")
        self.kd = gain_matrix(kd, self.m, "kd")
        self._kp, self._kd = self.kp.tolist(), self.kd.tolist()  # plain floats for the per-tick code
        self.inputs = tuple(P.positions) + tuple(P.velocities)
        self.rho_names = rho_ports(self.m, "rho")
        self.outputs = tuple(P.inputs) + self.rho_names + rho_ports(self.m, "drho")
        self.units = dict(zip(P.inputs, P.input_units, strict=True))
        self.n = self.m + 1

    def control(self, q, dq) -> tuple[list[float], list[float], list[float]]:
        """(u_c, rho, drho) at the state (q, dq): eq. (9) with the partition of eq. (3)."""
        m = self.m
        part = partition(self.plant.mass_matrix(q), self.plant.bias(q, dq))
        _, dphi, ddphi = self.constraint.phi(q[m])
        rho, drho = self.constraint.rho(q, dq)
        A, B, C, D = part.A, part.B, part.C, part.D
        G = [[B[i][j] - dphi[i] * D[j] for j in range(m)] for i in range(m)]  # B - Phi' D
        kp_rho, kd_drho = mat_vec(self._kp, rho), mat_vec(self._kd, drho)
        dq2_sq = dq[m] * dq[m]
        rhs = [-A[i] + ddphi[i] * dq2_sq + dphi[i] * C - kp_rho[i] - kd_drho[i] for i in range(m)]
        return mat_vec(small_inverse(G), rhs), rho, drho

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        n = self.n
        x = u.tolist()  # one conversion; the rest is float arithmetic
        uc, rho, drho = self.control(x[:n], x[n:])
        y[:] = uc + rho + drho  # outputs: u_c, rho, drho (list concatenation)
