"""Native blocks (pysim.cosim.native_block): the VNHC controller's generated C called by the native
core, against the Python controller (the reference).

Why exact equality: the generated C is built from the same lines of vnhc.py (CasADi's cos/sin/atan
in place of math's) and compiled without FMA contraction, so it performs the same IEEE operations
in the same order, and the native core gathers the same inputs into the same buffers; any
difference, even one ulp, would mean the two statements or the two schedules diverged.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import pysim
from pysim.acrobot.dynamics import AcrobotParams
from pysim.acrobot.supervisor import OscillationSupervisor, RotationSupervisor
from pysim.acrobot.vnhc import VNHCController
from pysim.cosim import native
from pysim.cosim.master import Master
from pysim.cosim.native_block import NativeStep

ROOT = Path(__file__).resolve().parent.parent
MODEL = AcrobotParams.table_one().as_dict()
GEN = {"controller.generated": True}
SCENARIOS = ["fig5_injection", "fig7_dissipation", "bench_servo"]  # whose controller is the VNHC block alone
SUPERVISED = ["fig8_oscillation_a", "fig8_oscillation_b", "fig9_rotation_a", "fig9_rotation_b"]
BOTH = {"controller.generated": True, "supervisor.generated": True}


def assert_same(a: pysim.Result, b: pysim.Result) -> None:
    assert (a.status, a.ticks, a.rows, a.columns, a.error) == (b.status, b.ticks, b.rows, b.columns, b.error)
    assert a.data.tobytes() == b.data.tobytes()  # bit for bit, NaN too
    assert a.events == b.events


def test_setpoint_step_equals_the_python_step():
    """Setpoint mode's one-sample memory too: repeated times keep it, the servo's range clamps."""
    ref = VNHCController(mode="setpoint", model=MODEL, q_a_limit=0.5)
    gen = VNHCController(mode="setpoint", model=MODEL, q_a_limit=0.5, generated=True)
    rng = np.random.default_rng(8)
    u, y_ref, y_gen = np.zeros(5), np.zeros(3), np.zeros(3)
    u[:] = [0.1, 0.2, 0.3, -0.1, 10.0]
    ref.reset(0.0, u)
    gen.reset(0.0, u)
    clamped = 0
    t = 0.0
    for i in range(3000):
        u[:] = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-10, 10, 2), rng.uniform(-20, 20)]
        t += 0.0 if i % 7 == 0 else 0.002  # a repeated time must not shift the memory
        ref.step(t, u, y_ref)
        gen.step(t, u, y_gen)
        assert y_gen.tobytes() == y_ref.tobytes(), (i, u, y_ref, y_gen)
        clamped += abs(y_ref[0]) == 0.5
    assert clamped > 100


@pytest.mark.parametrize("mode", ["torque", "setpoint"])
def test_the_native_step_names_a_non_finite_I_as_the_python_step_does(mode):
    u = np.array([0.1, 0.2, 0.0, 0.0, np.nan])
    with pytest.raises(ValueError) as py:
        VNHCController(mode=mode, model=MODEL).step(0.0, u, np.zeros(3))
    gen = VNHCController(mode=mode, model=MODEL, generated=True)
    assert isinstance(gen.native_step(), NativeStep)
    assert VNHCController(mode=mode, model=MODEL).native_step() is None  # the Python block stays Python
    with pytest.raises(ValueError) as c:
        gen.step(0.0, u, np.zeros(3))
    assert str(c.value) == str(py.value) and "input I=nan is not finite" in str(c.value)


@pytest.mark.parametrize("name", SCENARIOS)
def test_native_blocks_give_the_python_blocks_trace(fmu_dir, name):
    """Python block in the native core = native block in the native core = native block (through
    ctypes) in the Python loop."""
    path = ROOT / "scenarios" / f"{name}.toml"
    python = pysim.simulate(pysim.load(path))
    assert python.status == "completed", python.error
    generated = pysim.load(path, GEN)
    assert_same(python, pysim.simulate(generated, native=True))
    assert_same(python, pysim.simulate(generated, native=False))


@pytest.mark.parametrize("make", [lambda **kw: OscillationSupervisor(q_des=1.2, delta=0.05, model=MODEL, **kw),
                                  lambda **kw: RotationSupervisor(p_des=0.19, delta=0.05, model=MODEL, **kw)],
                         ids=["oscillation", "rotation"])
def test_supervisor_steps_equal_the_python_steps(make):
    """A random walk of (q_u, p_u) that rotates both ways and turns often: the same I every sample
    and the same decision log, entry for entry."""
    ref, gen = make(), make(generated=True)
    rng = np.random.default_rng(9)
    u, y_ref, y_gen = np.array([0.3, 0.0]), np.zeros(1), np.zeros(1)
    ref.reset(0.0, u)
    gen.reset(0.0, u)
    q, p, t = 0.3, 0.0, 0.0
    for i in range(20_000):
        p += rng.normal(0.0, 0.02)
        q += 0.002 * 40.0 * p + rng.normal(0.0, 0.01)
        t += 0.0 if i % 11 == 0 else 0.002  # a repeated time decides nothing
        u[:] = (math.remainder(q, 2 * math.pi) if i % 3 else q, p)  # wrapped and unwrapped inputs
        ref.step(t, u, y_ref)
        gen.step(t, u, y_gen)
        assert y_gen.tobytes() == y_ref.tobytes(), i
    events = ref.events()
    assert len(events) > 200 and {e["trigger"] for e in events} > {"initial"}
    assert gen.events() == events


@pytest.mark.parametrize("name", SUPERVISED)
def test_native_supervisor_and_controller_give_the_python_trace(fmu_dir, name):
    path = ROOT / "scenarios" / f"{name}.toml"
    python = pysim.simulate(pysim.load(path))
    assert python.status == "completed", python.error
    assert len(python.events) > 2
    generated = pysim.load(path, BOTH)
    assert_same(python, pysim.simulate(generated, native=True))
    assert_same(python, pysim.simulate(generated, native=False))


def test_a_system_of_fmus_and_native_blocks_has_no_python_per_tick(fmu_dir):
    """The stretch runs with every block native (and so with the GIL released)."""
    system = pysim.load(ROOT / "scenarios" / "fig5_injection.toml", GEN, stop_time=0.1)
    master = Master(system, native=True)
    seen = []
    advance = native.NativeSchedule.advance

    def spy(schedule, k0, k1, buffer):
        seen.append((schedule.blocks.all_native, [s is not None for s in schedule.native_steps]))
        return advance(schedule, k0, k1, buffer)

    native.NativeSchedule.advance = spy
    try:
        trace = master.run(None)
    finally:
        native.NativeSchedule.advance = advance
    assert trace.exception is None
    assert seen and all(s == (1, [True]) for s in seen)


def nan_I_system(generated: bool) -> pysim.System:
    """Fig. 5 with the controller's I from a step block that turns NaN at t = 1 s."""
    data = tomllib.loads((ROOT / "scenarios" / "fig5_injection.toml").read_text())
    data.pop("analysis")
    data["simulation"]["stop_time"] = 2.0
    data["order"] = ["fault", "controller"]
    data["components"]["fault"] = {"block": "pysim.cosim.blocks:StepBlock",
                                   "parameters": {"t_step": 1.0, "initial": 10.0, "final": math.nan}}
    ctrl = data["components"]["controller"]
    ctrl.pop("inputs")
    ctrl["parameters"]["generated"] = generated
    data["connections"].append({"from": "fault.y", "to": "controller.I"})
    return pysim.load(data)


@pytest.mark.parametrize("loop", [True, False], ids=["native-core", "python-loop"])
def test_a_non_finite_input_fails_the_run_as_the_python_block_does(fmu_dir, loop):
    a = pysim.simulate(nan_I_system(False), native=loop)
    b = pysim.simulate(nan_I_system(True), native=loop)
    assert b.status == "failed" and b.failed_component["component"] == "controller"
    assert "block 'controller' raised at t=1 s: ValueError: VNHCController input I=nan is not finite" in b.error
    assert_same(a, b)
    assert b.rows == 500  # the partial trace: rows 0..499, up to the tick before t = 1 s


@pytest.mark.slow
@pytest.mark.parametrize(("study", "shorten", "rotating"), [("fig6_monte_carlo", ("stop_time = 50.0", "stop_time = 30.0"), 5),
                                                          ("onset_I_friction", None, 10)])
def test_a_study_slice_gives_the_same_table_with_native_blocks(fmu_dir, tmp_path, study, shorten, rotating):
    """A 20-run slice of each study that runs the VNHC controller (both use native blocks; Fig. 6
    shortened to 30 s), against the same slice with the Python controller."""
    from pysim.batch.command import prepare, run_batch

    text = (ROOT / "studies" / f"{study}.toml").read_text()
    key = '"controller.generated" = true'
    assert key in text, f"the {study} study should use the native controller"
    text = text.replace('system = "../scenarios/', f'system = "{ROOT}/scenarios/')
    if shorten:
        text = text.replace(*shorten)
    tables = []
    for generated in ("true", "false"):
        path = tmp_path / f"{study}-{generated}.toml"
        path.write_text(text.replace(key, f'"controller.generated" = {generated}'))
        assert prepare(path, runs=1).system.blocks["controller"].parameters["generated"] is (generated == "true")
        outcome = run_batch(path, tmp_path / f"out-{generated}", workers=1, runs=20, progress=False, report=False)
        assert outcome.exit_code == 0, outcome.message
        rows = pq.read_table(tmp_path / f"out-{generated}" / "results.parquet").to_pylist()
        tables.append([{k: v for k, v in r.items() if k != "wall_s"} for r in rows])
    assert len(tables[0]) == 20 and all(r["status"] == "completed" for r in tables[0])
    assert sum(r["rotation_onset_s"] is not None for r in tables[0]) > rotating  # the metric is really there
    assert tables[0] == tables[1]
