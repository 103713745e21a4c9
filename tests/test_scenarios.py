"""The paper's results (VNHC paper, Sections V and VI) through the real loop: the CLI in its own
process, the FMUs built from modelica/, fmpy, the Python controller and supervisors."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from itertools import pairwise
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


def run_cli(fmu_dir: Path, scenario: str, out: Path, *args: str) -> dict:
    """`python -m pysim run`, as a user types it; returns summary.json."""
    env = dict(os.environ, PYSIM_FMU_DIR=str(fmu_dir))
    proc = subprocess.run(
        [sys.executable, "-m", "pysim", "run", str(SCENARIOS / f"{scenario}.toml"), "--out", str(out), *args],
        capture_output=True, text=True, cwd=ROOT, env=env, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr + proc.stdout
    for name in ("trace.csv", "summary.json", "run.json", "system.toml", "phase_portrait.png", "time_plots.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    return json.loads((out / "summary.json").read_text())


def test_fig5_injection_rotates_with_pu_near_0_16_at_onset(fmu_dir, tmp_path):
    s = run_cli(fmu_dir, "fig5_injection", tmp_path)
    print({k: s[k] for k in ("rotation_onset_s", "pu_at_onset", "first_exit_s", "final_departure_s", "E_final")})
    assert s["status"] == "completed"
    assert s["rotation_onset_s"] is not None and s["rotation_onset_s"] < 30.0
    # the paper: "begins rotating once it hits the p_u-axis at |p_u| ~ 0.16", below E_pi's 0.18
    assert 0.15 < s["pu_at_onset"] < 0.175
    assert s["pu_at_E_pi"] == pytest.approx(0.1815, abs=5e-4)
    assert s["E_final"] > s["E_pi"]
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["status"] == "completed" and run["ticks_done"] == 15000 and run["t_last_recorded"] == 30.0


def test_fig7_dissipation_stops_rotating_and_decays(fmu_dir, tmp_path):
    s = run_cli(fmu_dir, "fig7_dissipation", tmp_path)
    trace = pd.read_csv(tmp_path / "trace.csv")
    t, q_u = trace["time"].to_numpy(), trace["plant.q_u"].to_numpy()
    assert t[-1] == 30.0
    assert s["final_entry_s"] is not None and s["final_entry_s"] < 15.0
    late = t > s["final_entry_s"] + 1.0
    centre = 2 * math.pi * np.round(q_u[late][-1] / (2 * math.pi))
    assert np.max(np.abs(q_u[late] - centre)) < math.pi, "no rotation after the final entry"
    peaks = s["last_peaks_abs_qu"]
    assert all(a > b for a, b in pairwise(peaks)), "the oscillation decays"
    assert peaks[-1] < 0.2 and s["E_final"] < 0.01 * s["E_pi"]


@pytest.mark.parametrize("scenario", ["fig8_oscillation_a", "fig8_oscillation_b"])
def test_fig8_oscillation_regulation_settles_in_its_band(fmu_dir, tmp_path, scenario):
    q_des, delta = math.pi / 2, 0.05
    s = run_cli(fmu_dir, scenario, tmp_path)
    print(scenario, s["last_peaks_abs_qu"])
    assert len(s["last_peaks_abs_qu"]) == 5
    assert all((1 - delta) * q_des <= q <= (1 + delta) * q_des for q in s["last_peaks_abs_qu"])
    modes = [d["mode"] for d in s["decisions"]]
    assert modes[-1] == "straight"
    first = "inject" if scenario.endswith("_a") else "dissipate"  # from rest / from a rotation
    assert modes[0] == first
    assert all({"t", "q_u", "p_u", "mode"} <= set(d) for d in s["decisions"])


@pytest.mark.parametrize("scenario", ["fig9_rotation_a", "fig9_rotation_b"])
def test_fig9_rotation_regulation_settles_in_its_band(fmu_dir, tmp_path, scenario):
    p_des, delta = 0.19, 0.02
    s = run_cli(fmu_dir, scenario, tmp_path)
    print(scenario, s["last_abs_pu_at_qu0"])
    assert s["rotation_onset_s"] is not None
    assert len(s["last_abs_pu_at_qu0"]) == 5
    assert all((1 - delta) * p_des <= p <= (1 + delta) * p_des for p in s["last_abs_pu_at_qu0"])
    assert s["decisions"][-1]["mode"] == "straight"


def test_bench_servo_chain_gains_energy_and_rotates(fmu_dir, tmp_path):
    """Section VI: servo setpoint atan(I p_u^{k-1}), washout velocities, RX-24F torque limit."""
    s = run_cli(fmu_dir, "bench_servo", tmp_path)
    trace = pd.read_csv(tmp_path / "trace.csv")
    print({k: s[k] for k in ("rotation_onset_s", "pu_at_onset", "max_abs_tau", "E_final")})
    assert s["rotation_onset_s"] is not None and s["rotation_onset_s"] < 30.0
    assert s["E_final"] > s["E_pi"]
    assert s["max_abs_tau"] <= 2.6 + 1e-12, "the servo's torque limit holds"
    assert np.max(np.abs(trace["controller.q_a_ref"])) <= math.radians(308 * 300 / 1023) + 1e-12
    # the hip follows its setpoint: small tracking error while swinging (first 10 s)
    early = trace["time"] < 10.0
    err = np.abs(trace["plant.q_a"][early] - trace["controller.q_a_ref"][early])
    assert np.percentile(err, 95) < 0.15
    # the servo loop stays well damped across the 2 ms co-simulation coupling: no ringing of the
    # torque after the start (the earlier k_p = 8 tuning rang at 25 Hz with 0.05 N.m for 0.3 s)
    start = ((trace["time"] > 0.1) & (trace["time"] < 0.6)).to_numpy()
    tau = trace["plant.tau"].to_numpy()[start]
    ripple = tau - np.convolve(tau, np.ones(20) / 20, "same")
    assert np.std(ripple[20:-20]) < 0.01


def test_cli_override_changes_the_physics(fmu_dir, tmp_path):
    """Pivot friction (the paper's explanation of SUGAR's stalled energy gain) delays the onset."""
    base = run_cli(fmu_dir, "fig5_injection", tmp_path / "base")
    rubbed = run_cli(fmu_dir, "fig5_injection", tmp_path / "friction", "--set", "plant.b_u=0.0005")
    assert base["rotation_onset_s"] is not None
    assert rubbed["rotation_onset_s"] is None or rubbed["rotation_onset_s"] > base["rotation_onset_s"] + 1.0
    system = (tmp_path / "friction" / "system.toml").read_text()
    assert "b_u = 0.0005" in system, "the resolved system description records the override"
