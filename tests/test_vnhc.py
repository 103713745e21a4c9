"""VNHC controller: derivation (E, H), closed loop on an independent plant, block behaviour.

The plant is a Lagrangian model of the general acrobot written here from the
paper's Sec. V formulas (not the module under test), integrated with scipy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pysim.acrobot.dynamics import AcrobotParams
from pysim.acrobot.summary import summarize
from pysim.acrobot.vnhc import SERVO_LIMIT_RAD, VNHCController, constraint_terms
from tests.reference_acrobot import TABLE_I as D
from tests.reference_acrobot import mass_matrix, p_u_of, plant

MU, MA, LU, LCU, LCA, JU, JA, G = (D[k] for k in ("m_u", "m_a", "l_u", "l_cu", "l_ca", "J_u", "J_a", "g"))


def M_of(qa: float) -> tuple[float, float, float]:
    return mass_matrix(D, qa)


def on_manifold(qu: float, pu: float, I: float) -> list[float]:
    """State with h = 0 and dh/dt = 0 (the paper's 'initialized on the constraint manifold')."""
    qa = math.atan(I * pu)
    m11, m12, m22 = M_of(qa)
    det = m11 * m22 - m12 * m12
    Vu = G * (MA * LCA * math.sin(qu + qa) + (MA * LU + MU * LCU) * math.sin(qu))
    f1 = I / (1 + (I * pu) ** 2)
    pa = (det * f1 * (-Vu) + m12 * pu) / m11  # dq_a = f' dp_u
    dqu = (m22 * pu - m12 * pa) / det
    dqa = (m11 * pa - m12 * pu) / det
    return [qu, qa, dqu, dqa]


def closed_loop(ctrl: VNHCController, I: float, x0, T: float, dt_out: float = 0.002):
    """Closed loop with a constant gain I on the controller's input port."""
    u = np.zeros(5)
    y = np.zeros(3)
    u[4] = I

    def rhs(t, x):
        u[:4] = x
        ctrl.step(t, u, y)
        return plant(x, y[0])

    t_eval = np.arange(0.0, T + 1e-12, dt_out)
    sol = solve_ivp(rhs, (0.0, T), x0, t_eval=t_eval, rtol=1e-8, atol=1e-10, max_step=0.01)
    assert sol.success
    X = sol.y
    taus, hs = np.empty(X.shape[1]), np.empty(X.shape[1])
    for i in range(X.shape[1]):
        u[:4] = X[:, i]
        ctrl.step(sol.t[i], u, y)
        taus[i], hs[i] = y[0], y[2]
    pu = np.array([p_u_of(X[:, i]) for i in range(X.shape[1])])
    return sol.t, X, pu, taus, hs


def torque_ctrl(**kw) -> VNHCController:
    return VNHCController(mode="torque", model=D, **kw)


def test_E_H_match_finite_differences_of_independent_plant():
    """ddot e along the plant flow with constant tau equals E + H tau."""
    P = AcrobotParams.from_mapping(D)
    rng = np.random.default_rng(7)
    I, qbar = 10.0, 1.0
    for _ in range(6):
        x0 = [float(rng.uniform(-3, 3)), float(rng.uniform(-1, 1)), float(rng.uniform(-5, 5)),
              float(rng.uniform(-5, 5))]
        m11, m12, m22 = M_of(x0[1])
        e, de, E, H = constraint_terms(P, qbar, I, *x0)
        for tau in (0.0, 0.3):
            # integrate forwards and backwards from x0 for a central difference
            hstep = 1e-4
            fw = solve_ivp(lambda t, x, tau=tau: plant(x, tau), (0, hstep), x0, rtol=1e-13, atol=1e-15, method="DOP853")
            bw = solve_ivp(lambda t, x, tau=tau: plant(x, tau), (0, -hstep), x0, rtol=1e-13, atol=1e-15, method="DOP853")

            def e_of(x):
                return x[1] - qbar * math.atan(I * p_u_of(x))
            ep, em = e_of(fw.y[:, -1]), e_of(bw.y[:, -1])
            assert e_of(x0) == pytest.approx(e, abs=1e-12)
            assert (ep - em) / (2 * hstep) == pytest.approx(de, rel=1e-5, abs=1e-6)
            dde_fd = (ep - 2 * e + em) / hstep**2
            assert dde_fd == pytest.approx(E + H * tau, rel=2e-4, abs=2e-3), (x0, tau)
        assert H == pytest.approx(m11 / (m11 * m22 - m12 * m12), rel=1e-12) and H > 0


def test_torque_mode_converges_from_off_manifold():
    ctrl = torque_ctrl()
    x0 = [0.5, -0.6, 1.0, 2.0]  # h(0) ~ -0.6 - atan(...) : far off the constraint
    t, X, pu, taus, hs = closed_loop(ctrl, 10.0, x0, 2.0)
    assert abs(hs[0]) > 0.3
    late = t >= 1.0
    print("max |h| after 1 s:", np.max(np.abs(hs[late])))
    assert np.max(np.abs(hs[late])) < 1e-3


@pytest.mark.slow
def test_fig5_injection_rotates_with_pu_near_016():
    """Paper Fig. 5: Table I, I = 10, start on the manifold at (pi/32, 0)."""
    ctrl = torque_ctrl()
    t, X, pu, taus, hs = closed_loop(ctrl, 10.0, on_manifold(math.pi / 32, 0.0, 10.0), 30.0)
    s = summarize(t, X[0], X[1], pu, taus, D)
    print("Fig5: onset", s["rotation_onset_s"], "pu_at_onset", s["pu_at_onset"], "first_exit",
          s["first_exit_s"], "final_departure", s["final_departure_s"], "max|tau|", s["max_abs_tau"],
          "max|qa|", s["max_abs_qa"])
    assert np.max(np.abs(hs)) < 1e-6  # stays on the manifold
    assert s["rotation_onset_s"] is not None and s["rotation_onset_s"] < 30.0
    assert 0.13 <= s["pu_at_onset"] <= 0.19
    assert s["pu_at_onset"] < 0.1815  # the paper's point: rotation starts below the nominal E_pi crossing


@pytest.mark.slow
def test_dissipation_from_rotation_stops_rotating():
    """Paper Fig. 7: I = -10 from (0, 0.18) on the manifold: slows down, stops rotating, decays."""
    ctrl = torque_ctrl()
    t, X, pu, taus, hs = closed_loop(ctrl, -10.0, on_manifold(0.0, 0.18, -10.0), 30.0)
    s = summarize(t, X[0], X[1], pu, taus, D)
    qu = np.unwrap(X[0])
    turns = np.floor((qu + math.pi) / (2 * math.pi))
    last_turn_change = t[np.nonzero(np.diff(turns))[0][-1]] if np.any(np.diff(turns)) else None
    print("Dissipation: n_rotations", s["n_rotations"], "last pi-crossing", last_turn_change,
          "final_entry", s["final_entry_s"], "E_final", s["E_final"], "E_pi", s["E_pi"])
    assert s["n_rotations"] >= 1  # it does start as a rotation
    assert last_turn_change is not None and last_turn_change < 15.0
    assert s["E_final"] < 0.05 * s["E_pi"]
    assert max(s["last_peaks_abs_qu"]) < 0.3


def test_tau_saturation():
    ctrl = torque_ctrl(tau_max=0.01)
    u = np.array([0.5, -0.6, 1.0, 2.0, 10.0])
    y = np.zeros(3)
    ctrl.step(0.0, u, y)
    assert abs(y[0]) == pytest.approx(0.01)
    free = torque_ctrl()
    y2 = np.zeros(3)
    free.step(0.0, u, y2)
    assert abs(y2[0]) > 0.01 and np.sign(y2[0]) == np.sign(y[0])


def test_I_comes_from_the_input_port_only():
    u = np.array([0.2, 0.1, 1.0, 0.5, 10.0])
    y = np.zeros(3)
    ctrl = torque_ctrl()
    ctrl.step(0.0, u, y)
    assert y[2] == pytest.approx(0.1 - math.atan(10.0 * y[1]))
    tau_10 = y[0]
    u[4] = -3.0
    ctrl.step(0.002, u, y)
    assert y[2] == pytest.approx(0.1 - math.atan(-3.0 * y[1]))  # the port value is what counts
    assert y[0] != pytest.approx(tau_10)
    u[4] = np.nan
    with pytest.raises(ValueError, match="I"):
        ctrl.step(0.004, u, y)
    for removed in ({"I": 10.0}, {"I_source": "param"}):  # no second way to set I
        with pytest.raises(TypeError):
            VNHCController(mode="torque", model=D, **removed)


def test_setpoint_uses_previous_momentum_and_saturates():
    c = VNHCController(mode="setpoint", model=D)
    assert c.outputs == ("q_a_ref", "p_u", "h")
    assert SERVO_LIMIT_RAD == pytest.approx(math.radians(308 * 300 / 1023))
    assert SERVO_LIMIT_RAD == pytest.approx(1.5764, abs=1e-4)
    y = np.zeros(3)
    u0 = np.array([0.0, 0.0, 0.0, 0.0, 10.0])
    c.reset(0.0, u0)
    c.step(0.0, u0, y)
    assert y[0] == 0.0
    u1 = np.array([0.1, 0.0, 5.0, 0.0, 10.0])
    pu1 = M_of(0.0)[0] * 5.0
    c.step(0.002, u1, y)
    assert y[0] == 0.0  # still the previous sample's p_u (= 0)
    assert y[1] == pytest.approx(pu1)
    c.step(0.002, u1, y)  # a repeated call at the same time must not shift the memory
    assert y[0] == 0.0
    c.step(0.004, u1, y)
    assert y[0] == pytest.approx(math.atan(10.0 * pu1))
    big = np.array([0.1, 0.0, 1e4, 0.0, 1e3])
    lim = VNHCController(mode="setpoint", q_a_limit=0.5, model=D)
    lim.reset(0.0, big)
    lim.step(0.0, big, y)
    assert y[0] == pytest.approx(0.5)


def test_constructor_errors_are_explicit():
    with pytest.raises(ValueError, match="mode"):
        VNHCController(mode="position", model=D)
    with pytest.raises(ValueError, match="model"):
        VNHCController(mode="torque")
    with pytest.raises(KeyError, match="J_a"):
        VNHCController(model={k: v for k, v in D.items() if k != "J_a"})
