"""The exact step of an affine FMU (integrator_order = 0) against independent oracles: the washout's
closed-form step response, scipy's zero-order-hold discretization (scipy.signal.cont2discrete) of a
user's linear model, the servo's closed-form PID response between its switches; and the
exporter's structural test of linearity."""

from __future__ import annotations

import casadi as ca
import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from scipy.signal import cont2discrete

from fmus.build import build
from fmus.linear_ode import affine_structure
from tests.conftest import Slave
from tests.test_fmu_errors import package

H = 0.002
T = 0.01  # WashoutFilter's default time constant

# A user's linear model with an offset (gravity) and an input: a mass on a spring and a damper,
# pushed by a force that follows its setpoint with a first-order lag.
SPRING = """model Spring "mass, spring and damper under gravity, driven by a lagged force"
  parameter Real m(unit="kg", min=0.01) = 0.5;
  parameter Real k(unit="N/m", min=0) = 40;
  parameter Real d(unit="N.s/m", min=0) = 0.8;
  parameter Real tau_f(unit="s", min=1e-6) = 0.02;
  parameter Real g(unit="m/s2") = 9.81;
  input Real F_ref(unit="N");
  output Real y(unit="m", start=0.1, fixed=true);
  output Real v(unit="m/s", start=0, fixed=true);
  output Real F(unit="N", start=0, fixed=true);
equation
  der(y) = v;
  m*der(v) = F - k*y - d*v - m*g;
  tau_f*der(F) = F_ref - F;
end Spring;"""
SPRING_PARAMS = {"m": 0.5, "k": 40.0, "d": 0.8, "tau_f": 0.02, "g": 9.81}


def spring_discrete(h: float, m: float, k: float, d: float, tau_f: float, g: float) -> tuple[np.ndarray, np.ndarray]:
    """scipy's zero-order-hold discretization of the spring, the offset as a second input held at 1."""
    a = np.array([[0, 1, 0], [-k / m, -d / m, 1 / m], [0, 0, -1 / tau_f]])
    b = np.array([[0, 0], [0, -g], [1 / tau_f, 0]])
    ad, bd, *_ = cont2discrete((a, b, np.eye(3), np.zeros((3, 2))), h, method="zoh")
    return ad, bd


@pytest.fixture(scope="module")
def spring_fmu(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spring")
    [result] = build(["Spring"], tmp / "out", package(tmp, Spring=SPRING), fmi_versions="2")
    return result.path


def open_fmu(path, tmp_path, label: str = "a") -> Slave:
    md = fmpy.read_model_description(path)
    unzip = fmpy.extract(path, unzipdir=tmp_path / f"unzip-{label}")
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=label)
    slave.instantiate()
    return Slave(slave, {v.name: v.valueReference for v in md.modelVariables if v.type == "Real"})


def initialized(s: Slave, **values: float) -> Slave:
    s.fmu.setupExperiment(startTime=0.0)
    s.set(**values)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    return s


# ------------------------------------------------------------------ the structural test

def test_affine_expressions_are_recognized_and_nonlinear_ones_refused():
    x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    xu = ca.vertcat(x, u)
    for affine in ((u - x) / p, -3 * x + p * u + ca.sin(p), 2 * (x + u) - p, p * p * x):
        assert affine_structure(affine, xu) == [], affine
    # a saturation, a product of states, a division by a state, a sine of one; and a sign, whose
    # Jacobian is constant (zero) although the expression is not affine
    assert len(affine_structure(ca.fmin(x, p), xu)) == 1, "affine between switches only"
    for nonlinear in (x * u, p / x, ca.sin(x), ca.if_else(x > 0, 1, -1)):
        assert affine_structure(nonlinear, xu) is None, nonlinear


def test_only_the_affine_models_default_to_the_exact_step(fmu_dir):
    """The washout (linear) and the servo (affine between its torque limit's switches) take it;
    the mechanical models keep RK4."""
    order = {}
    for name in ("WashoutFilter", "ServoPID", "Acrobot", "CartPendulum", "VariableLengthPendulum"):
        md = fmpy.read_model_description(fmu_dir / f"{name}.fmu")
        v = next(v for v in md.modelVariables if v.name == "integrator_order")
        order[name] = (float(v.start), float(v.min))
    assert order == {"WashoutFilter": (0.0, 0.0), "ServoPID": (0.0, 0.0), "Acrobot": (4.0, 4.0),
                     "CartPendulum": (4.0, 4.0), "VariableLengthPendulum": (4.0, 4.0)}


# ------------------------------------------------------------------ WashoutFilter against its closed form

def washout_steps(s: Slave, steps: list[float], q: tuple[float, float] = (1.0, -2.0), t: float = 0.0) -> np.ndarray:
    """The inputs set to q at t, then the given steps; dq after each."""
    s.set(q_u=q[0], q_a=q[1])
    out = []
    for h in steps:
        s.fmu.doStep(t, h)
        t += h
        out.append(s.get("dq_u", "dq_a"))
    return np.array(out)


def test_washout_step_response_is_the_closed_form_to_rounding(open_slave):
    """dq = q e^{-t/T} / T after a step of q, at 2 ms steps and at one step of 10 T: the exact step
    has no sub-steps, so max_internal_step does not enter, and RK4 at 0.5 ms is 10^7 times further
    off (2e-6 against 2e-14 1/s, measured)."""
    t = np.arange(1, 501) * H
    closed = np.exp(-t / T) / T
    exact = washout_steps(initialized(open_slave("WashoutFilter")), [H] * 500)
    scale = 1 / T
    assert np.max(np.abs(exact[:, 0] - closed)) < 1e-14 * scale
    assert np.max(np.abs(exact[:, 1] + 2 * closed)) < 2e-14 * scale
    rk4 = washout_steps(initialized(open_slave("WashoutFilter"), integrator_order=4.0), [H] * 500)
    assert np.max(np.abs(rk4[:, 0] - closed)) > 1e6 * np.max(np.abs(exact[:, 0] - closed))
    [[long_u, _]] = washout_steps(initialized(open_slave("WashoutFilter")), [10 * T])
    assert long_u == pytest.approx(np.exp(-10.0) / T, rel=1e-12)


def test_washout_exact_step_with_a_stiff_filter_and_a_long_step(open_slave):
    """T = 1 us and a 10 s step (|A d| > 1/2, so the matrices are computed for the step itself):
    the filter has settled, dq = (q - x) / T is the rounding of x divided by T (a few ulp of q),
    and nothing overflows."""
    s = initialized(open_slave("WashoutFilter"), T=1e-6)
    [[du, da]] = washout_steps(s, [10.0])
    assert abs(du) <= 8 * np.spacing(1.0) / 1e-6 and abs(da) <= 8 * np.spacing(2.0) / 1e-6


def test_an_exact_step_depends_on_the_step_alone_not_on_the_steps_before(open_slave):
    """A master's t_k - t_{k-1} differs from its step in the last bits; the matrices are cached per
    rounded step, and a step gives the same bits whichever steps the instance took before."""
    jittered = [k * H - (k - 1) * H for k in range(1, 400)]
    assert len(set(jittered)) > 3
    a = initialized(open_slave("WashoutFilter"))
    a.set(q_u=0.3, q_a=0.1)
    a.fmu.doStep(0.0, H)
    state = a.fmu.getFMUstate()
    from_a = washout_steps(a, jittered[1:], q=(0.5, 0.2), t=H)
    b = initialized(open_slave("WashoutFilter"))
    washout_steps(b, [0.037, 0.5e-3, 3 * H])  # other step sizes fill b's cache
    b.fmu.setFMUstate(state)
    from_b = washout_steps(b, jittered[1:], q=(0.5, 0.2), t=H)
    assert np.array_equal(from_a, from_b)
    x1 = 0.3 * (1 - np.exp(-H / T))  # the low-passed q_u after the first step
    times = H + np.cumsum(jittered[1:])
    closed = (0.5 - x1) * np.exp(-(times - H) / T) / T  # the new input held from t = H
    assert np.max(np.abs(from_a[:, 0] - closed)) < 1e-14 / T


@pytest.mark.parametrize("model, order, message", [
    ("Acrobot", 0.0, "integrator_order = 0 (the exact step) needs a model whose derivatives are affine in its states "
                     "and inputs (everywhere, or between the switches of min, max and abs), and Acrobot's are not; "
                     "set 4 (RK4) or 6"),
    ("WashoutFilter", 5.0, "integrator_order = 5; set 0 (the exact step of this model, affine in its states and "
                           "inputs), 4 (RK4) or 6"),
])
def test_an_integrator_the_model_cannot_take_is_refused_with_those_it_can(open_slave, model, order, message):
    """The exact step on a model that is not affine, and an order no model has on one that is."""
    s = open_slave(model)
    s.fmu.setupExperiment(startTime=0.0)
    s.set(integrator_order=order)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        s.fmu.exitInitializationMode()
    assert any(message in m for m in s.logs), s.logs


# ------------------------------------------------------------------ a user's model against scipy

def spring_run(s: Slave, forces: np.ndarray, h: float, change_k_at: int | None = None) -> np.ndarray:
    out = [s.get("y", "v", "F")]
    for j, f in enumerate(forces):
        if j == change_k_at:
            s.set(k=80.0)
        s.set(F_ref=float(f))
        s.fmu.doStep(j * h, h)
        out.append(s.get("y", "v", "F"))
    return np.array(out)


def spring_oracle(forces: np.ndarray, h: float, change_k_at: int | None = None) -> np.ndarray:
    x = np.array([0.1, 0.0, 0.0])
    out = [x]
    for j, f in enumerate(forces):
        params = dict(SPRING_PARAMS, k=80.0) if change_k_at is not None and j >= change_k_at else SPRING_PARAMS
        ad, bd = spring_discrete(h, **params)
        x = ad @ x + bd @ np.array([f, 1.0])
        out.append(x)
    return np.array(out)


def test_a_users_linear_model_steps_as_scipys_zero_order_hold(spring_fmu, tmp_path):
    """Piecewise-constant forces over 1 s, a stiffer spring from half-way (a tunable parameter:
    the matrices follow it): the FMU's exact step is scipy's discretization to rounding, where
    the same model with RK4 at 0.5 ms is 10^3 times further off."""
    forces = np.random.default_rng(7).uniform(-3.0, 3.0, 500)
    oracle = spring_oracle(forces, H, change_k_at=250)
    exact = spring_run(initialized(open_fmu(spring_fmu, tmp_path)), forces, H, change_k_at=250)
    scale = np.max(np.abs(oracle), axis=0)
    exact_err = np.max(np.abs(exact - oracle), axis=0) / scale
    assert np.all(exact_err < 1e-13), exact_err
    rk4 = spring_run(initialized(open_fmu(spring_fmu, tmp_path, "rk4"), integrator_order=4.0), forces, H,
                     change_k_at=250)
    rk4_err = np.max(np.abs(rk4 - oracle), axis=0) / scale
    assert np.all(rk4_err > 1e3 * exact_err), (rk4_err, exact_err)


def test_a_users_linear_model_takes_a_long_step_exactly(spring_fmu, tmp_path):
    """One step of 0.25 s (500 RK4 sub-steps' worth) lands where scipy's discretization does."""
    exact = spring_run(initialized(open_fmu(spring_fmu, tmp_path)), np.array([2.0]), 0.25)
    oracle = spring_oracle(np.array([2.0]), 0.25)
    np.testing.assert_allclose(exact, oracle, rtol=1e-12, atol=1e-14)


# ------------------------------------------------------------------ ServoPID: affine between its torque limit's switches

SERVO = {"k_p": 5.0, "k_i": 20.0, "k_d": 0.1, "T_d": 0.004}  # ServoPID's defaults


def servo_torques(open_slave, **params: float) -> np.ndarray:
    """tau every 2 ms over 1 s: a 0.01 rad setpoint (unsaturated) for 0.2 s, 0.8 rad (saturated:
    k_p e = 4 > tau_max = 2.6 N.m) to 0.5 s, then 0."""
    s = initialized(open_slave("ServoPID"), **params)
    tau = []
    for k in range(500):
        t = k * H
        s.set(q_ref=0.01 if t < 0.2 else 0.8 if t < 0.5 else 0.0, q_meas=0.0)
        s.fmu.doStep(t, H)
        tau.append(s.get("tau")[0])
    return np.array(tau)


def test_servo_is_exact_between_switches_and_across_them(open_slave):
    """Unsaturated, the exact step is the closed-form PID response to rounding (7e-17 N.m measured,
    RK4 at 0.5 ms 2e-7).  The step that leaves saturation after the setpoint's drop is taken in two
    exact pieces, the switch located by bisection: against RK4 at 1/512 of 0.5 ms the run is off by
    2e-10 N.m (that reference's own error at the kink), RK4 at 0.5 ms by 1.2e-5 (measured)."""
    exact = servo_torques(open_slave)
    rk4 = servo_torques(open_slave, integrator_order=4.0)
    converged = servo_torques(open_slave, integrator_order=4.0, max_internal_step=0.5e-3 / 512)
    e, p = 0.01, SERVO
    t = np.arange(1, 101) * H
    closed = p["k_p"] * e + p["k_i"] * e * t + p["k_d"] * e / p["T_d"] * np.exp(-t / p["T_d"])
    assert np.max(np.abs(exact[:100] - closed)) < 1e-15
    assert np.max(np.abs(rk4[:100] - closed)) > 1e-8
    assert np.all(exact[100:250] == 2.6), "saturated from the setpoint's jump to its drop"
    assert exact[252] == -2.6 and -2.6 < exact[253] < 0, "the derivative kick saturates, and the step at 0.506 s leaves it"
    assert np.max(np.abs(exact - converged)) < 1e-9
    assert np.max(np.abs(rk4 - converged)) > 1e-6


def test_switching_functions_are_the_kinks_arguments():
    x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p")
    xu = ca.vertcat(x, u)
    servo_like = ca.fmax(-p, ca.fmin(p, 3 * x - u)) - (3 * x - u)
    switches = affine_structure(servo_like, xu)
    assert len(switches) == 2
    f = ca.Function("s", [x, u, p], [ca.vertcat(*switches)])
    # at 3 x - u = 2.5 and p = 2: min's arguments differ by 2 - 2.5, then max's by -2 - min(2, 2.5)
    assert sorted(float(v) for v in f(1.0, 0.5, 2.0).full().ravel()) == [-4.0, -0.5]
    assert affine_structure(ca.fabs(x - u), xu) is not None
    assert affine_structure(ca.fmin(x * x, p), xu) is None, "a kink of a non-affine argument"
    assert affine_structure(ca.fmin(p, 2.0) * x, xu) == [], "a kink of parameters alone is no switch"
