"""ICPM on the cart-pendulum through the co-simulation: section events, the finite-difference Poincare
map against the continuous-time map (scipy), LQR, and convergence of a perturbed start."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

import pysim
from pysim.cartpendulum.blocks import CartPendulumVHC
from pysim.icpm.continuous import ContinuousMap
from pysim.icpm.linearize import linearize
from pysim.icpm.section import PoincareSection

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "icpm_cart_pendulum.toml"
Z_STAR = np.array([0.0, -0.675, 0.45])


def test_section_interpolates_the_crossing_time_within_the_step():
    """s = sin(w t - phi) sampled at 10 ms: crossings at (phi + 2 pi k)/w to O(h^4), not O(h)."""
    w, phi, h = 2.0, 0.3, 0.01
    block = PoincareSection(signal="s", rate="ds", states=["c"], derivatives={"c": "dc"})

    def u(t):
        return np.array([math.sin(w * t - phi), w * math.cos(w * t - phi), math.cos(w * t), -w * math.sin(w * t)])

    y = np.zeros(1)
    block.reset(0.0, u(0.0))
    for k in range(1, 1001):
        block.step(k * h, u(k * h), y)
    ev = block.events()
    assert len(ev) == int(y[0]) == 4
    exact = [(phi + 2 * math.pi * k) / w for k in range(4)]
    t_err = max(abs(e["t"] - x) for e, x in zip(ev, exact, strict=True))
    z_err = max(abs(e["z"]["c"] - math.cos(w * x)) for e, x in zip(ev, exact, strict=True))
    print("crossing time error", t_err, "state error", z_err)
    assert t_err < 1e-8 and z_err < 1e-8
    assert t_err < 1e-4 * h, "far better than the tick after the crossing"


@pytest.fixture(scope="module")
def lin(fmu_dir):
    """The co-simulated map at h = 1 ms, eps in {3e-4, 1e-3, 3e-3}."""
    return linearize(SCENARIO, step=0.001, eps=[3e-4, 1e-3, 3e-3])


@pytest.fixture(scope="module")
def continuous():
    ctrl = CartPendulumVHC(constraint="sine", c=[-1.5], kp=2.0, kd=1.0, model=dict(m_c=1, m_p=1, l=1, g=9.81, b_x=0))
    return ContinuousMap(ctrl).jacobians(Z_STAR, 1e-4)


@pytest.mark.slow
def test_finite_difference_A_is_stable_under_eps(lin):
    spread = lin["eps_spread"]
    print("eps spread", spread)
    assert max(spread["A_max_abs_diff"]) < 1e-3 * np.max(np.abs(lin["A"]))
    assert max(spread["B_max_abs_diff"]) < 1e-3 * np.max(np.abs(lin["B"]))


@pytest.mark.slow
def test_cosimulated_map_approaches_the_continuous_map(lin, continuous):
    A_c, B_c = continuous
    dA = np.max(np.abs(np.array(lin["A"]) - A_c))
    dB = np.max(np.abs(np.array(lin["B"]) - B_c))
    print("h = 1 ms: max |A - A_cont| =", dA, " max |B - B_cont| =", dB)
    assert dA < 0.05 and dB < 0.05
    eig_c = np.linalg.eigvals(A_c)
    assert np.min(np.abs(eig_c - 1.0)) < 1e-4, "the continuous map has the neutral multiplier 1 (the orbit family)"


@pytest.mark.slow
def test_lqr_closes_the_loop(lin):
    A, B, K = (np.array(lin[k]) for k in ("A", "B", "K"))
    assert lin["controllable"] and np.linalg.matrix_rank(control.ctrb(A, B)) == 3
    assert max(abs(complex(*e)) for e in lin["eig_A"]) >= 1.0 - 1e-3, "open loop is not asymptotically stable"
    closed = np.linalg.eigvals(A + B @ K)
    print("eig(A + B K):", closed)
    assert np.max(np.abs(closed)) < 0.5
    _, _, E = control.dlqr(A, B, np.eye(3), np.eye(1))
    assert np.allclose(np.sort_complex(closed), np.sort_complex(E), atol=1e-9), "K is python-control's dlqr gain"


@pytest.mark.slow
def test_perturbed_start_converges_to_the_orbit(lin):
    """The paper's Sec. 4.3 start, K from the co-simulated map: ||e(k)|| falls >= 100x within 30 crossings."""
    system = pysim.load(SCENARIO, {"icpm.K": lin["K"], "icpm.gains": ""}, stop_time=20.0)
    result = pysim.simulate(system)
    assert result.status == "completed", result.error
    e = result.summary["e_norm_per_crossing"]
    print("||e(k)||:", np.array(e))
    assert len(e) >= 12
    assert min(e[:30]) <= e[0] / 100.0
    assert result.summary["convergence_rate"] < 0.7
    assert result.summary["rho"]["final_max_abs"] < 1e-2, "the VHC holds on the stabilized orbit"
    theta = result.signal("plant.theta")
    assert np.max(np.abs(theta[result.time > 5.0])) < 0.61, "stays in the stabilizable band |theta| < 0.61 (eq. 38)"


@pytest.mark.slow
def test_linearize_command_writes_the_json_keys(tmp_path, fmu_dir):
    out = tmp_path / "lin.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "pysim.icpm", "linearize", str(SCENARIO), "--out", str(out),
                           "--step", "0.002", "--eps", "0.001"], capture_output=True, text=True, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    for word in ("A =", "B =", "K (I = K e) =", "eig(A)", "eig(A + B K)", "controllable: True"):
        assert word in proc.stdout
    res = json.loads(out.read_text())
    for key in ("A", "B", "K", "eig_A", "eig_closed", "Q", "R", "z_star", "eps_spread"):
        assert key in res, key
    assert np.array(res["A"]).shape == (3, 3) and np.array(res["K"]).shape == (1, 3)
    assert all(len(p) == 2 for p in res["eig_closed"])


@pytest.mark.slow
def test_linearize_names_a_scenario_without_icpm_block(tmp_path, fmu_dir):
    text = SCENARIO.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("pysim.cartpendulum.blocks:CartPendulumICPM", "pysim.cosim.blocks:SineBlock"))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "pysim.icpm", "linearize", str(bad), "--out", str(tmp_path / "x.json")],
                          capture_output=True, text=True, env=env, cwd=ROOT)
    assert proc.returncode == 2
    assert "error:" in proc.stderr


@pytest.mark.parametrize("name", ["icpm_cart_pendulum", "icpm_cart_pendulum_fig4", "icpm_tiptoebot",
                                  "vlp_injection", "vlp_dissipation"])
def test_new_scenarios_load_and_check(fmu_dir, name):
    """Every scenario passes the engine's load-time checks (wiring, units, parameters) with its gains file."""
    system = pysim.load(ROOT / "scenarios" / f"{name}.toml")
    assert system.analysis is not None and ":" in system.analysis.target
    assert system.step <= (0.005 / 10 if name.startswith("icpm_cart") else 1e-4 / 5 if name == "icpm_tiptoebot" else 0.002)


@pytest.mark.slow
def test_fig4_start_at_rest_is_stabilized(fmu_dir):
    """Eq. (43): from rest upright the first impulse fires at t = 0 and the orbit is reached."""
    result = pysim.simulate(pysim.load(ROOT / "scenarios" / "icpm_cart_pendulum_fig4.toml", stop_time=12.0))
    e = result.summary["e_norm_per_crossing"]
    print("Fig. 4 ||e(k)||:", np.array(e))
    assert result.summary["t_crossings"][0] == 0.0
    assert e[-1] < e[0] / 50


@pytest.mark.slow
def test_floquet_multipliers_match_the_closed_form(lin):
    """On the constraint manifold the VHC error obeys rho'' + kd rho' + kp rho = 0 independently of the orbit,
    so the transverse multipliers are exp(lambda T) for the roots lambda of s^2 + kd s + kp (kp = 2, kd = 1) and
    T the return time; the orbit family adds the multiplier 1 (moved slightly by the sampling)."""
    T = lin["return_time"]
    lam = np.roots([1.0, 1.0, 2.0])
    expected = np.sort_complex(np.exp(lam * T))
    eig = np.array([complex(*e) for e in lin["eig_A"]])
    neutral = eig[np.argmin(np.abs(eig - 1.0))]
    transverse = np.sort_complex([e for e in eig if e != neutral])
    print("eig(A) co-simulated:", eig, " closed form:", expected, "and 1, T =", T)
    assert np.max(np.abs(transverse - expected)) < 2e-3
    # the sampled VHC (held over h = 1 ms) pumps a little energy each period: measured 1.015 here,
    # 1.004 at h = 0.25 ms, 1.000 on the continuous map (docs/icpm.md)
    assert 1.0 < neutral.real < 1.02 and abs(neutral.imag) < 1e-9


@pytest.mark.slow
def test_high_gain_impulse_approaches_the_ideal_impulse(fmu_dir):
    """One impulse at the first crossing, mu = 1 ms, h = 50 us: the active velocity lands on dq1_des and
    the passive velocity jumps as the impulse manifold (eq. 25) says, up to the O(mu) drift of the
    passive dynamics during the impulse."""
    system = pysim.load(SCENARIO, {"icpm.K": [[0.0, 0.0, 2.0]], "icpm.gains": "", "icpm.mu": 0.001,
                                   "icpm.eps3": 1e-6, "plant.x": 0.0, "plant.theta": 0.0, "plant.dx": -0.7,
                                   "plant.dtheta": 0.47},
                        step=5e-5, stop_time=1.6)
    result = pysim.simulate(system)
    done = [e for e in result.events if e.get("event") == "impulse_done"]
    assert done, result.events[:3]
    imp = done[0]
    print({k: imp[k] for k in ("duration", "dq1_jump_desired", "dq1_jump_achieved", "dq2_jump_achieved",
                               "dq2_jump_impulse_manifold")})
    assert imp["reason"] == "converged"
    assert abs(imp["dq1_jump_achieved"][0] - imp["dq1_jump_desired"][0]) < 1e-5
    assert abs(imp["dq1_jump_desired"][0]) > 0.02, "a real jump"
    ideal = imp["dq2_jump_impulse_manifold"]
    assert abs(imp["dq2_jump_achieved"] - ideal) < 0.05 * abs(ideal)
    assert abs(imp["I_achieved"][0] - imp["I_commanded"][0]) < 0.05 * abs(imp["I_commanded"][0])
