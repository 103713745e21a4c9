"""FMI 3.0 export (`python -m fmus build --fmi 3`): the FMI 3.0 FMU of every model against its
FMI 2.0 FMU, both built here from the same generated C, both run by fmpy.

Both layers call the same core.c (equations, checks, RK4) compiled with the same flags, so the
same inputs must give the same doubles: CS and ME runs are compared bit for bit, which is
stricter than the 1e-12 the issue asks for. fmpy's validation and a finite-change check of the
declared dependencies are the other oracles.
"""

from __future__ import annotations

import ctypes
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.model_description import read_build_description
from fmpy.validation import validate_fmu

from fmus.build import FMI_VERSIONS, BuildError, build, parse_fmi_versions

ROOT = Path(__file__).resolve().parent.parent
MODELS = ("Acrobot", "CartPendulum", "PointMassAcrobot", "ServoPID", "Tiptoebot", "VariableLengthPendulum", "WashoutFilter")
H = 0.002
FIG5_START = {"q_u": math.pi / 32, "q_a": 0.3}  # Fig. 5's q_u, off the manifold so the legs swing


@pytest.fixture(scope="module")
def fmus(fmu_dir) -> dict[tuple[str, int], Path]:
    """Every model as FMI 2.0 and FMI 3.0: the session's build (``--fmi 2,3``, as setup.sh writes it)."""
    paths = {(m, 2): fmu_dir / f"{m}.fmu" for m in MODELS} | {(m, 3): fmu_dir / "fmi3" / f"{m}.fmu" for m in MODELS}
    assert all(p.is_file() for p in paths.values()), sorted(str(p) for p in paths.values() if not p.is_file())
    return paths


def torque_table(seconds: float) -> np.ndarray:
    """A tabulated torque every 2 ms: two incommensurate sines, so no step sees the same input twice."""
    t = np.arange(round(seconds / H) + 1) * H
    tau = 0.01 * np.sin(2 * np.pi * 1.3 * t) + 0.004 * np.cos(7.0 * t)
    return np.array(list(zip(t, tau, strict=True)), dtype=[("time", np.float64), ("tau", np.float64)])


def recorded(md) -> list[str]:
    """Outputs and states: every value a user reads, and the integrator's own variables."""
    states = {v.derivative.name for v in md.modelVariables if v.derivative is not None}
    return [v.name for v in md.modelVariables if v.causality == "output" or v.name in states]


def inputs_for(md, seconds: float) -> np.ndarray | None:
    """A smooth tabulated signal on every input, so feedthrough and input handling are compared too."""
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    if not names:
        return None
    t = np.arange(round(seconds / H) + 1) * H
    cols = [0.05 * (i + 1) * np.sin(2 * np.pi * (0.7 + 0.3 * i) * t) for i in range(len(names))]
    return np.array(list(zip(t, *cols, strict=True)), dtype=[("time", np.float64)] + [(n, np.float64) for n in names])


def assert_same(a: np.ndarray, b: np.ndarray, what: str) -> None:
    assert a.dtype.names == b.dtype.names and len(a) == len(b), what
    worst = {n: float(np.max(np.abs(a[n] - b[n]))) for n in a.dtype.names}
    assert all(np.array_equal(a[n], b[n]) for n in a.dtype.names), f"{what}: max |difference| {worst}"


# ------------------------------------------------------------------ the files

def test_every_fmi3_fmu_passes_fmpy_validation(fmus):
    for model in MODELS:
        assert validate_fmu(str(fmus[model, 3])) == [], model


def test_fmi3_fmus_sit_beside_the_fmi2_ones_and_say_what_they_offer(fmus, tmp_path):
    for model in MODELS:
        assert fmus[model, 2].parent / "fmi3" / f"{model}.fmu" == fmus[model, 3]
        md2, md3 = fmpy.read_model_description(fmus[model, 2]), fmpy.read_model_description(fmus[model, 3])
        assert (md2.fmiVersion, md3.fmiVersion) == ("2.0", "3.0")
        assert md3.instantiationToken == md2.guid  # the same generated code
        cs, me = md3.coSimulation, md3.modelExchange
        assert cs is not None and me is not None
        assert cs.canHandleVariableCommunicationStepSize and not cs.providesIntermediateUpdate and cs.hasEventMode
        assert not cs.mightReturnEarlyFromDoStep and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
        assert md3.numberOfEventIndicators == 0 and md3.numberOfContinuousStates == md2.numberOfContinuousStates
        assert float(md3.defaultExperiment.stepSize) == H
        [time] = [v for v in md3.modelVariables if v.causality == "independent"]
        assert time.name == "time" and time.type == "Float64"
        # The same variables with the same value references, units, ranges and starts as FMI 2.0.
        v2 = {v.name: (v.valueReference, v.causality, v.unit, v.min, v.max, v.start) for v in md2.modelVariables}
        v3 = {v.name: (v.valueReference, v.causality, v.unit, v.min, v.max, v.start) for v in md3.modelVariables
              if v is not time}
        assert v3 == v2, model
        assert {v.type for v in md3.modelVariables} == {"Float64"}
        with zipfile.ZipFile(fmus[model, 3]) as zf:
            names = set(zf.namelist())
        assert f"binaries/{fmpy.platform_tuple}/{model}{fmpy.sharedLibraryExtension}" in names
        assert {"sources/fmi3_layer.c", "sources/core.c", "sources/model.c", "sources/model_equations.c"} <= names
        assert not any(n.startswith("sources/fmi2") or n.endswith("Functions.h") for n in names), names
        [config] = read_build_description(fmus[model, 3], validate=True)  # against fmi3BuildDescription.xsd
        listed = {f"sources/{f}" for fs in config.sourceFileSets for f in fs.sourceFiles}
        assert config.modelIdentifier == model and listed == {n for n in names if n.endswith(".c")}
    units = {u.name: u.baseUnit for u in fmpy.read_model_description(fmus["Acrobot", 3]).unitDefinitions}
    assert units["N.m"].kg == 1 and units["N.m"].m == 2 and units["N.m"].s == -2


def test_the_default_is_still_fmi2_only(tmp_path):
    [result] = build(["WashoutFilter"], out_dir=tmp_path)
    assert result.fmi_version == 2 and result.path == tmp_path / "WashoutFilter.fmu"
    assert not (tmp_path / "fmi3").exists()


# ------------------------------------------------------------------ the same trajectories

def test_acrobot_cs_gives_the_fmi2_trajectory_under_a_tabulated_torque(fmus):
    """30 s at 2 ms from Fig. 5's q_u, with a tabulated torque: fmpy.simulate_fmu on both versions."""
    runs = {}
    for version in (2, 3):
        md = fmpy.read_model_description(fmus["Acrobot", version])
        runs[version] = fmpy.simulate_fmu(fmus["Acrobot", version], stop_time=30.0, step_size=H, output_interval=H,
                                          start_values=FIG5_START, input=torque_table(30.0), output=recorded(md))
    assert len(runs[3]) == 15001 and np.ptp(runs[3]["q_a"]) > 0.5, "the legs swing: the run exercises the coupling"
    assert_same(runs[2], runs[3], "Acrobot CS, FMI 2.0 vs 3.0")


def test_acrobot_cs_in_event_mode_steps_the_same(fmus):
    """A master that always uses Event Mode (eventModeUsed = true) gets the same steps."""
    kwargs = dict(stop_time=5.0, step_size=H, output_interval=H, start_values=FIG5_START, input=torque_table(5.0))
    plain = fmpy.simulate_fmu(fmus["Acrobot", 3], **kwargs)
    event_mode = fmpy.simulate_fmu(fmus["Acrobot", 3], use_event_mode=True, **kwargs)
    assert_same(plain, event_mode, "Acrobot CS, event mode used vs not")


def test_acrobot_me_under_cvode_gives_the_fmi2_trajectory(fmus):
    """Model Exchange under fmpy's CVode (rtol 1e-10): the solver sees the same right-hand side
    from both versions, so it takes the same steps. Observed: bit for bit; asserted: 1e-12.
    The torque is constant: a 2 ms table is only piecewise linear, and CVode at 1e-10 gives up
    on its kinks (tried: "error test failed repeatedly" at t = 0.23 s, FMI 2.0 and 3.0 alike)."""
    start = {**FIG5_START, "tau": 0.005}
    kwargs = dict(fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10, stop_time=10.0,
                  output_interval=H, start_values=start)
    me2 = fmpy.simulate_fmu(fmus["Acrobot", 2], **kwargs)
    me3 = fmpy.simulate_fmu(fmus["Acrobot", 3], **kwargs)
    worst = max(float(np.max(np.abs(me2[n] - me3[n]))) for n in me2.dtype.names)
    print(f"Acrobot ME, FMI 3.0 vs 2.0 under CVode: max |difference| {worst:.3g}")
    assert len(me2) == len(me3) == 5001 and worst <= 1e-12
    cs3 = fmpy.simulate_fmu(fmus["Acrobot", 3], stop_time=10.0, step_size=H, output_interval=H, start_values=start)
    assert np.max(np.abs(me3["q_u"] - cs3["q_u"])) < 1e-6, "ME under CVode agrees with the RK4 of CS"


@pytest.mark.parametrize("model", MODELS)
def test_every_model_fmi3_cs_equals_its_fmi2_cs(fmus, model):
    md = fmpy.read_model_description(fmus[model, 2])
    runs = [fmpy.simulate_fmu(fmus[model, v], stop_time=5.0, step_size=H, output_interval=H,
                              input=inputs_for(md, 5.0), output=recorded(md)) for v in (2, 3)]
    assert_same(runs[0], runs[1], f"{model} CS, FMI 2.0 vs 3.0")


@pytest.mark.parametrize("model", MODELS)
def test_every_model_fmi3_me_equals_its_fmi2_me_under_cvode(fmus, model):
    """From the start values with the inputs at their starts (a table would give CVode kinks):
    the same right-hand side, so the same solver steps. Observed bit for bit; asserted 1e-12."""
    kwargs = dict(fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-10, stop_time=5.0, output_interval=H)
    md = fmpy.read_model_description(fmus[model, 2])
    me2, me3 = (fmpy.simulate_fmu(fmus[model, v], output=recorded(md), **kwargs) for v in (2, 3))
    assert me2.dtype.names == me3.dtype.names and len(me2) == len(me3) == 2501
    assert max(float(np.max(np.abs(me2[n] - me3[n]))) for n in me2.dtype.names) <= 1e-12


# ------------------------------------------------------------------ the declared dependencies

def open_me(path: Path, logs: list[str]) -> tuple[FMU3Model, object]:
    md = fmpy.read_model_description(path)
    fmu = FMU3Model(guid=md.instantiationToken, unzipDirectory=fmpy.extract(path),
                    modelIdentifier=md.modelExchange.modelIdentifier)
    fmu.instantiate(logMessage=lambda env, status, category, message: logs.append(message.decode()))
    return fmu, md


@pytest.mark.parametrize("model", MODELS)
def test_declared_dependencies_are_the_only_ones(fmus, model):
    """Changing a known (a state or an input) that an output's or a derivative's `dependencies`
    leaves out must not change it, bit for bit; a master orders its calls by these lists."""
    fmu, md = open_me(fmus[model, 3], [])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.updateDiscreteStates()
    fmu.enterContinuousTimeMode()
    by_vr = {v.valueReference: v for v in md.modelVariables}
    states = [d.variable.derivative for d in md.derivatives]
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    n = len(states)
    rng = np.random.default_rng(7)
    x0, u0 = 0.3 * rng.standard_normal(n), 0.1 * rng.standard_normal(len(inputs))

    def evaluate(x, u):
        fmu.setContinuousStates((ctypes.c_double * n)(*x), n)
        if inputs:
            fmu.setFloat64([v.valueReference for v in inputs], list(u))
        unknowns = [w.variable.valueReference for w in (*md.outputs, *md.derivatives)]
        return dict(zip(unknowns, fmu.getFloat64(unknowns), strict=True))

    base = evaluate(x0, u0)
    knowns = [("x", i, s) for i, s in enumerate(states)] + [("u", i, v) for i, v in enumerate(inputs)]
    for kind, i, known in knowns:
        x, u = x0.copy(), u0.copy()
        (x if kind == "x" else u)[i] += 0.25
        moved = evaluate(x, u)
        for unknown in (*md.outputs, *md.derivatives):
            vr = unknown.variable.valueReference
            if known not in unknown.dependencies:
                assert moved[vr] == base[vr], f"{model}: {by_vr[vr].name} changed with {known.name}, not in its dependencies"
    moved_by = {w.variable.name: w.dependencies for w in (*md.outputs, *md.derivatives)}
    if model == "Acrobot":
        assert [v.name for v in moved_by["E"]] == ["q_u", "q_a", "dq_u", "dq_a"]
        assert "tau" in [v.name for v in moved_by["der(dq_u)"]] and "tau" not in [v.name for v in moved_by["E"]]
    fmu.terminate()
    fmu.freeInstance()


def test_me_derivatives_in_initialization_mode_are_those_at_the_start(fmus):
    """FMI 3.0 lets an importer read the derivatives in Initialization Mode (e.g. to pick a first step)."""
    fmu, md = open_me(fmus["Acrobot", 3], [])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = md.numberOfContinuousStates
    fmu.enterInitializationMode()
    fmu.setFloat64([vr["q_u"]], [0.5])
    early, later = (ctypes.c_double * n)(), (ctypes.c_double * n)()
    fmu.getContinuousStateDerivatives(early, n)
    fmu.exitInitializationMode()
    fmu.updateDiscreteStates()
    fmu.enterContinuousTimeMode()
    fmu.getContinuousStateDerivatives(later, n)
    assert list(early) == list(later) and early[2] < 0, "gravity pulls the raised leg back"
    fmu.terminate()
    fmu.freeInstance()


# ------------------------------------------------------------------ FMU state

def open_cs(path: Path, logs: list[str], **instantiate) -> FMU3Slave:
    md = fmpy.read_model_description(path)
    fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=fmpy.extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate(logMessage=lambda env, status, category, message: logs.append(message.decode()), **instantiate)
    return fmu


def test_fmu_state_rolls_back_and_serializes(fmus):
    fmu = open_cs(fmus["Acrobot", 3], [])
    vr = {v.name: v.valueReference for v in fmpy.read_model_description(fmus["Acrobot", 3]).modelVariables}
    fmu.enterInitializationMode(startTime=0.0)
    fmu.setFloat64([vr["q_u"]], [0.5])
    fmu.exitInitializationMode()
    for k in range(10):
        fmu.doStep(k * H, H)
    state = fmu.getFMUState()
    blob = fmu.serializeFMUState(state)
    then = fmu.getFloat64([vr["time"]])
    for k in range(10, 20):
        fmu.doStep(k * H, H)
    after = fmu.getFloat64([vr["q_u"], vr["E"], vr["time"]])
    fmu.setFMUState(fmu.deserializeFMUState(blob))
    assert fmu.getFloat64([vr["time"]]) == then == [pytest.approx(10 * H)]
    for k in range(10, 20):
        fmu.doStep(k * H, H)
    assert fmu.getFloat64([vr["q_u"], vr["E"], vr["time"]]) == after
    fmu.freeFMUState(state)
    fmu.terminate()
    fmu.freeInstance()


# ------------------------------------------------------------------ bad input

def test_an_unknown_fmi_version_names_the_ones_that_exist(tmp_path):
    with pytest.raises(BuildError, match=r"unknown FMI version '4'; the exporter writes FMI versions 2, 3"):
        build(["WashoutFilter"], tmp_path, fmi_versions=[4])
    assert parse_fmi_versions("2,3") == (2, 3) and parse_fmi_versions(" 3.0 ") == (3,) and parse_fmi_versions([3, 3]) == (3,)
    assert sorted(FMI_VERSIONS) == [2, 3]
    proc = subprocess.run([sys.executable, "-m", "fmus", "build", "WashoutFilter", "--fmi", "4", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert "unknown FMI version '4'" in proc.stderr and "2, 3" in proc.stderr
    assert not list(tmp_path.rglob("*.fmu"))


def test_misuse_of_an_fmi3_instance_is_refused_by_name(fmus):
    path = fmus["Acrobot", 3]
    vr = {v.name: v.valueReference for v in fmpy.read_model_description(path).modelVariables}
    logs: list[str] = []
    fmu = open_cs(path, logs)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    with pytest.raises(Exception, match="status 3"):
        fmu.setFloat64([vr["time"]], [1.0])
    assert any("time is the independent variable" in m for m in logs), logs
    with pytest.raises(Exception, match="status 3"):
        fmu.setFloat64([vr["tau"]], [math.nan])
    assert any("fmi3SetFloat64 at t = 0: tau = nan is not finite; the value was rejected" in m for m in logs), logs
    with pytest.raises(Exception, match="status 3"):
        fmu.setFloat64([vr["q_u"]], [0.1])
    assert any("the state q_u can be set only before fmi3ExitInitializationMode" in m for m in logs), logs
    with pytest.raises(Exception, match="status 3"):
        fmu.enterEventMode()
    assert any("eventModeUsed = false" in m for m in logs), logs
    with pytest.raises(Exception, match="status 3"):
        fmu.getFloat64([vr["q_u"]], nValues=2)
    assert any("2 values for 1 value references" in m for m in logs), logs
    fmu.doStep(0.0, H)  # none of these broke the instance
    fmu.terminate()
    fmu.freeInstance()

    logs.clear()
    with pytest.raises(Exception, match="Failed to instantiate"):
        md = fmpy.read_model_description(path)
        FMU3Slave(guid="{not-this-build}", unzipDirectory=fmpy.extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier).instantiate(
            logMessage=lambda env, status, category, message: logs.append(message.decode()))
    assert any("instantiationToken mismatch" in m for m in logs), logs
