"""The exported FMUs against independent references: the paper's Hamiltonian equations in scipy,
closed-form PID responses and python-control's frequency response of s/(T s + 1)."""

from __future__ import annotations

import math

import control
import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from tests.reference_acrobot import TABLE_I, hamiltonian_rhs, plant

H = 0.002  # communication step, 500 Hz

# ------------------------------------------------------------------ independent reference (paper, eq. 6 generalized)

def run_acrobot(open_slave, seconds: float, torque=None, start=None, params=None, h: float = H):
    """Step the Acrobot FMU (2 ms unless h says otherwise); torque(k) gives the torque held over step k."""
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(**(params or {}))
    s.set(**(start or {}))
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    names = ("q_u", "q_a", "dq_u", "dq_a", "p_u", "p_a", "E")
    n = round(seconds / h)
    out = np.empty((n + 1, len(names)))
    out[0] = s.get(*names)
    for k in range(n):
        if torque is not None:
            s.set(tau=torque(k))
        s.fmu.doStep(k * h, h)
        out[k + 1] = s.get(*names)
    return out


def reference_acrobot(seconds: float, q_u0: float, torque=None, params=None):
    """The reference trajectory sampled every 2 ms, with the torque held over each step."""
    p = dict(TABLE_I, **(params or {}))
    n = round(seconds / H)
    x = np.array([q_u0, 0.0, 0.0, 0.0])
    _, to_velocity = hamiltonian_rhs(p, 0.0)
    states = [np.concatenate([x[:2], to_velocity(x)])]
    if torque is None:
        rhs, _ = hamiltonian_rhs(p, 0.0)
        sol = solve_ivp(rhs, (0, seconds), x, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=np.arange(n + 1) * H)
        return np.array([np.concatenate([xx[:2], to_velocity(xx)]) for xx in sol.y.T])
    for k in range(n):
        rhs, _ = hamiltonian_rhs(p, torque(k))
        x = solve_ivp(rhs, (k * H, (k + 1) * H), x, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
        states.append(np.concatenate([x[:2], to_velocity(x)]))
    return np.array(states)


# ------------------------------------------------------------------ Acrobot

def test_every_fmu_passes_fmpy_validation(fmu_dir):
    for model in ("Acrobot", "PointMassAcrobot", "ServoPID", "WashoutFilter"):
        assert validate_fmu(str(fmu_dir / f"{model}.fmu")) == [], model


def test_model_description_has_units_descriptions_and_default_experiment(fmu_dir):
    md = fmpy.read_model_description(fmu_dir / "Acrobot.fmu")
    assert md.defaultExperiment.stepSize == "0.002" or float(md.defaultExperiment.stepSize) == 0.002
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["m_u"].causality == "parameter" and by_name["m_u"].unit == "kg"
    assert float(by_name["m_u"].start) == pytest.approx(0.2112)
    assert by_name["tau"].causality == "input" and by_name["tau"].unit == "N.m"
    assert by_name["q_u"].causality == "output" and by_name["q_u"].initial == "exact"
    assert by_name["E"].causality == "output" and by_name["E"].unit == "J"
    assert all(v.description for v in md.modelVariables), "every variable documents itself"
    assert md.coSimulation is not None and md.modelExchange is not None
    assert md.numberOfContinuousStates == 4
    assert [d.variable.name for d in md.derivatives] == ["der(q_u)", "der(q_a)", "der(dq_u)", "der(dq_a)"]
    assert by_name["der(dq_u)"].unit == "rad/s2" and by_name["der(dq_u)"].derivative.name == "dq_u"


def test_simulate_fmu_runs_the_acrobot(fmu_dir):
    result = fmpy.simulate_fmu(fmu_dir / "Acrobot.fmu", start_values={"q_u": 0.5}, stop_time=1.0, output=["q_u", "E"])
    assert result["time"][1] - result["time"][0] == pytest.approx(0.002)  # DefaultExperiment stepSize
    assert np.all(np.abs(result["q_u"]) <= 0.5 + 1e-9) and result["q_u"][-1] != pytest.approx(0.5)


@pytest.mark.slow
def test_free_swing_matches_the_hamiltonian_reference(open_slave):
    fmu = run_acrobot(open_slave, 10.0, start={"q_u": 0.5})
    ref = reference_acrobot(10.0, 0.5)
    err = np.max(np.abs(fmu[:, :4] - ref), axis=0)
    print("free swing max |error| (q_u, q_a, dq_u, dq_a):", err)
    assert np.max(err) < 1e-6
    assert np.ptp(fmu[:, 1]) > 0.1, "the free leg swings: the test exercises the coupling"


def test_a_long_communication_step_is_as_accurate_as_2ms(open_slave):
    """fmi2DoStep bounds its RK4 sub-step by max_internal_step (0.5 ms), so a 0.1 s step runs
    200 sub-steps and lands where the 2 ms run and the scipy reference are; with the bound
    raised to the whole step (one RK4 step of 0.1 s) the same swing is visibly wrong."""
    seconds, h = 5.0, 0.1
    every = round(h / H)
    ref = reference_acrobot(seconds, 0.5)[::every]
    fine = run_acrobot(open_slave, seconds, start={"q_u": 0.5})[::every, :4]
    coarse = run_acrobot(open_slave, seconds, start={"q_u": 0.5}, h=h)[:, :4]
    one_rk4 = run_acrobot(open_slave, seconds, start={"q_u": 0.5}, h=h, params={"max_internal_step": h})[:, :4]
    err_fine, err_coarse = np.max(np.abs(fine - ref)), np.max(np.abs(coarse - ref))
    err_one = np.max(np.abs(one_rk4 - ref))
    print(f"free swing, 5 s, max |error| vs scipy: h = 2 ms {err_fine:.2e}, h = 0.1 s {err_coarse:.2e}, "
          f"h = 0.1 s as one RK4 step {err_one:.2e}")
    assert len(coarse) == len(ref) == 51
    assert err_fine < 1e-7 and err_coarse < 1e-7
    assert np.max(np.abs(coarse - fine)) < 1e-7
    assert err_one > 1e3 * err_coarse, "the bound is what makes the long step accurate"


def test_a_2ms_step_runs_exactly_four_sub_steps(open_slave):
    """h / max_internal_step = 0.002 / 0.0005 is 4 up to rounding: one 2 ms step must equal four
    0.5 ms steps bit for bit (a fifth sub-step would change the last digits), which keeps every
    result from the fixed-count integrator of earlier versions unchanged."""
    start = {"q_u": 0.5, "q_a": 0.3, "dq_u": 1.0, "dq_a": -2.0}
    one = run_acrobot(open_slave, 0.2, start=start)
    four = run_acrobot(open_slave, 0.2, start=start, h=H / 4)[::4]
    assert np.array_equal(one[:, :4], four[:, :4])
    five = run_acrobot(open_slave, 0.2, start=start, params={"max_internal_step": H / 4 * (1 - 1e-6)})
    assert not np.array_equal(one[:, :4], five[:, :4]), "a fifth sub-step is visible in the states"


def test_integrator_order_6_is_sixth_order_and_beats_rk4_per_evaluation(open_slave):
    """integrator_order = 6 runs Butcher's method: halving its sub-step divides the error against
    scipy by ~2^6 (RK4's would be 2^4), and one 2 ms step of it (7 evaluations) lands closer to the
    converged solution (itself at 0.25 ms: the scipy reference's own error, ~3e-9 rad here, is too
    large to rank the two) than RK4's four 0.5 ms sub-steps (16 evaluations)."""
    seconds, h = 5.0, 0.02
    every = round(h / H)
    ref = reference_acrobot(seconds, 0.5)
    rk6 = {m: run_acrobot(open_slave, seconds, start={"q_u": 0.5}, h=h,
                          params={"integrator_order": 6, "max_internal_step": m})[:, :4] for m in (h, h / 2)}
    err = {m: np.max(np.abs(x - ref[::every])) for m, x in rk6.items()}
    assert 30 < err[h] / err[h / 2] < 130, err
    rk4 = run_acrobot(open_slave, seconds, start={"q_u": 0.5})[:, :4]
    rk6_2ms, converged = (run_acrobot(open_slave, seconds, start={"q_u": 0.5},
                                      params={"integrator_order": 6, "max_internal_step": m})[:, :4] for m in (H, H / 8))
    err_rk4, err_rk6 = np.max(np.abs(rk4 - converged)), np.max(np.abs(rk6_2ms - converged))
    print(f"5 s free swing: RK6 at {h} / {h / 2} s: {err[h]:.2e} / {err[h / 2]:.2e}; at 2 ms {err_rk6:.2e}, "
          f"RK4 at 0.5 ms {err_rk4:.2e} (both against RK6 at 0.25 ms)")
    assert err_rk6 < err_rk4 / 3


def test_integrator_order_is_tunable_between_steps(open_slave):
    """Set after initialization, the order applies from the next step on, as max_internal_step does."""
    start = {"q_u": 0.5, "q_a": 0.3, "dq_u": 1.0, "dq_a": -2.0}
    from_start = run_acrobot(open_slave, 0.1, start=start, params={"integrator_order": 6})
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(**start)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.set(integrator_order=6)
    for k in range(50):
        s.fmu.doStep(k * H, H)
    assert s.get("q_u", "q_a", "dq_u", "dq_a") == list(from_start[-1, :4])
    assert not np.array_equal(from_start, run_acrobot(open_slave, 0.1, start=start)), "the order changes the result"


@pytest.mark.parametrize("name, value, message", [
    ("max_internal_step", 0.0, "max_internal_step = 0 is outside its range [1e-09, inf]"),
    ("max_internal_step", -1e-3, "max_internal_step = -0.001 is outside its range [1e-09, inf]"),
    ("integrator_order", 5.0, "integrator_order = 5; set 4 (RK4) or 6 (Butcher's 6th-order method)"),
    ("integrator_order", 8.0, "integrator_order = 8 is outside its range [4, 6]"),
])
def test_a_bad_integrator_parameter_is_refused_by_name(open_slave, name, value, message):
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(**{name: value})
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        s.fmu.exitInitializationMode()
    assert any(message in m for m in s.logs), s.logs


def test_too_many_sub_steps_are_refused_with_the_fix(open_slave):
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(max_internal_step=1e-9)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        s.fmu.doStep(0.0, 1.0)
    assert any("needs 1e+09 sub-steps" in m and "raise max_internal_step" in m for m in s.logs), s.logs
    s.set(max_internal_step=0.5e-3)
    s.fmu.doStep(0.0, 0.002)  # the step was refused, not the instance


@pytest.mark.slow
def test_time_varying_torque_matches_the_reference(open_slave):
    def torque(k):
        return 0.01 * math.sin(2 * math.pi * 1.3 * k * H) + 0.004 * math.cos(7.0 * k * H)

    fmu = run_acrobot(open_slave, 10.0, torque=torque, start={"q_u": 0.5})
    ref = reference_acrobot(10.0, 0.5, torque=torque)
    err = np.max(np.abs(fmu[:, :4] - ref), axis=0)
    print("forced swing max |error|:", err, "q_a range", np.ptp(fmu[:, 1]))
    assert np.max(err) < 1e-6


def test_momenta_and_energy_outputs_follow_the_paper(open_slave):
    fmu = run_acrobot(open_slave, 1.0, start={"q_u": 0.5, "q_a": 0.3, "dq_u": 1.0, "dq_a": -2.0})
    p = TABLE_I
    qu, qa, dqu, dqa, pu, pa, E = fmu[-1]
    m11 = (p["m_a"] * p["l_u"] ** 2 + 2 * p["m_a"] * p["l_u"] * p["l_ca"] * math.cos(qa) + p["m_a"] * p["l_ca"] ** 2
           + p["m_u"] * p["l_cu"] ** 2 + p["J_u"] + p["J_a"])
    m12 = p["m_a"] * p["l_ca"] ** 2 + p["m_a"] * p["l_u"] * p["l_ca"] * math.cos(qa) + p["J_a"]
    m22 = p["m_a"] * p["l_ca"] ** 2 + p["J_a"]
    assert pu == pytest.approx(m11 * dqu + m12 * dqa, rel=1e-12)
    assert pa == pytest.approx(m12 * dqu + m22 * dqa, rel=1e-12)
    V = p["g"] * (p["m_a"] * p["l_ca"] * (1 - math.cos(qu + qa))
                  + (p["m_a"] * p["l_u"] + p["m_u"] * p["l_cu"]) * (1 - math.cos(qu)))
    assert E == pytest.approx(0.5 * (dqu * pu + dqa * pa) + V, rel=1e-12)


def test_energy_is_conserved_without_friction(open_slave):
    fmu = run_acrobot(open_slave, 30.0, start={"q_u": 1.0, "q_a": 0.5})
    E = fmu[:, 6]
    drift = np.max(np.abs(E - E[0])) / E[0]
    print(f"relative energy drift over 30 s: {drift:.3e}")
    assert drift < 1e-6


def test_gravity_scales_time_as_the_physics_says(open_slave):
    """With g -> 4 g every frictionless trajectory runs twice as fast: q(t; 4g) = q(2t; g)."""
    slow = run_acrobot(open_slave, 4.0, start={"q_u": 0.7})
    fast = run_acrobot(open_slave, 2.0, start={"q_u": 0.7}, params={"g": 4 * 9.81})
    assert np.max(np.abs(fast[:, 0] - slow[::2, 0])) < 1e-6
    assert np.max(np.abs(fast[:, 0] - slow[: len(fast), 0])) > 0.1, "the change is visible"


def test_pivot_friction_dissipates_energy_at_the_rate_b_dq2(open_slave):
    b_u = 0.002
    fmu = run_acrobot(open_slave, 10.0, start={"q_u": 1.0}, params={"b_u": b_u})
    E, dqu = fmu[:, 6], fmu[:, 2]
    assert np.all(np.diff(E) <= 1e-12), "energy never increases"
    # dE/dt = -b_u dq_u^2 (the hip is free and frictionless); integrate with the trapezoid rule
    lost = np.trapezoid(b_u * dqu**2, dx=H)
    assert E[0] - E[-1] == pytest.approx(lost, rel=1e-3)
    assert E[-1] < 0.8 * E[0]


def test_point_mass_preset_matches_the_simplified_acrobot(open_slave):
    """eq. (3)-(4): M = m l^2 [[3 + 2 c_a, 1 + c_a], [1 + c_a, 1]], V = -m g l (2 c_u + c_ua) + const."""
    s = open_slave("PointMassAcrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(m=0.3, l=0.2, q_u=0.4, q_a=0.2, dq_u=0.5, dq_a=0.1)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    pu, pa, E = s.get("p_u", "p_a", "E")
    m, l, g, qa, qu = 0.3, 0.2, 9.81, 0.2, 0.4
    ml2 = m * l * l
    M = ml2 * np.array([[3 + 2 * math.cos(qa), 1 + math.cos(qa)], [1 + math.cos(qa), 1]])
    p = M @ [0.5, 0.1]
    assert [pu, pa] == pytest.approx(p, rel=1e-12)
    V = -m * g * l * (2 * math.cos(qu) + math.cos(qu + qa)) + 3 * m * g * l
    assert E == pytest.approx(0.5 * p @ [0.5, 0.1] + V, rel=1e-12)


# ------------------------------------------------------------------ ServoPID

SERVO = dict(k_p=5.0, k_i=20.0, k_d=0.1, T_d=0.004, T_t=0.05, tau_max=2.6)


def run_servo(open_slave, q_ref, q_meas, seconds):
    s = open_slave("ServoPID")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    n = round(seconds / H)
    tau = np.empty(n + 1)
    tau[0] = s.get("tau")[0]
    s.set(q_ref=q_ref, q_meas=q_meas)
    for k in range(n):
        s.fmu.doStep(k * H, H)
        tau[k + 1] = s.get("tau")[0]
    return tau


def test_servo_step_response_matches_the_closed_form_pid(open_slave):
    """Unsaturated step of 0.01 rad: tau = k_p e + k_i e t + (k_d e / T_d) exp(-t / T_d)."""
    e = 0.01
    tau = run_servo(open_slave, e, 0.0, 0.5)
    t = np.arange(len(tau)) * H
    p = SERVO
    ref = p["k_p"] * e + p["k_i"] * e * t + p["k_d"] * e / p["T_d"] * np.exp(-t / p["T_d"])
    assert tau[0] == 0.0
    assert np.max(np.abs(tau[1:] - ref[1:])) < 1e-6


def test_servo_saturates_and_the_integrator_does_not_wind_up(open_slave):
    """A 0.8 rad error for 1 s saturates at tau_max, then the error vanishes.

    Reference: the PID with back-calculation written out here and integrated by scipy. Without
    anti-windup the integrator would reach k_i e t = 16 N.m and hold the torque at +tau_max
    long after the error vanished.
    """
    e0, t_switch, t_end = 0.8, 1.0, 1.2  # k_p e0 = 4 N.m: saturated throughout
    p = SERVO
    s = open_slave("ServoPID")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    n_switch, n = round(t_switch / H), round(t_end / H)
    tau = np.empty(n + 1)
    tau[0] = s.get("tau")[0]
    for k in range(n):
        s.set(q_ref=e0 if k < n_switch else 0.0, q_meas=0.0)
        s.fmu.doStep(k * H, H)
        tau[k + 1] = s.get("tau")[0]

    def sat(u):
        return max(-p["tau_max"], min(p["tau_max"], u))

    def rhs_for(e):
        def rhs(t, x):
            xd, I = x
            u = p["k_p"] * e + I + p["k_d"] * (e - xd) / p["T_d"]
            return [(e - xd) / p["T_d"], p["k_i"] * e + (sat(u) - u) / p["T_t"]]
        return rhs

    def torque(e, x):
        return sat(p["k_p"] * e + x[1] + p["k_d"] * (e - x[0]) / p["T_d"])

    t1 = np.arange(1, n_switch + 1) * H
    a = solve_ivp(rhs_for(e0), (0, t_switch), [0.0, 0.0], method="LSODA", rtol=1e-11, atol=1e-12, t_eval=t1)
    t2 = np.arange(n_switch + 1, n + 1) * H
    b = solve_ivp(rhs_for(0.0), (t_switch, t_end), a.y[:, -1], method="LSODA", rtol=1e-11, atol=1e-12, t_eval=t2)
    ref = np.array([torque(e0, x) for x in a.y.T] + [torque(0.0, x) for x in b.y.T])
    err = np.max(np.abs(tau[1:] - ref))
    print(f"saturated servo: max |tau - reference| = {err:.2e} N.m; torque 0.2 s after the error vanished {tau[-1]:.4f}")
    assert np.all(tau[1:n_switch + 1] == pytest.approx(p["tau_max"]))
    assert a.y[1, -1] == pytest.approx(p["tau_max"] - p["k_p"] * e0 + p["k_i"] * e0 * p["T_t"], abs=1e-6)
    assert err < 1e-3
    assert abs(tau[-1]) < 1.0, "the torque recovers: the integrator did not wind up"


# ------------------------------------------------------------------ WashoutFilter

def washout(open_slave, inputs, h):
    """Drive the WashoutFilter with inputs[k] held over step k; return dq_u at each step end."""
    s = open_slave("WashoutFilter")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    y = np.empty(len(inputs))
    vr_in, vr_out = [s.vr["q_u"]], [s.vr["dq_u"]]
    for k, u in enumerate(inputs):
        s.fmu.setReal(vr_in, [u])
        s.fmu.doStep(k * h, h)
        y[k] = s.fmu.getReal(vr_out)[0]
    return y


# 0.5 Hz is the longest run (slow tier)
@pytest.mark.parametrize("freq_hz", [pytest.param(0.5, marks=pytest.mark.slow), 1.0, 2.0, 5.0, 10.0, 20.0])
def test_washout_gain_and_phase_match_s_over_Ts_plus_1(open_slave, freq_hz):
    """The model is the continuous washout: checked with a communication step fine enough
    (50 us) that sampling does not matter; the 2 ms behaviour is the next test."""
    T, h = 0.01, 5e-5
    w = 2 * math.pi * freq_hz
    n = round((0.1 + 2 / freq_hz) / h)  # 10 T to settle, then two periods to fit
    # The input is held over each step; sampling it at the step midpoint puts the held
    # signal's fundamental in phase with sin(w t).
    u = np.sin(w * (np.arange(n) + 0.5) * h)
    y = washout(open_slave, u, h)
    t_end = np.arange(1, n + 1) * h
    keep = t_end > t_end[-1] - 2 / freq_hz
    A = np.column_stack([np.sin(w * t_end[keep]), np.cos(w * t_end[keep])])
    a, b = np.linalg.lstsq(A, y[keep], rcond=None)[0]
    gain, phase = math.hypot(a, b), math.atan2(b, a)
    ref_mag, ref_phase, _ = control.frequency_response(control.tf([1, 0], [T, 1]), [w])
    ref_gain, ref_ph = float(np.squeeze(ref_mag)), float(np.squeeze(ref_phase))
    print(f"{freq_hz} Hz: gain {gain:.5f} vs {ref_gain:.5f} ({gain / ref_gain - 1:+.2%}), "
          f"phase {phase:.5f} vs {ref_ph:.5f} rad ({phase / ref_ph - 1:+.2%})")
    assert gain == pytest.approx(ref_gain, rel=0.01)
    assert phase == pytest.approx(ref_ph, rel=0.01)


def test_washout_at_2ms_is_the_exact_sampled_filter(open_slave):
    """At the 500 Hz communication step the FMU's samples are exactly those of the continuous
    filter under a zero-order hold, read at the end of each step: a z^-1 G_zoh(z) with
    a = exp(-h/T) (python-control's c2d). Its low-frequency gain is a h / (T (1 - a)) = 0.903
    for T = 10 ms: a co-simulation master reading the estimate once per step sees this."""
    T = 0.01
    rng = np.random.default_rng(1)
    u = np.cumsum(rng.normal(0, 0.01, 3000))
    y = washout(open_slave, u, H)
    g_zoh = control.sample_system(control.tf([1, 0], [T, 1]), H, method="zoh")
    a = math.exp(-H / T)
    g_read = g_zoh * control.tf([a], [1, 0], H)
    _, ref = control.forced_response(g_read, T=np.arange(len(u)) * H, U=u)
    ref = np.concatenate([ref[1:], [np.nan]])  # y[k] is the sample at the end of step k
    # agreement to the RK4 error of the FMU (4 sub-steps of 0.5 ms), far below the 10 % sampling effect
    assert np.max(np.abs(y[:-1] - ref[:-1])) < 1e-6 * np.max(np.abs(y))
    assert a * H / (T * (1 - a)) == pytest.approx(0.9033, abs=1e-4)


def test_washout_starts_at_rest_on_a_constant_angle(open_slave):
    """The initial equations put the filter in steady state: no velocity spike at t = 0."""
    s = open_slave("WashoutFilter")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(q_u=0.4, q_a=-0.2)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    assert s.get("dq_u", "dq_a") == [0.0, 0.0]
    s.fmu.doStep(0.0, H)
    assert s.get("dq_u", "dq_a") == [0.0, 0.0]


def test_outputs_are_consistent_during_initialization(open_slave):
    """A master initializing connected components reads outputs in initialization mode:
    the momenta and energy must already follow from the start values set."""
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(q_u=0.5, q_a=0.2, dq_u=1.0, dq_a=-1.0)
    s.fmu.enterInitializationMode()
    during = s.get("p_u", "p_a", "E")
    s.fmu.exitInitializationMode()
    after = s.get("p_u", "p_a", "E")
    assert during == after and during[0] != 0.0


def test_model_exchange_matches_co_simulation(fmu_dir):
    """The same FMU as Model Exchange, integrated by fmpy's CVode, follows the same free swing."""
    cs = fmpy.simulate_fmu(fmu_dir / "Acrobot.fmu", start_values={"q_u": 0.5}, stop_time=10.0, output=["q_u", "E"])
    me = fmpy.simulate_fmu(fmu_dir / "Acrobot.fmu", fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                           output_interval=H, start_values={"q_u": 0.5}, stop_time=10.0, output=["q_u", "E"])
    err = np.max(np.abs(np.interp(cs["time"], me["time"], me["q_u"]) - cs["q_u"]))
    print(f"Model Exchange (CVode, rtol 1e-10) vs Co-Simulation: max |q_u error| = {err:.2e} rad")
    assert err < 1e-5
    assert np.max(np.abs(me["E"] - me["E"][0])) < 1e-6 * me["E"][0]


def test_model_exchange_solves_the_initial_equations(fmu_dir):
    w = fmpy.simulate_fmu(fmu_dir / "WashoutFilter.fmu", fmi_type="ModelExchange", start_values={"q_u": 0.3},
                          stop_time=0.1, output=["x_u", "dq_u"])
    assert np.all(w["x_u"] == 0.3) and np.all(w["dq_u"] == 0.0)


def test_derivatives_read_after_a_step_and_a_set_follow_the_newest_input(open_slave):
    """The der(x) variables are computed when read, not at every step: a read after the step and
    after a new torque must give the equations of motion at that state and that torque."""
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(q_u=0.5, q_a=0.2, dq_u=1.0, dq_a=-1.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    names = ("der(q_u)", "der(q_a)", "der(dq_u)", "der(dq_a)")
    for k, tau in enumerate((0.05, -0.2, 0.0)):
        s.set(tau=tau)
        x = s.get("q_u", "q_a", "dq_u", "dq_a")
        assert s.get(*names) == pytest.approx(plant(x, tau), rel=1e-12, abs=1e-12)
        s.fmu.doStep(k * H, H)
        x = s.get("q_u", "q_a", "dq_u", "dq_a")
        assert s.get(*names) == pytest.approx(plant(x, tau), rel=1e-12, abs=1e-12)


def test_a_parameter_tuned_after_initialization_reaches_the_hoisted_terms(open_slave):
    """The derivatives' parameter-only terms are computed once per parameter change
    (fmus/parametric.py): a gravity set between steps must reach the very next evaluation."""
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(q_u=0.5, q_a=0.2, dq_u=1.0, dq_a=-1.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.set(tau=0.05)
    s.fmu.doStep(0.0, H)
    s.set(g=3.7)
    x = s.get("q_u", "q_a", "dq_u", "dq_a")
    assert s.get("der(dq_u)", "der(dq_a)") == pytest.approx(plant(x, 0.05, {**TABLE_I, "g": 3.7})[2:], rel=1e-12)
