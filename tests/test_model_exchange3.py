"""FMI 3.0 Model Exchange integrated by the engine (pysim.cosim.fmu3_me), against independent
oracles: the FMI 2.0 twin of the same FMU through the same engine (the exporter's Acrobot, one C
core; the hand-written BouncingBall, the same equations: the same CVode settings give the same
doubles), fmpy's own FMI 3.0 ME loop with CVode at rtol 1e-10, and the ball's closed form."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest

import pysim
from fmus.build import build
from tests.c_fmus import rewrite_fmu
from tests.test_model_exchange import BALL, assert_ball_matches_fmpy, ball_closed_form, state_events

ROOT = Path(__file__).resolve().parent.parent
H = 0.002
STATES = ("q_u", "q_a", "dq_u", "dq_a")


@pytest.fixture(scope="module")
def acrobot3(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fmi3_me")
    (result,) = build(["Acrobot"], out_dir=out, fmi_versions=(3,))
    return result.path


def swing(fmu: Path | str, seconds: float, start: dict, **table) -> dict:
    return {"simulation": {"step": H, "stop_time": seconds},
            "components": {"plant": {"fmu": str(fmu), "start": start, **table}},
            "recording": {"signals": [f"plant.{n}" for n in STATES]}}


@pytest.mark.parametrize("start, rtol", [({"q_u": 0.5}, None), ({"q_u": 0.3, "tau": 0.01}, 1e-10)],
                         ids=["free swing, default rtol", "constant torque, rtol 1e-10"])
def test_fmi3_acrobot_me_is_the_fmi2_me_run_and_agrees_with_fmpy(fmu_dir, acrobot3, start, rtol):
    """Both versions call one core.c, and the engine drives them with one CVode: bit for bit.
    fmpy's FMI 3.0 ME loop at rtol 1e-10 is the independent oracle.  At the default rtol 1e-8
    the free swing is within 9.5e-7 (dq_a); the torqued swing is not (3.6e-6 rad/s on dq_u, rtol
    1e-8 of its velocities amplified over 10 s), so it runs at fmpy's 1e-10."""
    table = {"interface": "ModelExchange", **({"rtol": rtol} if rtol else {})}
    me3 = pysim.simulate(pysim.load(swing(acrobot3, 10.0, start, **table), base_dir=ROOT))
    me2 = pysim.simulate(pysim.load(swing(fmu_dir / "Acrobot.fmu", 10.0, start, **table), base_dir=ROOT))
    assert me3.status == me2.status == "completed", me3.error
    assert np.array_equal(me3.to_pandas().to_numpy(), me2.to_pandas().to_numpy())
    ref = fmpy.simulate_fmu(str(acrobot3), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                            stop_time=10.0, output_interval=H, start_values=start, output=list(STATES))
    assert len(ref) == len(me3.time) == 5001
    for name in STATES:
        assert np.abs(ref[name] - me3.signal(f"plant.{name}")).max() < 1e-6, name
    assert np.abs(me3.signal("plant.q_u")).max() > 0.25  # it swung: not a comparison of constants


def test_an_fmi3_fmu_made_model_exchange_only_runs_as_model_exchange(acrobot3, tmp_path):
    def drop_cs(member: str, data: bytes) -> bytes:
        if member != "modelDescription.xml":
            return data
        text = data.decode()
        start = text.index("<CoSimulation")
        return (text[:start] + text[text.index("/>", start) + 2:]).encode()

    only_me = rewrite_fmu(acrobot3, tmp_path / "AcrobotME3.fmu", drop_cs)
    assert fmpy.read_model_description(str(only_me)).coSimulation is None
    system = pysim.load(swing(only_me, 2.0, {"q_u": 0.5}), base_dir=ROOT)
    assert "FMI 3.0 Model Exchange (CVode, rtol 1e-08): integrated by the engine" in system.wiring()
    a = pysim.simulate(system)
    b = pysim.simulate(pysim.load(swing(acrobot3, 2.0, {"q_u": 0.5}, interface="ModelExchange"), base_dir=ROOT))
    assert a.status == "completed", a.error
    assert np.array_equal(a.to_pandas().to_numpy(), b.to_pandas().to_numpy())


@pytest.mark.parametrize("native", ["1", "0"])
def test_a_failing_fmi3_me_fmu_names_the_fmi3_function(acrobot3, tmp_path, monkeypatch, native):
    """A torque of 1e308 overflows the derivatives inside CVode's right-hand side (in C, and in
    the Python callbacks): the error names FMI 3.0's function, not FMI 2.0's."""
    monkeypatch.setenv("PYSIM_NATIVE", native)
    data = swing(acrobot3, 2.0, {"q_u": 0.5}, interface="ModelExchange")
    data["components"]["torque"] = {"block": "pysim.cosim.blocks:StepBlock",
                                    "parameters": {"t_step": 1.0, "initial": 0.0, "final": 1e308, "unit": "N.m"}}
    data["order"] = ["torque"]
    data["connections"] = [{"from": "torque.y", "to": "plant.tau"}]
    result = pysim.simulate(pysim.load(data, base_dir=ROOT), out=tmp_path / "run")
    assert result.status == "failed"
    assert "fmi3GetContinuousStateDerivatives" in result.error and "plant" in result.error
    assert len(result.time) == round(1.0 / H) + 1


def test_check_prints_fmi3_model_exchange_with_its_solver(acrobot3):
    out = subprocess.run([sys.executable, "-m", "pysim", "check", str(ROOT / "scenarios" / "fig5_injection.toml"),
                          "--fmu", f"plant={acrobot3}", "--set", 'plant.interface="ModelExchange"', "--set",
                          "plant.rtol=1e-10"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "FMI 3.0 Model Exchange (CVode, rtol 1e-10): integrated by the engine" in out.stdout


# ------------------------------------------------------------------ events: the FMI 3.0 bouncing ball


def ball3(c_fmu_dir: Path, model: str = "BouncingBall3", **table) -> dict:
    return {"simulation": {"step": H, "stop_time": BALL["stop"]},
            "components": {"ball": {"fmu": str(c_fmu_dir / f"{model}.fmu"), **table}},
            "recording": {"signals": ["ball.h", "ball.v", "ball.bounces", "ball.apexes"]}}


def test_fmi3_bouncing_ball_has_every_event_and_is_the_fmi2_balls_run(c_fmu_dir):
    """State events (located from the event indicator), the second event iteration that counts
    a bounce, the time event and the step events of fmi3CompletedIntegratorStep, against the
    closed form; and the FMI 2.0 BouncingBall (the same equations) through the engine, bit for bit."""
    result = pysim.simulate(pysim.load(ball3(c_fmu_dir), base_dir=ROOT))
    assert result.status == "completed", result.error
    bounces, apexes, heights = ball_closed_form(result.time)
    seen = state_events(result)
    assert len(seen) == len(bounces) == 8
    assert abs(seen[0] - bounces[0]) < 1e-8
    assert np.abs(np.array(seen) - bounces).max() < 3e-6  # rtol 1e-8's error in v, carried from flight to flight
    assert result.signal("ball.bounces")[-1] == len(bounces)
    assert result.signal("ball.apexes")[-1] == apexes == 9
    assert [e["t"] for e in result.events if e.get("event") == "time event"] == [BALL["t_kick"]]
    assert np.abs(result.signal("ball.h") - heights).max() < 1e-4
    fmi2 = pysim.simulate(pysim.load(ball3(c_fmu_dir, "BouncingBall"), base_dir=ROOT))
    assert np.array_equal(result.to_pandas().to_numpy(), fmi2.to_pandas().to_numpy())
    assert result.events == fmi2.events


def test_fmi3_bouncing_ball_matches_fmpys_model_exchange_loop(c_fmu_dir):
    """Event times within 1e-6 s and heights within 1e-4 of fmpy's FMI 3.0 CVode loop at rtol 1e-10."""
    result = pysim.simulate(pysim.load(ball3(c_fmu_dir, rtol=1e-10), base_dir=ROOT))
    assert_ball_matches_fmpy(result, c_fmu_dir / "BouncingBall3.fmu")
