"""The tests' one independent acrobot: Table I and the equations of motion written from the paper.

Why one module: the tests check the Modelica model, the controller's internal model and the
supervisors against an oracle that shares no code with pysim.acrobot or the FMU.  Four copies
of that oracle (one per test file) could drift apart silently; one is checked by all of them.
Two forms are given on purpose: Lagrangian ``M ddq + C + G = B tau + friction`` in (q, dq), and
Hamilton's equations in (q, p), so that each can check the other (tests/test_acrobot_dynamics.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

#: The SUGAR acrobot of the VNHC paper, Table I (l_a is geometry only: not in the dynamics).
TABLE_I: dict[str, float] = dict(m_u=0.2112, m_a=0.1979, l_u=0.148, l_a=0.145, l_cu=0.073, l_ca=0.083,
                                 J_u=0.00129, J_a=0.00075, g=9.81)


def mass_matrix(d: Mapping[str, float], qa: float) -> tuple[float, float, float]:
    """(m11, m12, m22) of M(q_a), paper Section V."""
    c = math.cos(qa)
    ma, lu, lca = d["m_a"], d["l_u"], d["l_ca"]
    m22 = ma * lca**2 + d["J_a"]
    m12 = m22 + ma * lu * lca * c
    m11 = ma * lu**2 + 2 * ma * lu * lca * c + ma * lca**2 + d["m_u"] * d["l_cu"] ** 2 + d["J_u"] + d["J_a"]
    return m11, m12, m22


def lagrangian_accel(d: Mapping[str, float], x, tau: float) -> np.ndarray:
    """ddq of the general acrobot from M(q) ddq = B tau - C(q,dq) - G(q) + friction (viscous and tanh-Coulomb)."""
    qu, qa, dqu, dqa = x
    mu, ma, lu, lcu, lca, g = (d[k] for k in ("m_u", "m_a", "l_u", "l_cu", "l_ca", "g"))
    m11, m12, m22 = mass_matrix(d, qa)
    hc = -ma * lu * lca * math.sin(qa)
    C = np.array([hc * (2 * dqu * dqa + dqa**2), -hc * dqu**2])
    G = g * np.array([ma * lca * math.sin(qu + qa) + (ma * lu + mu * lcu) * math.sin(qu), ma * lca * math.sin(qu + qa)])
    vc = d.get("v_c", 0.01)
    fr = np.array([-d.get("b_u", 0.0) * dqu - d.get("c_u", 0.0) * math.tanh(dqu / vc),
                   -d.get("b_a", 0.0) * dqa - d.get("c_a", 0.0) * math.tanh(dqa / vc)])
    return np.linalg.solve(np.array([[m11, m12], [m12, m22]]), np.array([0.0, tau]) - C - G + fr)


def plant(x, tau: float, d: Mapping[str, float] = TABLE_I) -> list[float]:
    """dx/dt for x = (q_u, q_a, dq_u, dq_a): the Lagrangian form as a first-order system."""
    ddq = lagrangian_accel(d, x, tau)
    return [x[2], x[3], float(ddq[0]), float(ddq[1])]


def p_u_of(x, d: Mapping[str, float] = TABLE_I) -> float:
    """Conjugate momentum p_u = [M(q) dq]_u."""
    m11, m12, _ = mass_matrix(d, x[1])
    return m11 * x[2] + m12 * x[3]


def hamiltonian_rhs(d: Mapping[str, float], tau: float | Callable[[float], float]):
    """(rhs, to_velocity) for x = (q_u, q_a, p_u, p_a): Hamilton's equations with M(q_a) of Section V,
    written in (q, p), independently of the Modelica model's Lagrangian (q, dq) form."""
    def M_and_dM(qa: float) -> tuple[np.ndarray, np.ndarray]:
        m11, m12, m22 = mass_matrix(d, qa)
        b = d["m_a"] * d["l_u"] * d["l_ca"]
        return (np.array([[m11, m12], [m12, m22]]),
                np.array([[-2 * b * math.sin(qa), -b * math.sin(qa)], [-b * math.sin(qa), 0.0]]))

    g1 = d["g"] * (d["m_a"] * d["l_u"] + d["m_u"] * d["l_cu"])
    g2 = d["g"] * d["m_a"] * d["l_ca"]

    def rhs(t, x):
        qu, qa, pu, pa = x
        M, dM = M_and_dM(qa)
        Minv = np.linalg.inv(M)
        pv = np.array([pu, pa])
        dq = Minv @ pv
        dMinv = -Minv @ dM @ Minv
        dpu = -(g2 * math.sin(qu + qa) + g1 * math.sin(qu))
        dpa = -0.5 * pv @ dMinv @ pv - g2 * math.sin(qu + qa) + (tau(t) if callable(tau) else tau)
        return [dq[0], dq[1], dpu, dpa]

    def to_velocity(x):
        return np.linalg.solve(M_and_dM(x[1])[0], [x[2], x[3]])

    return rhs, to_velocity
