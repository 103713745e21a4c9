"""General two-link acrobot (VNHC paper, Sec. V / Fig. 4) in Hamiltonian form.

Everything here works on plain Python floats and returns tuples: the VNHC
controller evaluates these functions once per 2 ms tick of the co-simulation,
and numpy's per-call allocation would dominate at that size.  The formulas are
exactly those of the shared contract (same as the Modelica ``Acrobot`` model),
so the controller's internal model matches the plant's when parameters agree.

Conventions: ``q_u`` is the unactuated torso angle (0 = hanging down), ``q_a``
the hip angle relative to the torso, ``p = M(q_a) dq`` the conjugate momenta and
``V`` is zero when hanging at rest.  The inertia matrix depends on ``q_a`` only
(the paper's Assumption 3), which is what makes the constrained dynamics
explicit in ``(q_u, p_u)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

#: The roles the dynamics need (Table I order).  The leg length l_a is not one of them: it
#: enters neither M(q) nor V(q) (the leg's mass sits at l_ca), so a plant without it is fine.
DYNAMIC_ROLES: tuple[str, ...] = (
    "m_u", "m_a", "l_u", "l_cu", "l_ca", "J_u", "J_a", "g",
)
#: Friction roles; optional because the controller never models friction.
FRICTION_ROLES: tuple[str, ...] = ("b_u", "b_a", "c_u", "c_a", "v_c")


@dataclass(frozen=True)
class AcrobotParams:
    """Physical parameters; defaults-free for the inertial part on purpose.

    A silently defaulted mass would make a controller/plant mismatch invisible,
    so inertial roles must always be given (see :meth:`table_one` for the
    paper's values).  Friction defaults to zero because the paper's simulations
    are frictionless and the controller is designed without it.
    """

    m_u: float
    m_a: float
    l_u: float
    l_cu: float
    l_ca: float
    J_u: float
    J_a: float
    g: float
    l_a: float = math.nan  # leg length: geometry only (drawings), not in the dynamics
    b_u: float = 0.0
    b_a: float = 0.0
    c_u: float = 0.0
    c_a: float = 0.0
    v_c: float = 0.01
    # Lumped constants, computed once so the 500 Hz path does a handful of flops.
    k0: float = field(init=False, repr=False)  # m11 without the cos(q_a) term
    k1: float = field(init=False, repr=False)  # m_a l_u l_ca (coupling)
    k2: float = field(init=False, repr=False)  # m22 (constant)
    gu: float = field(init=False, repr=False)  # g (m_a l_u + m_u l_cu)
    ga: float = field(init=False, repr=False)  # g m_a l_ca

    def __post_init__(self) -> None:
        for role in DYNAMIC_ROLES:
            v = getattr(self, role)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"acrobot parameter {role}={v!r} must be a finite number")
        for role in ("m_u", "m_a", "l_u", "g"):
            if getattr(self, role) <= 0.0:
                raise ValueError(f"acrobot parameter {role}={getattr(self, role)!r} must be > 0")
        for role in ("l_cu", "l_ca", "J_u", "J_a", "b_u", "b_a", "c_u", "c_a"):
            if getattr(self, role) < 0.0:
                raise ValueError(f"acrobot parameter {role}={getattr(self, role)!r} must be >= 0")
        if self.v_c <= 0.0:
            raise ValueError(f"Coulomb smoothing v_c={self.v_c!r} must be > 0 (it divides dq)")
        set_ = object.__setattr__
        set_(self, "k0", self.m_a * self.l_u**2 + self.m_a * self.l_ca**2
             + self.m_u * self.l_cu**2 + self.J_u + self.J_a)
        set_(self, "k1", self.m_a * self.l_u * self.l_ca)
        set_(self, "k2", self.m_a * self.l_ca**2 + self.J_a)
        set_(self, "gu", self.g * (self.m_a * self.l_u + self.m_u * self.l_cu))
        set_(self, "ga", self.g * self.m_a * self.l_ca)
        if self.k2 <= 0.0:
            raise ValueError("m22 = m_a l_ca^2 + J_a must be > 0 (leg needs inertia)")

    @classmethod
    def table_one(cls) -> AcrobotParams:
        """The SUGAR bench acrobot of Table I (the paper's simulation plant)."""
        return cls(m_u=0.2112, m_a=0.1979, l_u=0.148, l_a=0.145, l_cu=0.073,
                   l_ca=0.083, J_u=0.00129, J_a=0.00075, g=9.81)

    @classmethod
    def from_mapping(cls, values: Mapping[str, float]) -> AcrobotParams:
        """Build from a role->value dict such as FMU parameters read by the master.

        Unknown keys are ignored because the mapping usually holds every FMU
        parameter.  A mapping with ``m`` and ``l`` but no ``m_u`` is read as the
        paper's simplified point-mass acrobot (eq. 3-4), which is the general
        model with m_u = m_a = m, all lengths l and zero link inertias.
        """
        vals = dict(values)
        if "m_u" not in vals and "m" in vals and "l" in vals:
            m, l = float(vals["m"]), float(vals["l"])
            vals.update(m_u=m, m_a=m, l_u=l, l_a=l, l_cu=l, l_ca=l, J_u=0.0, J_a=0.0)
        missing = [r for r in DYNAMIC_ROLES if r not in vals]
        if missing:
            raise KeyError(
                f"acrobot parameters missing role(s) {', '.join(missing)}; "
                f"provide them (roles: {', '.join(DYNAMIC_ROLES)}) or use "
                "AcrobotParams.table_one() for the paper's Table I values")
        init_names = [f.name for f in fields(cls) if f.init]
        return cls(**{k: float(vals[k]) for k in init_names if k in vals})

    def as_dict(self) -> dict[str, float]:
        """Role->value mapping (inverse of from_mapping), e.g. to set FMU parameters."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)
                if f.init and not (f.name == "l_a" and math.isnan(self.l_a))}


def mass_matrix(P: AcrobotParams, q_a: float) -> tuple[float, float, float]:
    """(m11, m12, m22); M is symmetric so three numbers describe it."""
    c = P.k1 * math.cos(q_a)
    return P.k0 + 2.0 * c, P.k2 + c, P.k2


def mass_matrix_derivative(P: AcrobotParams, q_a: float) -> tuple[float, float, float]:
    """(dm11, dm12, dm22) with respect to q_a (M does not depend on q_u)."""
    s = P.k1 * math.sin(q_a)
    return -2.0 * s, -s, 0.0


def inverse_mass_matrix(P: AcrobotParams, q_a: float) -> tuple[float, float, float]:
    """(i11, i12, i22) of M^-1, via the closed-form 2x2 inverse."""
    m11, m12, m22 = mass_matrix(P, q_a)
    det = m11 * m22 - m12 * m12
    return m22 / det, -m12 / det, m11 / det


def potential(P: AcrobotParams, q_u: float, q_a: float) -> float:
    """V, zero when hanging at rest so energies are comparable with the FMU's E."""
    return P.ga * (1.0 - math.cos(q_u + q_a)) + P.gu * (1.0 - math.cos(q_u))


def potential_gradient(P: AcrobotParams, q_u: float, q_a: float) -> tuple[float, float]:
    """(dV/dq_u, dV/dq_a)."""
    s_ua = P.ga * math.sin(q_u + q_a)
    return P.gu * math.sin(q_u) + s_ua, s_ua


def momenta(P: AcrobotParams, q_u: float, q_a: float, dq_u: float, dq_a: float) -> tuple[float, float]:
    """p = M(q) dq.  ``q_u`` is accepted for a uniform (q, dq) signature only."""
    m11, m12, m22 = mass_matrix(P, q_a)
    return m11 * dq_u + m12 * dq_a, m12 * dq_u + m22 * dq_a


def velocities(P: AcrobotParams, q_u: float, q_a: float, p_u: float, p_a: float) -> tuple[float, float]:
    """dq = M(q)^-1 p."""
    i11, i12, i22 = inverse_mass_matrix(P, q_a)
    return i11 * p_u + i12 * p_a, i12 * p_u + i22 * p_a


def energy(P: AcrobotParams, q_u: float, q_a: float, dq_u: float, dq_a: float) -> float:
    """Total mechanical energy 1/2 dq^T M dq + V (same zero as the FMU output E)."""
    m11, m12, m22 = mass_matrix(P, q_a)
    kin = 0.5 * (m11 * dq_u * dq_u + 2.0 * m12 * dq_u * dq_a + m22 * dq_a * dq_a)
    return kin + potential(P, q_u, q_a)


def hamiltonian(P: AcrobotParams, q_u: float, q_a: float, p_u: float, p_a: float) -> float:
    """Total energy in (q, p) coordinates, H = 1/2 p^T M^-1 p + V."""
    dq_u, dq_a = velocities(P, q_u, q_a, p_u, p_a)
    return 0.5 * (dq_u * p_u + dq_a * p_a) + potential(P, q_u, q_a)


def friction_forces(P: AcrobotParams, dq_u: float, dq_a: float) -> tuple[float, float]:
    """Generalized friction forces (viscous + tanh-smoothed Coulomb), as in the FMU."""
    f_u = -P.b_u * dq_u - P.c_u * math.tanh(dq_u / P.v_c)
    f_a = -P.b_a * dq_a - P.c_a * math.tanh(dq_a / P.v_c)
    return f_u, f_a


def dynamics(P: AcrobotParams, q_u: float, q_a: float, p_u: float, p_a: float,
             tau: float, with_friction: bool = False) -> tuple[float, float, float, float]:
    """Hamiltonian vector field (dq_u, dq_a, dp_u, dp_a) of eq. (6), general acrobot.

    The quadratic term uses -1/2 p^T (dM^-1/dq_a) p = +1/2 dq^T (dM/dq_a) dq,
    which avoids differentiating the inverse.  Friction is optional because the
    paper's simulations (and the controller's model) are frictionless.
    """
    dq_u, dq_a = velocities(P, q_u, q_a, p_u, p_a)
    dm11, dm12, _ = mass_matrix_derivative(P, q_a)
    V_u, V_a = potential_gradient(P, q_u, q_a)
    dp_u = -V_u
    dp_a = 0.5 * (dm11 * dq_u * dq_u + 2.0 * dm12 * dq_u * dq_a) - V_a + tau
    if with_friction:
        f_u, f_a = friction_forces(P, dq_u, dq_a)
        dp_u += f_u
        dp_a += f_a
    return dq_u, dq_a, dp_u, dp_a
