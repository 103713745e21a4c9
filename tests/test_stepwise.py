"""The stepwise API (pysim.start): advancing in pieces is one simulate, bit for bit, in both
loops; set changes the run from the next tick on and is in events.json; what cannot be set is
refused by name; closing frees the FMUs.

The oracle is pysim.simulate itself on the same system: the same master, so any difference,
even one ulp, means a piece boundary changed what a tick does.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import pysim

ROOT = Path(__file__).resolve().parent.parent
LOOPS = [pytest.param(False, id="python"), pytest.param(True, id="native")]


def scenario(name: str, stop_time: float = 3.0) -> pysim.System:
    return pysim.load(ROOT / "scenarios" / f"{name}.toml", stop_time=stop_time)


@pytest.mark.parametrize("native", LOOPS)
@pytest.mark.parametrize("name", ["fig5_injection", "bench_servo"])
def test_advancing_in_pieces_is_one_simulate_bit_for_bit(fmu_dir, name, native):
    system = scenario(name)  # 1500 ticks: pieces of 1, 7, 1000 ticks, a time, then the rest
    whole = pysim.simulate(system, native=native)
    with pysim.start(system, native=native) as sim:
        assert sim.time == 0.0 and sim.ticks == 0
        sim.step(1)
        sim.step(7)
        assert sim.ticks == 8 and sim.time == 8 * system.step
        sim.step(1000)
        sim.advance(to=2.5)
        assert sim.ticks == 1250
        sim.advance()
        assert sim.status == "completed"
        result = sim.result()
    assert result.status == whole.status == "completed"
    assert result.data.tobytes() == whole.data.tobytes()
    assert result.events == whole.events and result.summary == whole.summary


@pytest.mark.parametrize("native", LOOPS)
def test_the_run_folder_is_the_same_as_simulates(fmu_dir, tmp_path, native):
    system = scenario("bench_servo", 2.5)  # flushes at 500, 1000 rows: pieces straddle them
    pysim.simulate(system, tmp_path / "whole", native=native)
    with pysim.start(system, tmp_path / "pieces", native=native) as sim:
        for n in (1, 7, 492, 500, 1):
            sim.step(n)
        sim.advance()
    for name in ("trace.csv", "events.json", "summary.json"):
        assert (tmp_path / "pieces" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name
    assert json.loads((tmp_path / "pieces" / "run.json").read_text())["status"] == "completed"


def test_get_reads_the_current_values(fmu_dir):
    system = scenario("bench_servo", 1.0)
    whole = pysim.simulate(system)
    with pysim.start(system) as sim:
        sim.advance(to=0.5)
        k = sim.ticks
        assert sim.get("plant.q_u") == whole.signal("plant.q_u")[k]
        assert sim.get("controller.q_a_ref") == whole.signal("controller.q_a_ref")[k]
        assert sim.get("servo.k_p") == whole.model_parameters["servo"]["k_p"]  # not in the trace: asked of the FMU
        with pytest.raises(KeyError, match="has no variable 'nope'; it has: .*q_u"):
            sim.get("plant.nope")
        with pytest.raises(KeyError, match="no component 'pump'; components: plant, servo, washout, controller"):
            sim.get("pump.q")


def test_a_time_between_ticks_is_refused_naming_the_ticks_around_it(fmu_dir):
    with pysim.start(scenario("fig5_injection", 1.0)) as sim:
        with pytest.raises(ValueError, match=r"not a tick of the 0.002 s step; the ticks around it are t = 0.01 s and 0.012"):
            sim.advance(to=0.011)
        sim.advance(to=0.1 + 1e-13)  # a float's rounding away from a tick is that tick
        assert sim.ticks == 50
        with pytest.raises(ValueError, match="already at t = 0.1 s; it only goes forward"):
            sim.advance(to=0.05)
        with pytest.raises(ValueError, match="past the stop time 1.0 s"):
            sim.advance(to=2.0)
        with pytest.raises(ValueError, match="whole number of ticks"):
            sim.step(1.5)


@pytest.mark.parametrize("native", LOOPS)
def test_set_changes_the_trajectory_from_the_next_tick_on_and_is_an_event(fmu_dir, tmp_path, native):
    system = scenario("fig5_injection", 2.0)
    whole = pysim.simulate(system, native=native)
    with pysim.start(system, tmp_path / "run", native=native) as sim:
        sim.advance(to=1.0)
        k = sim.ticks
        sim.set("controller.I", 5.0)
        assert sim.get("controller.I") == 5.0
        sim.advance()
        result = sim.result()
    tau, tau0 = result.signal("controller.tau"), whole.signal("controller.tau")
    assert result.data[:k + 1].tobytes() == whole.data[:k + 1].tobytes()  # nothing before the set moves
    assert tau[k + 1] != tau0[k + 1]  # the controller uses the new I at the very next tick
    assert not np.array_equal(result.signal("plant.q_u")[k + 2:], whole.signal("plant.q_u")[k + 2:])
    event = {"t": 1.0, "block": "controller", "event": "set", "variable": "I", "value": 5.0}
    assert event in result.events
    assert event in json.loads((tmp_path / "run" / "events.json").read_text())


def test_set_takes_fmu_inputs_and_tunable_parameters_and_refuses_the_rest_by_name(fmu_dir, c_fmu_dir):
    system = scenario("bench_servo", 1.0)
    whole = pysim.simulate(system)
    with pysim.start(system) as sim:
        sim.advance(to=0.5)
        k = sim.ticks
        sim.set("servo.k_p", 0.0)  # a tunable parameter of an FMU
        assert sim.get("servo.k_p") == 0.0
        with pytest.raises(ValueError, match=r"'servo.q_ref' cannot be set mid-run: it is an input driven by a "
                                           r"connection; settable now: .*servo.k_p"):
            sim.set("servo.q_ref", 0.1)
        with pytest.raises(ValueError, match="'plant.q_u' cannot be set mid-run: it is an output"):
            sim.set("plant.q_u", 0.1)
        with pytest.raises(ValueError, match="'controller.q_u' cannot be set mid-run: it is connected"):
            sim.set("controller.q_u", 0.1)
        sim.advance()
        tau = sim.result().signal("servo.tau")
    assert np.array_equal(tau[:k + 1], whole.signal("servo.tau")[:k + 1]) and tau[k + 1] != whole.signal("servo.tau")[k + 1]
    typed = pysim.load({"simulation": {"step": 0.01, "stop_time": 0.2},
                        "components": {"typed": {"fmu": str(c_fmu_dir / "TypedIO.fmu")}}})
    with pysim.start(typed) as sim:
        sim.step(3)
        with pytest.raises(ValueError, match=r"'typed.threshold' cannot be set mid-run: it is a fixed parameter: set it "
                                           r"before the run, pysim.load\(..., overrides=\{\"typed.threshold\": ...\}\); "
                                           r"settable now: .*typed.k"):
            sim.set("typed.threshold", 2.0)
        sim.set("typed.u", 0.25)  # an unconnected FMU input
        sim.step(1)
        assert sim.get("typed.u") == 0.25


def test_closing_frees_the_fmus_and_ends_the_run_stopped(fmu_dir):
    system = scenario("bench_servo", 1.0)
    with pysim.start(system) as sim:
        sim.step(10)
        comps = list(sim.master.components.values())
        assert all(c._c is not None for c in comps)
    assert all(c._c is None for c in comps)  # fmi2FreeInstance ran
    result = sim.result()
    assert result.status == "stopped" and result.rows == 11 and result.ticks == 10
    assert result.error == "stopped by the caller at t=0.02 s, before the stop time 1 s"
    with pytest.raises(RuntimeError, match="the run has ended"):
        sim.step(1)


def test_a_failing_fmu_raises_from_the_step_that_met_it(c_fmu_dir, tmp_path):
    system = pysim.load({"simulation": {"step": 0.01, "stop_time": 2.0},
                         "components": {"crashy": {"fmu": str(c_fmu_dir / "Crashy.fmu"),
                                                   "parameters": {"x": 2.0, "threshold": 1.0, "t_fault": 0.5, "mode": 3}}}})
    whole = pysim.simulate(system)
    with pysim.start(system, tmp_path / "run") as sim:
        sim.step(10)
        with pytest.raises(pysim.ComponentError):
            sim.advance()
    result = sim.result()
    assert result.status == whole.status == "failed" and result.error == whole.error
    assert result.data.tobytes() == whole.data.tobytes()
    assert json.loads((tmp_path / "run" / "run.json").read_text())["status"] == "failed"


def test_signals_between_steps_reach_the_handler_pysim_replaced(fmu_dir, tmp_path):
    """A stepwise run holds SIGTERM from its start to its end (swapping the handlers at every
    advance cost 14 us of a step): between its advances a SIGTERM reaches the program's own
    handler, inside an advance it ends the run "interrupted" with its files, and once the last run
    is closed the program's handler is back. A child process, so that real signals can be sent."""
    import os
    import signal
    import subprocess
    import sys

    code = f"""
import os, signal, threading, time
import pysim
from pysim.cosim.errors import RunInterrupted
seen = []
def mine(signum, frame):
    seen.append(signum)
signal.signal(signal.SIGTERM, mine)
system = pysim.load({str(ROOT / "scenarios" / "fig5_injection.toml")!r}, stop_time=30.0)
a = pysim.start(system)
b = pysim.start(system, {str(tmp_path / "run")!r})
a.step(10)
os.kill(os.getpid(), signal.SIGTERM)  # between advances: the program's handler
print("between", seen)
a.close()
print("after closing one", signal.getsignal(signal.SIGTERM) is mine)
for attempt in range(2):  # a signal 2 ms into an advance of 5000 ticks (~30 ms): inside it
    threading.Timer(0.002, os.kill, (os.getpid(), signal.SIGTERM)).start()
    try:
        b.step(5000)
    except RunInterrupted as exc:
        print("inside", exc.signal_name, exc.result.status)
        break
    time.sleep(0.01)
print("restored", signal.getsignal(signal.SIGTERM) is mine, seen)
"""
    res = subprocess.run([sys.executable, "-X", "faulthandler", "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT), "PYSIM_FMU_DIR": str(fmu_dir)})
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0] == f"between [{int(signal.SIGTERM)}]"
    assert lines[1] == "after closing one False"  # b still runs: pysim's handler stays
    assert lines[2].startswith("inside SIGTERM ")
    assert lines[3] == f"restored True [{int(signal.SIGTERM)}]", lines  # the inside one was pysim's
    assert json.loads((tmp_path / "run" / "run.json").read_text())["status"] == lines[2].split()[-1]
