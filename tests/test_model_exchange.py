"""Model Exchange FMUs integrated by the engine (pysim.cosim.fmu_me), against independent oracles:
closed forms (the bouncing ball's flights), fmpy's own ME loop with CVode at rtol 1e-10, the
same FMU's Co-Simulation interface, and a scipy DOP853 integration of the paper's equations."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pysim
from pysim.cosim.system import read_model_values
from tests.c_fmus import rewrite_fmu, truncated_copy
from tests.reference_acrobot import TABLE_I, plant

ROOT = Path(__file__).resolve().parent.parent
H = 0.002
BALL = dict(h0=1.0, g=9.81, e=0.8, t_kick=1.7, dv=3.0, stop=3.0)


def ball_system(c_fmu_dir: Path, **table) -> dict:
    return {"simulation": {"step": H, "stop_time": BALL["stop"]},
            "components": {"ball": {"fmu": str(c_fmu_dir / "BouncingBall.fmu"), **table}},
            "recording": {"signals": ["ball.h", "ball.v", "ball.bounces", "ball.apexes"]}}


def assert_ball_matches_fmpy(result: pysim.Result, fmu: Path, **fmpy_options) -> None:
    """Bounce times within 1e-6 s and heights on the ticks within 1e-4 of fmpy's CVode loop at
    rtol 1e-10 on the same ball FMU (any FMI version)."""
    seen = state_events(result)
    ref = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10,
                            stop_time=BALL["stop"], output_interval=H, output=["h", "bounces"], **fmpy_options)
    changed = np.nonzero(np.diff(ref["bounces"]))[0] + 1
    assert len(changed) == len(seen) == 8
    assert np.abs(ref["time"][changed] - np.array(seen)).max() < 1e-6
    on_grid = np.isclose(ref["time"][:, None], result.time[None, :], rtol=0, atol=1e-12).any(axis=1)
    _, last = np.unique(ref["time"][on_grid][::-1], return_index=True)  # at an event on a tick: the value after it
    ref_h = ref["h"][on_grid][::-1][last]
    assert len(ref_h) == len(result.time)
    assert np.abs(ref_h - result.signal("ball.h")).max() < 1e-4


def ball_closed_form(t_grid: np.ndarray, kicks: tuple[tuple[float, float], ...] = ((BALL["t_kick"], BALL["dv"]),)
                     ) -> tuple[list[float], int, np.ndarray]:
    """(bounce times, apexes passed by the end, heights on t_grid): ballistic flights, the
    restitution at each impact and the kicks (time, dv) in order, solved exactly (quadratics)."""
    g, e, stop = BALL["g"], BALL["e"], BALL["stop"]
    pieces = []  # (t0, h0, v0) of each flight segment
    t, h, v, pending, bounces, apexes = 0.0, BALL["h0"], 0.0, list(kicks), [], 0
    while t < stop:
        pieces.append((t, h, v))
        t_hit = t + (v + math.sqrt(v * v + 2 * g * h)) / g  # h + v s - g s^2 / 2 = 0
        t_apex = t + v / g if v > 0 else -math.inf
        t_next = min(t_hit, pending[0][0] if pending else math.inf)
        if t < t_apex <= min(t_next, stop):
            apexes += 1
        if t_next >= stop:
            break
        s = t_next - t
        h, v = h + v * s - g * s * s / 2, v - g * s
        if t_next == t_hit:
            bounces.append(t_hit)
            h, v = 0.0, -e * v
        else:
            v += pending.pop(0)[1]
        t = t_next
    starts = np.array([p[0] for p in pieces])
    idx = np.searchsorted(starts, t_grid, side="right") - 1
    s = t_grid - starts[idx]
    heights = np.array([pieces[i][1] for i in idx]) + np.array([pieces[i][2] for i in idx]) * s - g * s * s / 2
    return bounces, apexes, heights


def state_events(result) -> list[float]:
    return [e["t"] for e in result.events if e.get("event") == "state event"]


# ------------------------------------------------------------------ the bouncing ball: events


def test_bouncing_ball_at_the_default_rtol_counts_every_event_and_tracks_the_height(c_fmu_dir):
    result = pysim.simulate(pysim.load(ball_system(c_fmu_dir), base_dir=ROOT))
    assert result.status == "completed", result.error
    bounces, apexes, heights = ball_closed_form(result.time)
    seen = state_events(result)
    assert len(seen) == len(bounces) == 8
    assert abs(seen[0] - bounces[0]) < 1e-8  # located from the event indicator
    # later bounces carry rtol 1e-8's error in v from flight to flight (measured 1.2e-6 s at the 8th)
    assert np.abs(np.array(seen) - bounces).max() < 3e-6
    # counted in the FMU's second event iteration: an importer that did not iterate would show 0
    assert result.signal("ball.bounces")[-1] == len(bounces)
    assert result.signal("ball.apexes")[-1] == apexes == 9  # step events (completedIntegratorStep)
    kicks = [e["t"] for e in result.events if e.get("event") == "time event"]
    assert kicks == [BALL["t_kick"]]
    assert np.abs(result.signal("ball.h") - heights).max() < 1e-4


def test_bouncing_ball_matches_fmpys_model_exchange_loop(c_fmu_dir):
    """Event times within 1e-6 s and heights within 1e-4 of fmpy's CVode at rtol 1e-10."""
    result = pysim.simulate(pysim.load(ball_system(c_fmu_dir, rtol=1e-10), base_dir=ROOT))
    assert_ball_matches_fmpy(result, c_fmu_dir / "BouncingBall.fmu", record_events=True)


@pytest.mark.parametrize("t_kick", [850 * H - 1e-13, 850 * H + 1e-13, 1.7011])
def test_a_time_event_near_or_between_communication_points_happens_once_at_its_time(c_fmu_dir, t_kick):
    """A time event a hair before or after a tick, or between two ticks: CVode stops there exactly,
    and the FMU sees time >= t_kick (no repeated or lost event)."""
    result = pysim.simulate(pysim.load(ball_system(c_fmu_dir, parameters={"t_kick": t_kick}), base_dir=ROOT))
    assert result.status == "completed", result.error
    kicks = [e["t"] for e in result.events if e.get("event") == "time event"]
    assert len(kicks) == 1 and abs(kicks[0] - t_kick) <= 1e-12
    _, _, heights = ball_closed_form(result.time, ((t_kick, BALL["dv"]),))
    assert np.abs(result.signal("ball.h") - heights).max() < 1e-4


def test_at_a_tight_rtol_every_event_is_located_to_1e_8_s(c_fmu_dir):
    """Where the integration error is small, what is left is the root finder's: every bounce time
    within 1e-8 s of the closed form."""
    result = pysim.simulate(pysim.load(ball_system(c_fmu_dir, method="Adams", rtol=1e-12), base_dir=ROOT))
    bounces, _, heights = ball_closed_form(result.time)
    assert np.abs(np.array(state_events(result)) - bounces).max() < 1e-8
    assert np.abs(result.signal("ball.h") - heights).max() < 1e-8


# ------------------------------------------------------------------ smooth models against fmpy and CS


def free_swing(seconds: float, **table) -> dict:
    return {"simulation": {"step": H, "stop_time": seconds},
            "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 0.5}, **table}},
            "recording": {"signals": ["plant.q_u", "plant.q_a", "plant.dq_u", "plant.dq_a"]}}


def test_acrobot_model_exchange_matches_fmpy_cvode_and_its_co_simulation(fmu_dir):
    """A 10 s free swing from q_u = 0.5 at the default rtol 1e-8 (with q_a = -0.3 as well the
    motion is chaotic and the three differ by 1e-6 even at rtol 1e-10)."""
    me = pysim.simulate(pysim.load(free_swing(10.0, interface="ModelExchange"), base_dir=ROOT))
    cs = pysim.simulate(pysim.load(free_swing(10.0), base_dir=ROOT))
    assert me.status == cs.status == "completed"
    ref = fmpy.simulate_fmu(str(fmu_dir / "Acrobot.fmu"), fmi_type="ModelExchange", solver="CVode",
                            relative_tolerance=1e-10, stop_time=10.0, output_interval=H,
                            start_values={"q_u": 0.5}, output=["q_u", "q_a", "dq_u", "dq_a"])
    assert len(ref) == len(me.time)
    for name in ("q_u", "q_a", "dq_u", "dq_a"):
        assert np.abs(ref[name] - me.signal(f"plant.{name}")).max() < 1e-6, name
    for name in ("q_u", "q_a"):  # rad; the velocities differ by up to 1.1e-6 rad/s (rtol 1e-8 of 5 rad/s)
        assert np.abs(cs.signal(f"plant.{name}") - me.signal(f"plant.{name}")).max() < 1e-6, name


def test_an_fmu_made_model_exchange_only_runs_as_model_exchange(fmu_dir, tmp_path):
    """<CoSimulation> removed from a copy: the engine picks Model Exchange by itself, and the run
    is the one interface = "ModelExchange" gives on the original, bit for bit."""
    def drop_cs(member: str, data: bytes) -> bytes:
        if member != "modelDescription.xml":
            return data
        text = data.decode()
        start = text.index("<CoSimulation")
        return (text[:start] + text[text.index("/>", start) + 2:]).encode()

    only_me = rewrite_fmu(fmu_dir / "Acrobot.fmu", tmp_path / "AcrobotME.fmu", drop_cs)
    assert fmpy.read_model_description(str(only_me)).coSimulation is None
    data = free_swing(2.0)
    data["components"]["plant"]["fmu"] = str(only_me)
    system = pysim.load(data, base_dir=ROOT)
    assert "FMI 2.0 Model Exchange (CVode, rtol 1e-08): integrated by the engine" in system.wiring()
    a = pysim.simulate(system)
    b = pysim.simulate(pysim.load(free_swing(2.0, interface="ModelExchange"), base_dir=ROOT))
    assert a.status == "completed"
    assert np.array_equal(a.to_pandas().to_numpy(), b.to_pandas().to_numpy())


# ------------------------------------------------------------------ Fig. 5 closed loop


def scipy_fig5(system, cs) -> np.ndarray:
    """Fig. 5's loop with the plant integrated by scipy (DOP853, rtol 1e-12) from the paper's
    equations (tests/reference_acrobot.py), the same controller, torque held over each tick."""
    controller = system.components["controller"]
    plant_spec = system.components["plant"]
    block = controller.create(read_model_values(plant_spec, controller.model_parameters))
    x = np.array([cs.signal(f"plant.{n}")[0] for n in ("q_u", "q_a", "dq_u", "dq_a")])
    state = dict(zip(("q_u", "q_a", "dq_u", "dq_a"), x, strict=True))
    u = np.array([controller.constants.get(p, state.get(p, 0.0)) for p in controller.inputs])
    y = np.zeros(len(controller.outputs))
    tau_at = controller.outputs.index("tau")
    qu = [x[0]]
    block.reset(0.0, u)
    for k in range(system.n_ticks):
        for i, p in enumerate(controller.inputs):
            if p not in controller.constants:
                u[i] = x[("q_u", "q_a", "dq_u", "dq_a").index(p)]
        block.step(k * H, u, y)
        tau = float(y[tau_at])
        x = solve_ivp(lambda t, s, tau=tau: plant(s, tau, TABLE_I), (k * H, (k + 1) * H), x, method="DOP853",
                      rtol=1e-12, atol=1e-13).y[:, -1]
        qu.append(x[0])
    return np.array(qu)


@pytest.mark.slow  # 30 s of Fig. 5 under CVode at rtol 1e-12: ~18 s
def test_fig5_model_exchange_agrees_with_co_simulation_and_scipy(fmu_dir):
    """1e-6 rad over the 30 s of Fig. 5 needs rtol 1e-12: the loop amplifies an error by ~1e4
    towards the rotation onset (at rtol 1e-8 ME and CS differ by 2e-2 rad at 23 s; see
    docs/model-exchange.md); Adams, the method for a smooth rigid-body plant, at 1e-12."""
    scenario = ROOT / "scenarios" / "fig5_injection.toml"
    cs = pysim.simulate(pysim.load(scenario))
    me_system = pysim.load(scenario, overrides={"plant.interface": "ModelExchange", "plant.method": "Adams",
                                                "plant.rtol": 1e-12})
    me = pysim.simulate(me_system)
    assert me.status == cs.status == "completed"
    for name in ("q_u", "q_a"):
        assert np.abs(cs.signal(f"plant.{name}") - me.signal(f"plant.{name}")).max() < 1e-6, name
    reference = scipy_fig5(me_system, cs)
    assert np.abs(reference - me.signal("plant.q_u")).max() < 1e-6
    assert np.abs(reference - cs.signal("plant.q_u")).max() < 1e-6
    assert abs(me.summary["rotation_onset_s"] - cs.summary["rotation_onset_s"]) < 1e-6


# ------------------------------------------------------------------ errors, checks, run folders


@pytest.mark.parametrize("native", ["1", "0"])
def test_a_failing_model_exchange_fmu_ends_the_run_failed_with_its_partial_trace(fmu_dir, tmp_path, monkeypatch, native):
    """A torque of 1e308 makes the Acrobot's derivatives overflow inside CVode's right-hand side
    (in C, and in the Python callbacks): the FMU's fmi2Error comes out of the solver as the
    run's error, with the FMU's log."""
    monkeypatch.setenv("PYSIM_NATIVE", native)
    data = free_swing(2.0, interface="ModelExchange")
    data["components"]["torque"] = {"block": "pysim.cosim.blocks:StepBlock",
                                    "parameters": {"t_step": 1.0, "initial": 0.0, "final": 1e308, "unit": "N.m"}}
    data["order"] = ["torque"]
    data["connections"] = [{"from": "torque.y", "to": "plant.tau"}]
    result = pysim.simulate(pysim.load(data, base_dir=ROOT), out=tmp_path / "run")
    assert result.status == "failed"
    assert "fmi2GetDerivatives" in result.error and "plant" in result.error
    assert len(result.time) == round(1.0 / H) + 1  # every tick before the failing step
    assert (tmp_path / "run" / "trace.csv").is_file()
    assert "failed" in (tmp_path / "run" / "run.json").read_text()


def test_terminate_simulation_ends_the_run_naming_it(c_fmu_dir):
    """The FMU asks to stop at t_terminate = 1 s (a time event): the run ends there, failed as for
    a CS FMU that refuses to step, naming the request, with the trace up to it."""
    result = pysim.simulate(pysim.load(ball_system(c_fmu_dir, parameters={"t_terminate": 1.0}), base_dir=ROOT))
    assert result.status == "failed"
    assert "terminateSimulation" in result.error and "fmi2NewDiscreteStates" in result.error
    assert result.failed_component["time"] == 1.0
    assert result.time[-1] == pytest.approx(1.0 - H)
    assert len(state_events(result)) == 1  # the first bounce (0.45 s) came before


def test_the_run_folder_keeps_the_events_and_the_solver_settings(c_fmu_dir, tmp_path):
    """events.json holds the FMU's events; system.toml re-runs the same ME set-up, bit for bit."""
    first = pysim.simulate(pysim.load(ball_system(c_fmu_dir, method="Adams", rtol=1e-9), base_dir=ROOT),
                           out=tmp_path / "run")
    text = (tmp_path / "run" / "events.json").read_text()
    assert "state event" in text and "time event" in text and "step event" in text
    again = pysim.load(tmp_path / "run" / "system.toml")
    assert "FMI 2.0 Model Exchange (CVode Adams, rtol 1e-09): integrated by the engine" in again.wiring()
    assert np.array_equal(pysim.simulate(again).to_pandas().to_numpy(), first.to_pandas().to_numpy())


def test_check_prints_the_interface_and_the_solver(fmu_dir):
    out = subprocess.run([sys.executable, "-m", "pysim", "check", str(ROOT / "scenarios" / "fig5_injection.toml"),
                          "--set", 'plant.interface="ModelExchange"'], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "FMI 2.0 Model Exchange (CVode, rtol 1e-08): integrated by the engine" in out.stdout
    cs = subprocess.run([sys.executable, "-m", "pysim", "check", str(ROOT / "scenarios" / "fig5_injection.toml")],
                        capture_output=True, text=True, cwd=ROOT)
    assert "FMI 2.0 Co-Simulation: fixed-step co-simulation" in cs.stdout


@pytest.mark.parametrize("table, message", [
    ({"interface": "ModelExchange", "rtol": 0}, "rtol must be a number in (0, 1)"),
    ({"interface": "ModelExchange", "method": "RK4"}, "use one of Adams, BDF"),
    ({"rtol": 1e-6}, "runs as CoSimulation, which integrates itself"),
    ({"interface": "ME"}, "use one of CoSimulation, ModelExchange"),
])
def test_bad_solver_settings_are_refused_by_name(fmu_dir, table, message):
    with pytest.raises(pysim.SystemFileError, match=message.replace("(", r"\(").replace(")", r"\)")):
        pysim.load(free_swing(1.0, **table), base_dir=ROOT)


def test_an_interface_the_fmu_lacks_is_refused_naming_what_it_offers(c_fmu_dir):
    with pytest.raises(pysim.SystemFileError, match="has no CoSimulation interface; it offers ModelExchange"):
        pysim.load(ball_system(c_fmu_dir, interface="CoSimulation"), base_dir=ROOT)


def test_a_changed_discrete_input_is_an_input_event(c_fmu_dir):
    """One ball's bounces (a discrete Integer output) drive another's kicks (a discrete input,
    which the FMU accepts in event mode only): each bounce of the first kicks the second up by
    kick_dv at the next communication point, and its flights follow the closed form."""
    data = ball_system(c_fmu_dir, rtol=1e-10)
    data["components"]["kicked"] = {"fmu": str(c_fmu_dir / "BouncingBall.fmu"), "rtol": 1e-10,
                                    "parameters": {"t_kick": 10.0, "kick_dv": 0.5}}
    data["connections"] = [{"from": "ball.bounces", "to": "kicked.kicks"}]
    data["recording"]["signals"].append("kicked.h")
    result = pysim.simulate(pysim.load(data, base_dir=ROOT))
    assert result.status == "completed", result.error
    bounces, _, _ = ball_closed_form(result.time)
    ticks = [math.ceil(t / H) for t in bounces]
    assert all(k * H - t > 1e-6 for k, t in zip(ticks, bounces, strict=True))  # no bounce on a tick's edge
    inputs = [e["t"] for e in result.events if e["block"] == "kicked" and e.get("event") == "input event"]
    assert inputs == [k * H for k in ticks]
    _, _, heights = ball_closed_form(result.time, tuple((k * H, 0.5) for k in ticks))
    assert np.abs(result.signal("kicked.h") - heights).max() < 1e-6


def test_the_c_and_python_right_hand_sides_give_the_same_run(c_fmu_dir, monkeypatch):
    """CVode calls native/model_exchange.c when the core is built, Python callbacks otherwise
    (PYSIM_NATIVE=0): the same FMU calls in the same order, so the same trace and events."""
    system = pysim.load(ball_system(c_fmu_dir), base_dir=ROOT)
    c = pysim.simulate(system)
    monkeypatch.setenv("PYSIM_NATIVE", "0")
    py = pysim.simulate(system)
    assert np.array_equal(c.to_pandas().to_numpy(), py.to_pandas().to_numpy())
    assert c.events == py.events


def test_a_batch_varies_the_solver_tolerance(fmu_dir, tmp_path):
    """A study over plant.rtol of Fig. 5 with the plant as ME: worker processes give the
    in-process runs' numbers (the overrides and the component cross the process boundary)."""
    from pysim.batch.command import EXIT_OK, run_batch
    from tests.batch_support import table_without_wall

    scenario = (ROOT / "scenarios" / "fig5_injection.toml").read_text().replace(
        'fmu = "${FMU_DIR}/Acrobot.fmu"', 'fmu = "${FMU_DIR}/Acrobot.fmu"\ninterface = "ModelExchange"')
    (tmp_path / "fig5_me.toml").write_text(scenario)
    (tmp_path / "study.toml").write_text(f"""
system = "{tmp_path / 'fig5_me.toml'}"
seed = 1
metrics = ["E_final", "max_abs_tau"]
[simulation]
stop_time = 1.0
[vary."plant.rtol"]
values = [1e-8, 1e-10]
""")
    outcome = run_batch(tmp_path / "study.toml", tmp_path / "out", progress=False, report=False, workers=1)
    assert outcome.exit_code == EXIT_OK
    rows = table_without_wall(tmp_path / "out" / "results.parquet").to_pylist()
    assert [r["status"] for r in rows] == ["completed", "completed"]
    for row in rows:
        alone = pysim.simulate(pysim.load(tmp_path / "fig5_me.toml", overrides={"plant.rtol": row["plant.rtol"]},
                                          stop_time=1.0))
        assert row["E_final"] == alone.summary["E_final"]
    assert rows[0]["E_final"] != rows[1]["E_final"]  # the tolerance reached the solver


def test_a_broken_model_exchange_library_is_reported_at_load(c_fmu_dir, tmp_path):
    """The load-time binary check looks at the library the component will load (ME here)."""
    broken = truncated_copy(c_fmu_dir / "BouncingBall.fmu", tmp_path / "BouncingBall.fmu")
    data = ball_system(c_fmu_dir)
    data["components"]["ball"]["fmu"] = str(broken)
    with pytest.raises(pysim.SystemFileError, match="BouncingBall"):
        pysim.load(data, base_dir=ROOT)


def test_past_the_kept_events_only_their_count_is_logged(c_fmu_dir, monkeypatch):
    from pysim.cosim import fmu_me

    monkeypatch.setattr(fmu_me, "EVENTS_KEPT", 3)
    result = pysim.simulate(pysim.load(ball_system(c_fmu_dir), base_dir=ROOT))
    mine = [e for e in result.events if e["block"] == "ball"]
    assert len(mine) == 4 and mine[-1]["event"] == "15 more events not kept (the first 3 are)"  # 8 + 9 + 1 in all
