"""FMI 3.0 Co-Simulation import: every type, arrays, Event Mode, resources, the refusals.

The oracles are independent of the engine: ``fmpy.simulate_fmu`` at the same step (every
numeric output bit for bit), the closed forms of the hand-written TypedIO3
(tests/c_fmus/TypedIO3/model.c), and FMUs built here by a third-party producer from PyPI
(pythonfmu3 for FMI 3.0, pythonfmu for FMI 2.0) from the scripts in tests/third_party_fmus.
"""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import simulate_fmu

import pysim
from pysim.cosim import toml_writer
from tests.c_fmus import rewrite_fmu

ROOT = Path(__file__).resolve().parent.parent
H = 0.01
SCALE = 1.5  # tests/c_fmus/TypedIO3/resources/scale.txt
PERIOD = 0.25  # TypedIO3's time events
NUMERIC = ["y64", "y32", "o_i8", "o_u8", "o_i16", "o_u16", "o_i32", "o_u32", "o_i64", "o_u64", "o_bool", "o_mode",
           "w", "M", "label_len", "blob_sum", "crossings", "ticks"]
# One value of every type, each inside its own type's range and outside the narrower ones.
OVERRIDES = {"gain": 3.0, "k32": 0.3, "i8": -100, "u8": 250, "i16": -32000, "u16": 65000, "i32": -2100000000,
             "u32": 4200000000, "i64": -2**40, "u64": 2**52, "flag": True, "mode": 2, "label": "twelve chars",
             "blob": "01ff7f", "period": 0.2}


@pytest.fixture(scope="module")
def third_party(tmp_path_factory) -> Path:
    """Oscillator3.fmu (pythonfmu3, FMI 3.0) and Oscillator2.fmu (pythonfmu, FMI 2.0), built here."""
    out = tmp_path_factory.mktemp("third_party_fmus")
    for tool, script in (("pythonfmu3", "Oscillator3.py"), ("pythonfmu", "Oscillator2.py")):
        proc = subprocess.run([str(Path(sys.executable).with_name(tool)), "build", "-f",
                               str(ROOT / "tests" / "third_party_fmus" / script), "-d", str(out)],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def system(components: dict, stop: float = 1.0, **rest) -> dict:
    return {"simulation": {"step": H, "stop_time": stop}, "components": components, **rest}


def columns(ref: np.ndarray, name: str) -> dict[str, np.ndarray]:
    """fmpy's column ``name`` as the engine names it: ``name`` or ``name[i]`` / ``name[i,j]`` (1-based)."""
    values = ref[name]
    if values.ndim == 1:
        return {name: values.astype(float)}
    flat = values.reshape(len(values), -1)
    shape = values.shape[1:]
    return {f"{name}[{','.join(str(i + 1) for i in idx)}]": flat[:, k].astype(float)
            for k, idx in enumerate(np.ndindex(*shape))}


def last_row_per_time(ref: np.ndarray) -> np.ndarray:
    """fmpy records a communication point twice when Event Mode ran there (before and after): keep the after."""
    keep = np.append(ref["time"][1:] != ref["time"][:-1], True)
    return ref[keep]


def run_cli(tmp_path: Path, data: dict, *args: str) -> subprocess.CompletedProcess:
    scenario = tmp_path / "system.toml"
    scenario.write_text(toml_writer.dumps(data))
    return subprocess.run([sys.executable, "-m", "pysim", *args, str(scenario)] if args[0] == "check" else
                          [sys.executable, "-m", "pysim", args[0], str(scenario), *args[1:]],
                          cwd=ROOT, capture_output=True, text=True, timeout=180)


# ------------------------------------------------------------------ every type, through the CLI

def test_cli_run_is_bit_identical_to_fmpy_for_every_fmi3_type(c_fmu_dir, tmp_path):
    fmu = str(c_fmu_dir / "TypedIO3.fmu")
    data = system({"t3": {"fmu": fmu, "parameters": OVERRIDES, "start": {"v[2]": 0.5, "u": 0.25, "i_in": 7, "b_in": True}}})
    out = tmp_path / "out"
    proc = run_cli(tmp_path, data, "run", "--out", str(out), "--no-plots")
    assert proc.returncode == 0, proc.stderr
    ours = pd.read_csv(out / "trace.csv")
    ref = simulate_fmu(fmu, step_size=H, stop_time=1.0, output_interval=H, output=NUMERIC,
                       start_values={**OVERRIDES, "v": [0.0, 0.5, 0.0], "u": 0.25, "i_in": 7, "b_in": True})
    assert len(ref) == len(ours) == 101
    assert np.array_equal(ref["time"], ours["time"].to_numpy())
    compared = 0
    for name in NUMERIC:
        for column, values in columns(ref, name).items():
            assert np.array_equal(values, ours[f"t3.{column}"].to_numpy()), column
            compared += 1
    assert compared == 16 + 3 + 6  # scalars, w[1..3], M[1..2, 1..3]
    # and the closed forms, so both are right, not just equal
    t = ours["time"].to_numpy()
    ticks = np.floor(t / 0.2 + 1e-9)
    assert np.array_equal(ours["t3.ticks"], ticks)
    assert np.array_equal(ours["t3.y64"], SCALE * 3.0 * (0.25 + t))
    assert np.array_equal(ours["t3.y32"], (np.float32(0.3) * t.astype(np.float32)).astype(float))
    assert np.array_equal(ours["t3.o_u32"], 4200000000 + ticks)
    assert np.array_equal(ours["t3.o_i32"], -2100000000 + ticks + 7)
    assert np.array_equal(ours["t3.o_u64"], 2**52 + ticks)
    assert np.array_equal(ours["t3.o_bool"], (True ^ True ^ (ticks % 2 == 1)).astype(float))
    assert np.all(ours["t3.o_mode"] == 2) and np.all(ours["t3.label_len"] == 12)
    assert np.all(ours["t3.blob_sum"] == 0x01 + 0xFF + 0x7F)
    assert np.array_equal(ours["t3.w[2]"], 3.0 * 0.5 + 2 + t)
    assert np.array_equal(ours["t3.M[2,3]"], 23 + t)


def test_resources_and_calculated_parameters_reach_the_engine(c_fmu_dir):
    result = pysim.simulate(pysim.load(system({"t3": {"fmu": str(c_fmu_dir / "TypedIO3.fmu")}}, 0.1)))
    assert result.status == "completed", result.error
    assert result.model_parameters["t3"]["scale"] == SCALE  # read from resources/scale.txt at instantiation


def test_a_wrong_instantiation_token_fails_with_the_fmus_own_message(c_fmu_dir, tmp_path):
    broken = rewrite_fmu(c_fmu_dir / "TypedIO3.fmu", tmp_path / "Token.fmu", lambda m, d: d.replace(
        b'instantiationToken="{3f1c2b9e', b'instantiationToken="{00000000') if m == "modelDescription.xml" else d)
    result = pysim.simulate(pysim.load(system({"t3": {"fmu": str(broken)}}, 0.1)))
    assert result.status == "failed"
    assert "fmi3InstantiateCoSimulation" in result.error and "does not match the model's" in result.error


# ------------------------------------------------------------------ Event Mode

@pytest.mark.parametrize("native", [True, False])
def test_event_mode_through_the_api_is_bit_identical_to_fmpy(c_fmu_dir, native):
    fmu = str(c_fmu_dir / "TypedIO3.fmu")
    loaded = pysim.load(system({"t3": {"fmu": fmu, "event_mode": True}}))
    reloaded = pysim.load(tomllib.loads(loaded.to_toml()))  # as from the run folder's system.toml
    assert reloaded.fmus["t3"].kind.options == {"event_mode": True}
    overridden = pysim.load(system({"t3": {"fmu": fmu}}), overrides={"t3.event_mode": True})  # --set t3.event_mode=true
    assert overridden.fmus["t3"].kind.options == {"event_mode": True}
    result = pysim.simulate(loaded, native=native)
    assert result.status == "completed", result.error
    ref = simulate_fmu(fmu, step_size=H, stop_time=1.0, output_interval=H, output=NUMERIC, use_event_mode=True)
    assert len(ref) > 101  # fmpy recorded the event points twice: Event Mode ran
    ref = last_row_per_time(ref)
    assert np.array_equal(ref["time"], result.time)
    for name in NUMERIC:
        for column, values in columns(ref, name).items():
            assert np.array_equal(values, result.signal(f"t3.{column}")), column
    t = result.time
    assert np.array_equal(result.signal("t3.ticks"), np.floor(t / PERIOD + 1e-9))
    # sin(2 pi t) - 0.5 crosses zero upwards at t = 1/12: seen at the end of the step holding it
    assert np.array_equal(result.signal("t3.crossings"), (t >= 0.09 - 1e-9).astype(float))


def test_without_event_mode_the_fmu_handles_its_events_the_same(c_fmu_dir):
    fmu = str(c_fmu_dir / "TypedIO3.fmu")
    with_mode = pysim.simulate(pysim.load(system({"t3": {"fmu": fmu, "event_mode": True}})))
    without = pysim.simulate(pysim.load(system({"t3": {"fmu": fmu}})))
    ref = simulate_fmu(fmu, step_size=H, stop_time=1.0, output_interval=H, output=["ticks", "crossings"])
    for name in ("ticks", "crossings"):
        assert np.array_equal(ref[name].astype(float), without.signal(f"t3.{name}")), name
        assert np.array_equal(with_mode.signal(f"t3.{name}"), without.signal(f"t3.{name}")), name


@pytest.mark.parametrize("native", [True, False])
def test_a_failing_or_terminating_step_is_reported_alike_by_both_loops(c_fmu_dir, native):
    fmu = str(c_fmu_dir / "TypedIO3.fmu")
    failed = pysim.simulate(pysim.load(system({"t3": {"fmu": fmu, "parameters": {"fail_at": 0.5}}})), native=native)
    assert failed.status == "failed"
    assert "component 't3': fmi3DoStep returned fmi3Error at t=0.5 s" in failed.error
    assert "failing as asked: t = 0.51 > fail_at = 0.5" in failed.error  # the FMU's own log
    assert len(failed.time) == 51  # rows 0 .. 0.5 s
    stopped = pysim.simulate(pysim.load(system({"t3": {"fmu": fmu, "parameters": {"stop_at": 0.25}}})), native=native)
    assert stopped.status == "failed"
    assert "fmi3DoStep returned fmi3OK at t=0.25 s: the FMU asked to terminate the simulation" in stopped.error


# ------------------------------------------------------------------ arrays: connected element by element

@pytest.mark.parametrize("native", [True, False])
def test_array_elements_connect_to_each_other_and_to_an_fmi2_fmu(c_fmu_dir, native):
    """a.w[2] -> b.v[1], a.M[2,3] -> b.u, b.w[1] -> the FMI 2.0 TypedIO's u, its counter -> b.i_in:
    TypedIO3 declares no dependencies, so each output depends on every input (FMI's rule) and b is
    read after its inputs are set: a value reaches b's outputs at the same instant; the closed forms
    say where each came from."""
    data = system({"a": {"fmu": str(c_fmu_dir / "TypedIO3.fmu")},
                   "b": {"fmu": str(c_fmu_dir / "TypedIO3.fmu"), "parameters": {"gain": 4.0}},
                   "f2": {"fmu": str(c_fmu_dir / "TypedIO.fmu")}},
                  connections=[{"from": "a.w[2]", "to": "b.v[1]"}, {"from": "a.M[2,3]", "to": "b.u"},
                               {"from": "b.w[1]", "to": "f2.u"}, {"from": "f2.counter", "to": "b.i_in"}])
    result = pysim.simulate(pysim.load(data), native=native)
    assert result.status == "completed", result.error
    t = result.time
    a_w2 = result.signal("a.w[2]")
    assert np.array_equal(a_w2, 2.0 * 0 + 2 + t)
    b_w1 = result.signal("b.w[1]")
    assert np.array_equal(b_w1, 4.0 * a_w2 + 1 + t)  # b's v[1] is a's w[2] at the same t_k
    assert np.array_equal(result.signal("b.w[2]"), 2 + t)  # v[2], v[3] keep their start values
    assert np.array_equal(result.signal("b.y64"), SCALE * 4.0 * (result.signal("a.M[2,3]") + t))
    assert np.array_equal(result.signal("b.o_i32"), -2000000000 + result.signal("b.ticks")
                          + result.signal("f2.counter"))  # f2's counter depends on no input: read at t_k first
    assert np.array_equal(result.signal("f2.u")[1:], b_w1[1:])  # the master's slot, read by f2 at t_k


def test_every_fmi3_type_is_range_checked_with_the_variable_named(c_fmu_dir):
    base = system({"t3": {"fmu": str(c_fmu_dir / "TypedIO3.fmu")}})
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(base, overrides={"t3.i8": 128, "t3.u8": -1, "t3.u64": 2**64, "t3.blob": "0g", "t3.k32": "x",
                                    "t3.flag": 1, "t3.mode": 1.5, "t3.n": 4})
    msg = str(info.value)
    assert "parameters 'i8' must fit an Int8 (-128 .. 127), got 128" in msg
    assert "parameters 'u8' must fit a UInt8 (0 .. 255), got -1" in msg
    assert f"parameters 'u64' must fit a UInt64 (0 .. {2**64 - 1}), got {2**64}" in msg
    assert "parameters 'blob' must be a string of hex digits (Binary" in msg
    assert "parameters 'k32' must be a number (Real), got 'x'" in msg
    assert "parameters 'flag' must be true or false (Boolean), got 1" in msg
    assert "parameters 'mode' must be an integer (Integer), got 1.5" in msg
    assert "'n' is a structural parameter (it sizes the FMU's arrays, laid out at load time from its start value 3)" in msg
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(base, overrides={"t3.v[4]": 1.0})
    assert "no variable 'v[4]'" in str(info.value) and "v[3]" in str(info.value)
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load({**base, "recording": {"signals": ["t3.M"]}})
    assert "'t3.M' does not exist ('M' is an array: name its elements, M[1,1] .. M[2,3])" in str(info.value)


# ------------------------------------------------------------------ refused by name

def _with_clock(member: str, data: bytes) -> bytes:
    if member != "modelDescription.xml":
        return data
    return data.replace(b"  </ModelVariables>", b'    <Clock name="tick" valueReference="90" causality="input" '
                        b'variability="discrete" intervalVariability="constant" intervalDecimal="0.1" />\n  </ModelVariables>')


def test_clocks_and_scheduled_execution_are_refused_by_name(c_fmu_dir, tmp_path):
    clocked = rewrite_fmu(c_fmu_dir / "TypedIO3.fmu", tmp_path / "Clocked.fmu", _with_clock)
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(system({"t3": {"fmu": str(clocked)}}))
    msg = str(info.value)
    assert "Clocked.fmu has clocks (tick)" in msg and "Scheduled Execution are not supported" in msg
    cs_only = (b' canHandleVariableCommunicationStepSize="true" hasEventMode="true"\n'
               b'    canReturnEarlyAfterIntermediateUpdate="false" providesIntermediateUpdate="false"')
    se = rewrite_fmu(c_fmu_dir / "TypedIO3.fmu", tmp_path / "SE.fmu", lambda m, d: d.replace(
        b"<CoSimulation ", b"<ScheduledExecution ").replace(cs_only, b"") if m == "modelDescription.xml" else d)
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(system({"t3": {"fmu": str(se)}}))
    assert "SE.fmu offers only FMI 3.0 Scheduled Execution, which is not supported" in str(info.value)


def test_event_mode_is_refused_where_it_cannot_apply(c_fmu_dir, third_party):
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(system({"f2": {"fmu": str(c_fmu_dir / "TypedIO.fmu"), "event_mode": True}}))
    assert "event_mode is an FMI 3.0 Co-Simulation option, and TypedIO.fmu is FMI 2.0" in str(info.value)
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(system({"o": {"fmu": str(third_party / "Oscillator3.fmu"), "event_mode": True}}))
    assert "Oscillator3.fmu has no Event Mode" in str(info.value)


def test_check_prints_each_fmus_version_interface_and_loop(c_fmu_dir, tmp_path):
    data = system({"t3": {"fmu": str(c_fmu_dir / "TypedIO3.fmu"), "event_mode": True},
                   "t2": {"fmu": str(c_fmu_dir / "TypedIO.fmu")}, "t1": {"fmu": str(c_fmu_dir / "TypedIO1.fmu")}})
    proc = run_cli(tmp_path, data, "check")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "FMI 3.0 Co-Simulation: fixed-step co-simulation, stepped in the native core (when built)" in out
    assert "Event Mode after each step that needs it (event_mode = true)" in out
    assert "FMI 2.0 Co-Simulation: fixed-step co-simulation, stepped in the native core" in out
    assert "FMI 1.0 Co-Simulation: fixed-step co-simulation, stepped on the Python path" in out


# ------------------------------------------------------------------ a third-party producer

def test_pythonfmu3_and_pythonfmu_fmus_are_bit_identical_to_fmpy(third_party, tmp_path):
    for name in ("Oscillator3", "Oscillator2"):
        fmu = str(third_party / f"{name}.fmu")
        data = system({"osc": {"fmu": fmu, "parameters": {"k": 5.0, "c": 0.1}, "start": {"force": 0.5}}})
        out = tmp_path / name
        proc = run_cli(tmp_path, data, "run", "--out", str(out), "--no-plots")
        assert proc.returncode == 0, proc.stderr
        ours = pd.read_csv(out / "trace.csv")
        via_api = pysim.simulate(pysim.load(data))
        ref = simulate_fmu(fmu, step_size=H, stop_time=1.0, output_interval=H,
                           start_values={"k": 5.0, "c": 0.1, "force": 0.5})
        assert len(ref) == len(ours) == 101
        outputs = [n for n in ref.dtype.names if n != "time"]
        assert set(outputs) >= {"x", "v", "steps", "moving"}
        for output in outputs:
            for column, values in columns(ref, output).items():
                assert np.array_equal(values, ours[f"osc.{column}"].to_numpy()), (name, column)
                assert np.array_equal(values, via_api.signal(f"osc.{column}")), (name, column)
        assert np.array_equal(ours["osc.steps"], np.arange(101))


def _reference_jacobi(fmu3: str, fmu2: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """x of both oscillators, each one's force the other's x of the step before: a Jacobi loop
    written with fmpy's own FMU3Slave and FMU2Slave, the oracle for the engine's wiring."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md3, md2 = read_model_description(fmu3), read_model_description(fmu2)
    vr3 = {v.name: v.valueReference for v in md3.modelVariables}
    vr2 = {v.name: v.valueReference for v in md2.modelVariables}
    s3 = FMU3Slave(guid=md3.guid, unzipDirectory=extract(fmu3), modelIdentifier=md3.coSimulation.modelIdentifier)
    s2 = FMU2Slave(guid=md2.guid, unzipDirectory=extract(fmu2), modelIdentifier=md2.coSimulation.modelIdentifier)
    s3.instantiate()
    s2.instantiate()
    s3.enterInitializationMode(startTime=0.0, stopTime=n * H)
    s2.setupExperiment(startTime=0.0, stopTime=n * H)
    s2.enterInitializationMode()
    s3.exitInitializationMode()
    s2.exitInitializationMode()
    x3, x2 = [s3.getFloat64([vr3["x"]])[0]], [s2.getReal([vr2["x"]])[0]]
    for k in range(1, n + 1):
        s3.setFloat64([vr3["force"]], [x2[-1]])
        s2.setReal([vr2["force"]], [x3[-1]])
        t = (k - 1) * H
        s3.doStep(t, k * H - t)
        s2.doStep(t, k * H - t)
        x3.append(s3.getFloat64([vr3["x"]])[0])
        x2.append(s2.getReal([vr2["x"]])[0])
    for s in (s3, s2):
        s.terminate()
        s.freeInstance()
    return np.array(x3), np.array(x2)


@pytest.mark.parametrize("native", [True, False])
def test_third_party_fmi3_and_fmi2_fmus_connected_match_a_jacobi_loop_over_fmpy(third_party, native):
    fmu3, fmu2 = str(third_party / "Oscillator3.fmu"), str(third_party / "Oscillator2.fmu")
    # pythonfmu's ModelStructure lists no dependencies: by FMI's rule x would depend on force, and the
    # two would be an algebraic loop; x is a state, so the system file says so
    data = system({"o3": {"fmu": fmu3, "feedthrough": {"x": []}}, "o2": {"fmu": fmu2, "feedthrough": {"x": []}}},
                  connections=[{"from": "o3.x", "to": "o2.force"}, {"from": "o2.x", "to": "o3.force"}])
    result = pysim.simulate(pysim.load(data), native=native)
    assert result.status == "completed", result.error
    x3, x2 = _reference_jacobi(fmu3, fmu2, 100)
    assert np.array_equal(result.signal("o3.x"), x3)
    assert np.array_equal(result.signal("o2.x"), x2)
    assert not np.array_equal(x3, simulate_fmu(fmu3, step_size=H, stop_time=1.0, output_interval=H)["x"])  # coupled
