"""Supervisors (paper Sec. IV-A): decision rules, interpolated crossings, initial mode, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pysim.acrobot.summary import summarize
from pysim.acrobot.supervisor import OscillationSupervisor, RotationSupervisor, wrap_angle
from pysim.acrobot.vnhc import VNHCController
from tests.reference_acrobot import TABLE_I as D
from tests.reference_acrobot import p_u_of, plant


def feed(sup, samples):
    """samples: list of (t, q_u, p_u); first one resets.  Returns the I output per sample."""
    y = np.zeros(1)
    out = []
    t0, q0, p0 = samples[0]
    sup.reset(t0, np.array([q0, p0]))
    for t, q, p in samples:
        sup.step(t, np.array([q, p]), y)
        out.append(y[0])
    return out


def test_wrap_angle_half_open():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


@pytest.mark.parametrize("q_at_cross, mode", [(1.2, "inject"), (1.55, "straight"), (1.70, "dissipate")])
def test_oscillation_rule_at_pu_zero_with_interpolated_time(q_at_cross, mode):
    sup = OscillationSupervisor(q_des=math.pi / 2, delta=0.05)
    # p_u goes from -0.01 to +0.03 over one 2 ms step: crossing at 1/4 of the step
    samples = [(0.100, 0.0, 0.02), (0.102, q_at_cross - 0.004, -0.01), (0.104, q_at_cross + 0.012, 0.03)]
    out = feed(sup, samples)
    ev = sup.events()
    # initial decision + crossing 0.02 -> -0.01 (at 2/3) + crossing -0.01 -> 0.03 (at 1/4)
    assert [e["trigger"] for e in ev] == ["initial", "p_u=0", "p_u=0"]
    last = ev[-1]
    assert last["t"] == pytest.approx(0.1025, abs=1e-12)
    assert last["q_u"] == pytest.approx(q_at_cross, abs=1e-12)
    assert last["p_u"] == pytest.approx(0.0, abs=1e-15)
    assert last["mode"] == mode
    assert last["I"] == {"inject": 10.0, "straight": 0.0, "dissipate": -10.0}[mode]
    assert out[-1] == last["I"]
    assert ev[1]["t"] == pytest.approx(0.100 + 2e-3 * 2 / 3, abs=1e-12)


def test_oscillation_band_edges_are_straight():
    q_des, d = 1.0, 0.1
    sup = OscillationSupervisor(q_des=q_des, delta=d)
    assert sup._rule(0.9) == "straight" and sup._rule(1.1) == "straight"
    assert sup._rule(0.8999) == "inject" and sup._rule(1.1001) == "dissipate"


@pytest.mark.parametrize("wrapped", [True, False])
def test_oscillation_decides_at_abs_qu_pi(wrapped):
    sup = OscillationSupervisor(q_des=1.0, delta=0.1)
    q1, q2 = 3.10, 3.20  # crosses pi at fraction (pi-3.1)/0.1
    q2_in = wrap_angle(q2) if wrapped else q2
    feed(sup, [(0.0, 3.0, 0.05), (1.0, q1, 0.04), (1.002, q2_in, 0.039)])
    ev = sup.events()
    assert ev[-1]["trigger"] == "|q_u|=pi"
    assert ev[-1]["t"] == pytest.approx(1.0 + 0.002 * (math.pi - 3.1) / 0.1, abs=1e-12)
    assert abs(ev[-1]["q_u"]) == pytest.approx(math.pi, abs=1e-12)
    assert ev[-1]["mode"] == "dissipate"
    assert len(ev) == 2  # no spurious p_u = 0 decision


def test_no_decision_without_crossing_and_no_double_count():
    sup = OscillationSupervisor(q_des=1.0, delta=0.1)
    y = np.zeros(1)
    sup.reset(0.0, np.array([0.5, 0.1]))
    for k, (q, p) in enumerate([(0.5, 0.1), (0.6, 0.05), (0.7, 0.0), (0.7, 0.0), (0.69, -0.02)], start=0):
        sup.step(k * 0.002, np.array([q, p]), y)
    sup.step(0.008, np.array([0.69, -0.02]), y)  # repeated time: ignored
    trig = [e["trigger"] for e in sup.events()]
    assert trig == ["initial", "p_u=0"]  # landing exactly on 0 counts once
    assert sup.events()[-1]["t"] == pytest.approx(0.004)


@pytest.mark.parametrize("wrapped", [True, False])
@pytest.mark.parametrize("p_at, mode", [(0.15, "inject"), (0.19, "straight"), (0.23, "dissipate")])
def test_rotation_rule_at_qu_zero_mod_2pi(wrapped, p_at, mode):
    sup = RotationSupervisor(p_des=0.19, delta=0.02)
    base = 2 * math.pi  # second lap: crossing of q_u = 2 pi
    qa, qb = base - 0.03, base + 0.01
    samples = [(5.0, base - 0.1, p_at), (5.002, qa, p_at - 0.001), (5.004, qb, p_at + 0.003)]
    if wrapped:
        samples = [(t, wrap_angle(q), p) for t, q, p in samples]
    feed(sup, samples)
    ev = sup.events()
    assert [e["trigger"] for e in ev] == ["initial", "q_u=0"]
    assert ev[-1]["t"] == pytest.approx(5.002 + 0.002 * 0.75, abs=1e-12)
    assert ev[-1]["p_u"] == pytest.approx(p_at - 0.001 + 0.75 * 0.004, abs=1e-12)
    assert ev[-1]["q_u"] == pytest.approx(0.0, abs=1e-12)
    assert ev[-1]["mode"] == mode


def test_rotation_negative_direction_uses_abs_pu():
    sup = RotationSupervisor(p_des=0.19, delta=0.02)
    feed(sup, [(0.0, 0.2, -0.25), (0.002, 0.01, -0.25), (0.004, -0.01, -0.25)])
    assert sup.events()[-1]["mode"] == "dissipate"


def test_initial_mode_uses_nominal_prediction_with_model():
    osc = OscillationSupervisor(q_des=math.pi / 2, delta=0.05, model=D)
    feed(osc, [(0.0, 0.0, 0.19)])  # Fig. 8b start: a rotation -> dissipate
    assert osc.events()[0]["mode"] == "dissipate" and osc.events()[0]["value"] == pytest.approx(math.pi)
    feed(osc, [(0.0, math.pi / 32, 0.0)])  # Fig. 8a start
    assert osc.events()[0]["mode"] == "inject" and len(osc.events()) == 1
    rot = RotationSupervisor(p_des=0.19, delta=0.02, model=D)
    feed(rot, [(0.0, math.pi / 2, 0.0)])  # Fig. 9a: E(pi/2, 0) -> |p_u| ~ 0.128 at the bottom
    assert rot.events()[0]["mode"] == "inject"
    assert rot.events()[0]["value"] == pytest.approx(math.sqrt(0.599709825 / 36.4282091), rel=1e-5)
    feed(rot, [(0.0, 0.0, 0.23)])  # Fig. 9b
    assert rot.events()[0]["mode"] == "dissipate"
    raw = OscillationSupervisor(q_des=math.pi / 2, delta=0.05)  # no model: raw |q_u|
    feed(raw, [(0.0, 0.0, 0.19)])
    assert raw.events()[0]["mode"] == "inject"


def test_validation_messages():
    with pytest.raises(ValueError, match="delta"):
        OscillationSupervisor(q_des=1.0, delta=1.5)
    with pytest.raises(ValueError, match=r"\(1\+delta\)\*q_des"):
        OscillationSupervisor(q_des=3.0, delta=0.1)
    with pytest.raises(ValueError, match="q_des"):
        OscillationSupervisor(q_des=-1.0, delta=0.1)
    with pytest.raises(ValueError, match="p_des"):
        RotationSupervisor(p_des=0.0, delta=0.1)
    with pytest.raises(ValueError, match="delta"):
        RotationSupervisor(p_des=0.2, delta=-0.1)


# --- closed loop: sampled supervisor + controller (ZOH, 500 Hz) on an independent plant -------------
def _plant(x, tau):
    return np.array(plant(x, tau)), p_u_of(x)


def run_supervised(sup, q0, T, h=0.002, sub=2):
    ctrl = VNHCController(mode="torque", model=D)
    x = np.array([q0, 0.0, 0.0, 0.0])
    n = int(round(T / h))
    ts, qs, qas, ps, Is = (np.empty(n) for _ in range(5))
    yI, yc, u = np.zeros(1), np.zeros(3), np.zeros(5)
    sup.reset(0.0, np.array([q0, 0.0]))
    dt = h / sub
    for k in range(n):
        t = k * h
        pu = _plant(x, 0.0)[1]
        sup.step(t, np.array([x[0], pu]), yI)
        u[:4], u[4] = x, yI[0]
        ctrl.step(t, u, yc)
        ts[k], qs[k], qas[k], ps[k], Is[k] = t, x[0], x[1], pu, yI[0]
        for _ in range(sub):  # RK4, torque held (zero-order hold) over the step
            k1 = _plant(x, yc[0])[0]
            k2 = _plant(x + 0.5 * dt * k1, yc[0])[0]
            k3 = _plant(x + 0.5 * dt * k2, yc[0])[0]
            k4 = _plant(x + dt * k3, yc[0])[0]
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ts, qs, qas, ps, Is


@pytest.mark.slow
def test_oscillation_regulation_closed_loop_fig8a():
    q_des, delta = math.pi / 2, 0.05
    sup = OscillationSupervisor(q_des=q_des, delta=delta, model=D)
    t, q, qa, p, I = run_supervised(sup, math.pi / 32, 25.0)
    s = summarize(t, q, qa, p, None, D, decisions=sup.events())
    peaks = s["last_peaks_abs_qu"]
    print("Fig8a last peaks", peaks, "modes", [e["mode"] for e in sup.events()][-6:])
    assert s["rotation_onset_s"] is None
    assert all((1 - delta) * q_des - 0.02 <= pk <= (1 + delta) * q_des + 0.02 for pk in peaks)
    assert sup.events()[-1]["mode"] == "straight"


@pytest.mark.slow
def test_rotation_regulation_closed_loop_fig9a():
    p_des, delta = 0.19, 0.02
    sup = RotationSupervisor(p_des=p_des, delta=delta, model=D)
    t, q, qa, p, I = run_supervised(sup, math.pi / 2, 40.0)
    s = summarize(t, q, qa, p, None, D, decisions=sup.events())
    pus = s["last_abs_pu_at_qu0"]
    print("Fig9a last |p_u| at q_u=0", pus, "modes", [e["mode"] for e in sup.events()][-6:],
          "onset", s["rotation_onset_s"])
    assert s["rotation_onset_s"] is not None
    assert all(abs(v - p_des) <= 0.03 * p_des for v in pus[-3:])
