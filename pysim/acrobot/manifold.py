"""Initial states on the VNHC constraint manifold, from the paper's (q_u, p_u) coordinates.

The paper starts every simulation "on the constraint manifold" at a point (q_u, p_u) of the
reduced phase plane. Being on the manifold means e = 0 and de/dt = 0 (Theorem 3):

    q_a   = qbar_a * atan(I p_u)
    dq_a  = f'(p_u) * dp_u/dt = qbar_a I / (1 + I^2 p_u^2) * (-dV/dq_u)
    dq_u  = (p_u - m12(q_a) dq_a) / m11(q_a)          (so that p_u = [M(q) dq]_u)

Starting anywhere else would add a transient of the output-linearizing loop that the paper's
figures do not have.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from pysim.acrobot.dynamics import DYNAMIC_ROLES, AcrobotParams, mass_matrix, potential_gradient


def on_manifold(model: Mapping[str, float], q_u: float, p_u: float, I: float, qbar_a: float = 1.0) -> dict[str, float]:
    """Plant start values (q_u, q_a, dq_u, dq_a) for the point (q_u, p_u) of the constrained system."""
    P = AcrobotParams.from_mapping(model)
    x = I * p_u
    q_a = qbar_a * math.atan(x)
    V_u, _ = potential_gradient(P, q_u, q_a)
    dq_a = qbar_a * I / (1.0 + x * x) * (-V_u)
    m11, m12, _ = mass_matrix(P, q_a)
    dq_u = (p_u - m12 * dq_a) / m11
    return {"q_u": q_u, "q_a": q_a, "dq_u": dq_u, "dq_a": dq_a}


class ManifoldStart:
    """``[initial] provider``: the plant starts on the constraint manifold at the paper's (q_u, p_u).

    The plant's states follow from its own parameters (read from the FMU with the file's
    overrides applied), so a scenario stays right when the plant is swapped or re-parameterized.
    """

    settings_required: tuple[str, ...] = ("q_u", "p_u", "I")
    settings_optional: tuple[str, ...] = ("qbar_a",)
    model_parameters: tuple[str, ...] = DYNAMIC_ROLES
    states: tuple[str, ...] = ("q_u", "q_a", "dq_u", "dq_a")

    def __init__(self, q_u: float, p_u: float, I: float, qbar_a: float = 1.0) -> None:
        self.q_u, self.p_u, self.I, self.qbar_a = float(q_u), float(p_u), float(I), float(qbar_a)

    def start_values(self, model: Mapping[str, float]) -> dict[str, float]:
        return on_manifold(model, self.q_u, self.p_u, self.I, self.qbar_a)
