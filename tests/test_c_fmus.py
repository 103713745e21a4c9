"""The hand-written test FMUs (tests/c_fmus) against fmpy: valid FMI 2.0, and the values their
C code promises in closed form; Crashy fails exactly as asked, in a child process."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from tests.c_fmus import build_c_fmu, models, without_member

GAIN = 2.5  # tests/c_fmus/TypedIO/resources/gain.txt


def test_both_models_are_there_and_an_unknown_one_lists_them(tmp_path):
    assert {"TypedIO", "Crashy"} <= set(models())
    with pytest.raises(ValueError, match=r"no test FMU 'Typed'.*available: .*Crashy.*TypedIO"):
        build_c_fmu("Typed", tmp_path)


@pytest.mark.parametrize("name", ["TypedIO", "Crashy"])
def test_fmpy_validation_is_clean(c_fmu_dir, name):
    assert validate_fmu(str(c_fmu_dir / f"{name}.fmu")) == []


def test_the_fmu_holds_binary_description_and_resources(c_fmu_dir):
    with zipfile.ZipFile(c_fmu_dir / "TypedIO.fmu") as zf:
        names = set(zf.namelist())
    assert names == {"modelDescription.xml", f"binaries/{fmpy.platform}/TypedIO.so", "resources/gain.txt"}
    with zipfile.ZipFile(c_fmu_dir / "Crashy.fmu") as zf:
        assert not any(n.startswith("resources/") for n in zf.namelist())


def test_typed_io_declares_every_type_and_causality(c_fmu_dir):
    md = fmpy.read_model_description(c_fmu_dir / "TypedIO.fmu")
    kinds = {(v.type, v.causality) for v in md.modelVariables}
    for t in ("Real", "Integer", "Boolean"):
        assert {(t, "parameter"), (t, "input"), (t, "output")} <= kinds, t
    assert ("String", "parameter") in kinds and ("Real", "calculatedParameter") in kinds


def typed_io_expected(times, k, offset, enabled, threshold, inputs):
    """Closed form of TypedIO/model.c as fmpy drives it: the inputs applied at t_(i-1) are held
    over the step to t_i and are what the sample at t_i sees."""
    rows, total = [], 0
    for i, t in enumerate(times):
        u, _, invert = inputs(times[max(i - 1, 0)])
        if i > 0 and enabled:
            total += inputs(times[i - 1])[1]
        y = (-1 if invert else 1) * (GAIN * k * t * t + u)
        rows.append((y, offset + total, y > threshold))
    return rows


@pytest.mark.parametrize("enabled", [True, False])
def test_typed_io_gives_the_closed_form_values_under_simulate_fmu(c_fmu_dir, enabled):
    def inputs(t):  # (u, increment, invert): one jump at t = 0.5, on the communication grid
        return (0.3, 1, False) if t < 0.5 - 1e-12 else (-0.2, 3, True)

    table = np.array([(0.0, 0.3, 1, False), (0.5, 0.3, 1, False), (0.5, -0.2, 3, True), (1.0, -0.2, 3, True)],
                     dtype=[("time", float), ("u", float), ("increment", np.int32), ("invert", np.bool_)])
    params = dict(k=2.0, offset=5, enabled=enabled, threshold=1.0, mode="quadratic")
    res = fmpy.simulate_fmu(c_fmu_dir / "TypedIO.fmu", stop_time=1.0, output_interval=0.1, input=table,
                            start_values=params, output=["y", "counter", "above", "gain"])
    assert len(res) == 11 and np.all(res["gain"] == GAIN)
    expected = typed_io_expected(res["time"], 2.0, 5, enabled, 1.0, inputs)
    assert res["y"] == pytest.approx([e[0] for e in expected], rel=1e-12, abs=1e-12)
    assert list(res["counter"]) == [e[1] for e in expected]
    assert list(res["above"]) == [e[2] for e in expected]
    # the inputs did change the outputs, both ways round
    assert res["y"][-1] < 0 and res["counter"][-1] == (5 + 5 * 1 + 5 * 3 if enabled else 5)
    assert res["above"].any() and not res["above"].all()


def test_typed_io_linear_mode_is_the_default(c_fmu_dir):
    res = fmpy.simulate_fmu(c_fmu_dir / "TypedIO.fmu", output=["y", "counter"])
    assert res["y"] == pytest.approx(GAIN * 1.0 * res["time"], rel=1e-12)
    assert list(res["counter"]) == list(range(len(res)))


def test_typed_io_rejects_an_unknown_mode_naming_the_modes(c_fmu_dir):
    logs = []
    with pytest.raises(FMICallException):
        fmpy.simulate_fmu(c_fmu_dir / "TypedIO.fmu", start_values={"mode": "cubic"},
                          logger=lambda env, name, status, cat, msg: logs.append(msg.decode()))
    assert any('mode = "cubic" is not a mode; modes: "linear", "quadratic"' in m for m in logs), logs


def test_typed_io_without_its_resource_fails_at_instantiate_with_a_message(c_fmu_dir, tmp_path):
    broken = without_member(c_fmu_dir / "TypedIO.fmu", tmp_path / "TypedIO.fmu", "resources/")
    logs = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmpy.simulate_fmu(broken, logger=lambda env, name, status, cat, msg: logs.append(msg.decode()))
    assert any("TypedIO cannot read" in m and "resources/gain.txt is missing" in m for m in logs), logs


def test_the_layer_enforces_causality_and_variability(c_fmu_dir, tmp_path):
    md = fmpy.read_model_description(c_fmu_dir / "TypedIO.fmu")
    unzip = fmpy.extract(c_fmu_dir / "TypedIO.fmu", unzipdir=tmp_path / "u")
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="TypedIO", instanceName="t")
    logs = []
    from fmpy.fmi2 import (
        calloc,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
        free,
    )
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: logs.append(msg.decode()))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu.instantiate(callbacks=cb)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.setString([0], ["quadratic"])
        fmu.setInteger([0], [7])
        fmu.enterInitializationMode()
        assert fmu.getInteger([2]) == [7] and fmu.getReal([2]) == [GAIN]  # outputs valid in initialization
        fmu.exitInitializationMode()
        with pytest.raises(FMICallException, match="fmi2SetInteger"):
            fmu.setInteger([2], [1])
        with pytest.raises(FMICallException, match="fmi2SetReal"):
            fmu.setReal([1], [5.0])
        fmu.setReal([0], [3.0])  # k is tunable
        fmu.doStep(0.0, 0.5)
        assert fmu.getReal([4]) == pytest.approx([GAIN * 3.0 * 0.25])
        assert fmu.getString([0]) == [b"quadratic"]
        assert any("counter is calculated by the FMU and cannot be set" in m for m in logs)
        assert any("threshold is a fixed parameter; set it before fmi2ExitInitializationMode" in m for m in logs)
    finally:
        fmu.freeInstance()


# ------------------------------------------------------------------ Crashy, each fault in a child process

CHILD = textwrap.dedent("""
    import sys, fmpy
    def finished(time, recorder):
        print("t", round(time, 9), flush=True)
        return True
    def log(env, name, status, cat, msg):
        print("log", msg.decode(), flush=True)
    try:
        r = fmpy.simulate_fmu(sys.argv[1], start_values=eval(sys.argv[2]), stop_time=1.0, output_interval=0.1,
                              output=["y"], step_finished=finished, logger=log)
    except Exception as e:
        print("exception", e, flush=True)
        sys.exit(3)
    print("y", repr(list(r["y"])), flush=True)
""")


def crashy(fmu, timeout=None, **start):
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(fmu), repr(start)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        hung = False
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        hung = True
    times = [float(line.split()[1]) for line in out.splitlines() if line.startswith("t ")]
    return proc.returncode, hung, times, out, err


@pytest.mark.parametrize("mode, sig", [(0, signal.SIGABRT), (1, signal.SIGSEGV)])
def test_crashy_kills_its_process_by_the_signal_at_t_fault(c_fmu_dir, mode, sig):
    rc, hung, times, out, err = crashy(c_fmu_dir / "Crashy.fmu", timeout=60, x=2.0, mode=mode)
    assert not hung and rc == -sig, (rc, out, err)
    assert times and times[-1] == pytest.approx(0.5), "the steps before t_fault completed"


def test_crashy_hangs_until_killed(c_fmu_dir):
    """Wait for the last step before t_fault to be reported, then the child must still be
    running (in fmi2DoStep) a while later, and only SIGKILL ends it."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(c_fmu_dir / "Crashy.fmu"), repr(dict(x=2.0, mode=2, t_fault=0.3))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        times = []
        for line in proc.stdout:  # blocks until the child prints; it never prints after t_fault
            if line.startswith("t "):
                times.append(float(line.split()[1]))
                if times[-1] >= 0.3 - 1e-9:
                    break
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(timeout=1.5)
    finally:
        proc.kill()
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    assert times[-1] == pytest.approx(0.3)


def test_crashy_returns_fmi2error_with_a_message(c_fmu_dir):
    rc, hung, times, out, err = crashy(c_fmu_dir / "Crashy.fmu", timeout=60, x=2.0, mode=3)
    assert rc == 3 and not hung, (rc, out, err)
    assert "failing as asked (mode 3, fmi2Error)" in out and "x = 2 > threshold = 1 at t = 0.5" in out
    assert "exception" in out and times[-1] == pytest.approx(0.5)


@pytest.mark.parametrize("mode", [0, 1, 2, 3])
def test_crashy_below_the_threshold_completes_with_y_equal_x_t(c_fmu_dir, mode):
    rc, hung, times, out, err = crashy(c_fmu_dir / "Crashy.fmu", timeout=60, x=0.75, mode=mode)
    assert rc == 0 and not hung, (rc, out, err)
    y = eval(next(line for line in out.splitlines() if line.startswith("y "))[2:])
    assert y == pytest.approx(0.75 * np.arange(11) * 0.1, rel=1e-12, abs=1e-15)


def test_crashy_rejects_an_unknown_mode(c_fmu_dir):
    rc, hung, times, out, err = crashy(c_fmu_dir / "Crashy.fmu", timeout=60, x=2.0, mode=9)
    assert rc == 3 and "mode = 9 is not a mode; modes: 0 abort, 1 SIGSEGV, 2 hang, 3 fmi2Error" in out
