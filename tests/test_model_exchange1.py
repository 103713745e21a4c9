"""FMI 1.0 Model Exchange integrated by the engine (pysim.cosim.fmu1_me), on the hand-written
BouncingBall1 (tests/c_fmus, over cs1_layer.c + me1_layer.c), against the FMI 2.0 BouncingBall
through the engine (the same equations and events: the same CVode settings give the same
doubles), the ball's closed form, and fmpy's own FMI 1.0 ME loop with CVode at rtol 1e-10."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pysim
from pysim.cosim.fmu1_me import ModelExchangeFMU1
from tests.test_model_exchange import BALL, assert_ball_matches_fmpy, ball_closed_form, state_events

ROOT = Path(__file__).resolve().parent.parent
H = 0.002


def ball(c_fmu_dir: Path, model: str = "BouncingBall1", **table) -> dict:
    return {"simulation": {"step": H, "stop_time": BALL["stop"]},
            "components": {"ball": {"fmu": str(c_fmu_dir / f"{model}.fmu"), **table}},
            "recording": {"signals": ["ball.h", "ball.v", "ball.bounces", "ball.apexes"]}}


def test_fmi1_bouncing_ball_has_every_event_and_is_the_fmi2_balls_run(c_fmu_dir):
    """State events, the time event from fmiInitialize's eventInfo, and the step events of
    fmiCompletedIntegratorStep (called after every step: FMI 1.0 has no flag to skip it)."""
    system = pysim.load(ball(c_fmu_dir), base_dir=ROOT)
    assert "FMI 1.0 Model Exchange (CVode, rtol 1e-08): integrated by the engine" in system.wiring()
    result = pysim.simulate(system)
    assert result.status == "completed", result.error
    bounces, apexes, heights = ball_closed_form(result.time)
    seen = state_events(result)
    assert len(seen) == len(bounces) == 8
    assert abs(seen[0] - bounces[0]) < 1e-8
    assert np.abs(np.array(seen) - bounces).max() < 3e-6
    assert result.signal("ball.bounces")[-1] == len(bounces)
    assert result.signal("ball.apexes")[-1] == apexes == 9
    assert [e["t"] for e in result.events if e.get("event") == "time event"] == [BALL["t_kick"]]
    assert np.abs(result.signal("ball.h") - heights).max() < 1e-4
    fmi2 = pysim.simulate(pysim.load(ball(c_fmu_dir, "BouncingBall"), base_dir=ROOT))
    assert np.array_equal(result.to_pandas().to_numpy(), fmi2.to_pandas().to_numpy())
    assert result.events == fmi2.events


def test_fmi1_bouncing_ball_matches_fmpys_model_exchange_loop(c_fmu_dir):
    """Bounce times within 1e-6 s and heights within 1e-4 of fmpy's FMI 1.0 CVode loop at rtol 1e-10.
    (fmpy's FMI 1.0 loop ignores callEventUpdate, so its apex count stays 0; the apex changes no state.)"""
    result = pysim.simulate(pysim.load(ball(c_fmu_dir, rtol=1e-10), base_dir=ROOT))
    assert_ball_matches_fmpy(result, c_fmu_dir / "BouncingBall1.fmu")


def test_a_reset_fmi1_me_component_runs_again_from_its_start(c_fmu_dir):
    """FMI 1.0 ME has no reset function: reset() makes a new instance, and a second run from it
    gives the first run's states."""
    comp = ModelExchangeFMU1("ball", c_fmu_dir / "BouncingBall1.fmu")
    runs = []
    try:
        comp.instantiate()
        for _ in range(2):
            comp.setup(0.0, 1.0, {"t_kick": 0.3})
            comp.exit_initialization()
            for k in range(250):
                comp.do_step(k * H, H)
            runs.append(comp.get(["h", "v", "bounces"]))
            comp.reset()
    finally:
        comp.close()
    assert runs[0] == runs[1]
    # kicked up by 3 m/s at 0.3 s, so not yet down at 0.5 s: h = 1 - g 0.5^2 / 2 + 3 * 0.2
    assert abs(runs[0][0] - (1 - 9.81 * 0.25 / 2 + 0.6)) < 1e-6 and runs[0][2] == 0
