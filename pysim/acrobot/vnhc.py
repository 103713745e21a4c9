"""VNHC controller block: enforces h = q_a - qbar_a*atan(I p_u) (paper eq. 17).

Two modes, because the paper uses two very different actuators:

* ``"torque"`` (Sec. V simulations): the output-linearizing law (14),
  tau = -H^-1 (E + kp e + kd de), derived here for the *general* acrobot.
* ``"setpoint"`` (Sec. VI bench): the Dynamixel servo only accepts a position
  setpoint, so the block outputs q_a_ref^k = qbar_a*atan(I p_u^{k-1}), using the
  momentum estimate of the *previous* sample as the MCU does, saturated at the
  servo's mechanical range.

``generated = true`` (either mode) runs the same law as CasADi-generated C, a native block
(:mod:`pysim.acrobot.vnhc_c`, built from the functions below): the same numbers bit for bit,
called by the native core with no Python per tick (measured in benchmarks/bench_loops.py).

Where I comes from (one way only): the input port ``I``.  Wire the
supervisor's output ``I`` to it, or, for a run without supervisor, give it a
constant in the system file: ``[components.ctrl.inputs] I = 10`` (Sec. V uses
I = 10).  The master refuses unconnected block inputs, so a missing wire can
never silently mean I = 0; a non-finite value on the port raises.

Derivation for the torque mode (general acrobot, M = M(q_a) only), with
f(p_u) = qbar*atan(I p_u), f' = qbar I/(1+I^2 p_u^2), f'' = -2 qbar I^3 p_u/(1+I^2 p_u^2)^2::

    e    = q_a - f(p_u)
    de   = dq_a - f' dp_u,           dq = M^-1 p,  dp_u = -dV/dq_u
    dde  = d/dt (M^-1 p)_a - f'' dp_u^2 - f' d/dt(dp_u)
    d/dt (M^-1 p)_a = (dM^-1/dq_a p)_a dq_a + (M^-1)_{au} dp_u + (M^-1)_{aa} dp_a
    dp_a = 1/2 dq^T dM/dq_a dq - dV/dq_a + tau
    d/dt(dp_u) = -(V_uu dq_u + V_ua dq_a)          (tau-free)
    =>  dde = E(q, p) + H(q) tau,   H = (M^-1)_{aa} = m11/det(M) > 0

so the VNHC is regular everywhere (H never vanishes).  The controller models
no friction: the paper designs (14) on the frictionless model and friction in
the plant acts as an unmodelled disturbance, which is exactly what we want to
study.  Default gains kp = 400, kd = 40 place both error poles at -20 rad/s
(critically damped, no overshoot that would kick the legs): 2 % settling in
~0.3 s, an order of magnitude faster than the ~1.2 s pendulum period so the
constrained dynamics (18) are what the torso sees, yet 25 samples per time
constant at 500 Hz so the zero-order-hold loop stays well inside its
stability margin (a discrete loop needs roughly |pole| h << 1; here 0.04).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from math import atan, cos, isfinite, sin
from typing import Any

import numpy as np

from pysim.acrobot.dynamics import DYNAMIC_ROLES, AcrobotParams

#: Servo range on the bench: 308 Dynamixel counts at 300 deg / 1023 counts.
SERVO_LIMIT_RAD: float = math.radians(308.0 * 300.0 / 1023.0)


def constraint_terms(P: AcrobotParams, qbar: float, I: float, q_u: float, q_a: float,
                     dq_u: float, dq_a: float) -> tuple[float, float, float, float]:
    """(e, de, E, H) of the constraint output at the state (q, dq), so that dde = E + H*tau.

    Exposed as a function (not only inside the block) so tests can check the
    analytic derivation against finite differences of an independent plant.
    """
    return _constraint_terms(P.k0, P.k1, P.k2, P.gu, P.ga, qbar, I, q_u, q_a, dq_u, dq_a)[:4]


def _constraint_terms(k0: float, k1: float, k2: float, gu: float, ga: float, qbar: float, I: float,
                      q_u: float, q_a: float, dq_u: float, dq_a: float,
                      cos: Any = cos, sin: Any = sin,
                      atan: Any = atan) -> tuple[float, float, float, float, float]:
    """The derivation of the module docstring on plain floats: (e, de, E, H, p_u) at (q, dq).

    The controller binds the plant constants once and calls this directly (no attribute lookups
    per sample).  It takes the velocities the block reads and forms p_u = (M dq)_u itself, the
    same bits as :func:`momenta`: the torque law needs no p_a, and dq is not recovered from p
    (0.3 us less per sample than momenta() + the former p-based form, measured in bench_loops).
    The functions are parameters so that the same lines, given CasADi's, build the generated C
    controller (:mod:`pysim.acrobot.vnhc_c`): one statement of the equations for both."""
    c_a = cos(q_a)
    s_a = sin(q_a)
    m11 = k0 + 2.0 * k1 * c_a
    m12 = k2 + k1 * c_a
    m22 = k2
    det = m11 * m22 - m12 * m12
    i12, i22 = -m12 / det, m11 / det
    p_u = m11 * dq_u + m12 * dq_a  # p = M dq
    dm11 = -2.0 * k1 * s_a
    dm12 = -k1 * s_a
    q_ua = q_u + q_a
    s_ua, c_ua = sin(q_ua), cos(q_ua)
    V_u = gu * sin(q_u) + ga * s_ua
    V_a = ga * s_ua
    V_uu = gu * cos(q_u) + ga * c_ua
    V_ua = ga * c_ua
    dp_u = -V_u
    F_a = 0.5 * (dm11 * dq_u * dq_u + 2.0 * dm12 * dq_u * dq_a) - V_a  # dp_a - tau
    # (dM^-1/dq_a p)_a = -(M^-1 dM dq)_a ; dm22 = 0
    dMdq_u = dm11 * dq_u + dm12 * dq_a
    dMdq_a = dm12 * dq_u
    ddq_a_free = -(i12 * dMdq_u + i22 * dMdq_a) * dq_a + i12 * dp_u + i22 * F_a
    x = I * p_u
    den = 1.0 + x * x
    f = qbar * atan(x)
    f1 = qbar * I / den
    f2 = -2.0 * qbar * I * I * I * p_u / (den * den)
    e = q_a - f
    de = dq_a - f1 * dp_u
    E = ddq_a_free - f2 * dp_u * dp_u + f1 * (V_uu * dq_u + V_ua * dq_a)
    return e, de, E, i22, p_u


def _setpoint_terms(k0: float, k1: float, k2: float, qbar: float, I: float, q_a: float, dq_u: float, dq_a: float,
                    p_u_prev: float, cos: Any = cos, atan: Any = atan) -> tuple[float, float, float]:
    """Setpoint mode's law: (q_a_ref before the servo's range, p_u, h) from the previous
    sample's p_u (the MCU's one-sample delay); the functions as in :func:`_constraint_terms`,
    so the same lines build the generated C."""
    p_u, _ = momenta(k0, k1, k2, q_a, dq_u, dq_a, cos=cos)
    return qbar * atan(I * p_u_prev), p_u, q_a - qbar * atan(I * p_u)


def _I_not_finite(I: float) -> ValueError:
    return ValueError(f"VNHCController input I={I!r} is not finite; wire the supervisor's I "
                      "or a constant input (e.g. inputs = { I = 10.0 }) to it")


def momenta(k0: float, k1: float, k2: float, q_a: float, dq_u: float, dq_a: float,
            cos: Any = cos) -> tuple[float, float]:
    """p = M(q_a) dq (the functions as in :func:`_constraint_terms`)."""
    c = k1 * cos(q_a)
    return (k0 + 2.0 * c) * dq_u + (k2 + c) * dq_a, (k2 + c) * dq_u + k2 * dq_a


class VNHCController:
    """Co-simulation block (contract protocol) enforcing the acrobot VNHC (17).

    Inputs (both modes): q_u, q_a [rad], dq_u, dq_a [rad/s], I [1].  In setpoint
    mode dq is expected to be the washout estimate, as on the bench.
    Outputs: torque mode (tau, p_u, h); setpoint mode (q_a_ref, p_u, h), where h
    is the constraint error q_a - qbar*atan(I p_u) at the current sample.
    """

    inputs: tuple[str, ...] = ("q_u", "q_a", "dq_u", "dq_a", "I")
    outputs: tuple[str, ...] = ("tau", "p_u", "h")  # per instance: q_a_ref first in setpoint mode
    model_parameters: tuple[str, ...] = DYNAMIC_ROLES

    def __init__(self, mode: str = "torque", qbar_a: float = 1.0, kp: float = 400.0, kd: float = 40.0,
                 tau_max: float | None = None, q_a_limit: float = SERVO_LIMIT_RAD,
                 model: Mapping[str, float] | None = None, generated: bool = False) -> None:
        if mode not in ("torque", "setpoint"):
            raise ValueError(f"VNHCController mode={mode!r}; use 'torque' (eq. 14) or 'setpoint' (bench servo)")
        if not qbar_a > 0.0:
            raise ValueError(f"qbar_a={qbar_a!r} must be > 0 (paper: qbar_a in ]0, 2Q_a/pi])")
        if mode == "torque" and not (kp > 0.0 and kd > 0.0):
            raise ValueError(f"kp={kp!r}, kd={kd!r} must both be > 0 for a stable error (eq. 14)")
        if tau_max is not None and not tau_max > 0.0:
            raise ValueError(f"tau_max={tau_max!r} must be > 0 or None (no saturation)")
        if not q_a_limit > 0.0:
            raise ValueError(f"q_a_limit={q_a_limit!r} must be > 0")
        if model is None:
            raise ValueError("VNHCController needs the plant parameters: pass model=dict(role->value) "
                             "(the master does this via `model_from`), e.g. AcrobotParams.table_one().as_dict()")
        self.params = AcrobotParams.from_mapping(model)
        self.mode = mode
        self.qbar_a = float(qbar_a)
        self.kp = float(kp)
        self.kd = float(kd)
        self.tau_max = math.inf if tau_max is None else float(tau_max)
        self.q_a_limit = float(q_a_limit)
        self.outputs: tuple[str, ...] = (("tau" if mode == "torque" else "q_a_ref"), "p_u", "h")
        self.units: dict[str, str] = {
            "q_u": "rad", "q_a": "rad", "dq_u": "rad/s", "dq_a": "rad/s", "I": "1",
            self.outputs[0]: "N.m" if mode == "torque" else "rad", "p_u": "kg.m2/s", "h": "rad",
        }
        # The discrete (zero-order-hold) loop holds the error dynamics s^2 + kd s + kp only while
        # |pole| h << 1; declared so the master warns about a step too coarse for the gains
        # (defaults: poles at -20 rad/s, max_step 10 ms; the paper runs 2 ms).
        disc = kd * kd - 4.0 * kp
        fastest = (kd + math.sqrt(disc)) / 2.0 if disc >= 0.0 else math.sqrt(kp)
        self.max_step: float | None = 0.2 / fastest if mode == "torque" else None
        self._p_u_prev = 0.0
        self._t_last = -math.inf
        self._p_u_last = 0.0
        # Bound once, so step() does no attribute lookups into the parameter object.  The step's
        # cost is its arithmetic (~85 float operations, 1.8 of its ~3.4 us in _constraint_terms on
        # the loaded shared machine, measured): binding saves no measurable time.
        P = self.params
        self._plant = (P.k0, P.k1, P.k2, P.gu, P.ga)
        # generated=True: the same law as CasADi-generated C, a native block (pysim.acrobot.vnhc_c),
        # compiled at reset or the first step (not at load: a loaded system stays free of
        # libraries and picklable).
        self.generated = bool(generated)
        self._native: Any = None
        if self.generated:
            self.step = self._step_generated  # type: ignore[method-assign]
        elif mode == "torque":  # no mode test, no nested call, no tuple unpacking per sample
            self.step = self._step_torque  # type: ignore[method-assign]

    # -- block protocol -------------------------------------------------
    def reset(self, t0: float, u: np.ndarray) -> None:
        """Seed the one-sample memory of setpoint mode with the initial momentum."""
        p_u, _ = self._momenta(u)
        self._p_u_prev = p_u
        self._p_u_last = p_u
        self._t_last = -math.inf
        if self.generated:
            state = self._native_step().state
            state.p_u_prev = state.p_u_last = p_u
            state.t_last = -math.inf

    def native_step(self) -> Any:
        """The C step (:mod:`pysim.cosim.native_block`) when ``generated``, else None."""
        return self._native_step() if self.generated else None

    def native_error(self, code: int, u: np.ndarray) -> BaseException:
        """The exception of the C step's error ``code`` (vnhc_block.c), the Python step's own."""
        if code == 1:
            return _I_not_finite(float(u[4]))
        return RuntimeError(f"the generated VNHC controller returned error code {code}")

    def _native_step(self) -> Any:
        if self._native is None:
            from pysim.acrobot.vnhc_c import native_step

            self._native = native_step(self.mode, self._plant, self.qbar_a, self.kp, self.kd, self.tau_max,
                                       self.q_a_limit, self.native_error)
        return self._native

    def _momenta(self, u: np.ndarray) -> tuple[float, float]:
        _, q_a, dq_u, dq_a, _ = u.tolist()
        return self._momenta_of(q_a, dq_u, dq_a)

    def _momenta_of(self, q_a: float, dq_u: float, dq_a: float) -> tuple[float, float]:
        k0, k1, k2, _, _ = self._plant
        return momenta(k0, k1, k2, q_a, dq_u, dq_a)

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        """Compute the servo setpoint for sample t (no allocation).  A torque-mode controller
        replaces this in ``__init__`` by :meth:`_step_torque` (or :meth:`_step_generated`)."""
        q_u, q_a, dq_u, dq_a, I = u.tolist()  # the inputs read once, as Python floats
        if not isfinite(I):
            raise _I_not_finite(I)
        # setpoint: use p_u of the previous sample; repeated calls at the same t
        # (e.g. master initialisation passes) must not shift the memory.
        if t > self._t_last:
            if self._t_last != -math.inf:
                self._p_u_prev = self._p_u_last
            self._t_last = t
        k0, k1, k2, _, _ = self._plant
        ref, p_u, h = _setpoint_terms(k0, k1, k2, self.qbar_a, I, q_a, dq_u, dq_a, self._p_u_prev)
        self._p_u_last = p_u
        if ref > self.q_a_limit:
            ref = self.q_a_limit
        elif ref < -self.q_a_limit:
            ref = -self.q_a_limit
        y[0] = ref
        y[1] = p_u
        y[2] = h

    def _step_torque(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        """The block's step in torque mode (eq. 14), the plant constants as locals (0.2 us
        cheaper per sample than attribute lookups, measured)."""
        q_u, q_a, dq_u, dq_a, I = u.tolist()
        if not isfinite(I):
            raise _I_not_finite(I)
        k0, k1, k2, gu, ga = self._plant
        e, de, E, H, p_u = _constraint_terms(k0, k1, k2, gu, ga, self.qbar_a, I, q_u, q_a, dq_u, dq_a)
        tau = -(E + self.kp * e + self.kd * de) / H
        tau_max = self.tau_max
        if tau > tau_max:
            tau = tau_max
        elif tau < -tau_max:
            tau = -tau_max
        y[0] = tau
        y[1] = p_u
        y[2] = e

    def _step_generated(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        """:meth:`step` in either mode as generated C (one foreign call; the native core calls the
        same function directly)."""
        self._native_step()(t, u, y)
