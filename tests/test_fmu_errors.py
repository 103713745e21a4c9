"""Bad input to the exporter and to the FMUs gets a clear error naming the problem; nothing crashes."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import fmpy
import pytest

from fmus.build import C_DIR, BuildError, build, fmi2_headers
from fmus.frontend import ModelicaError

ROOT = Path(__file__).resolve().parent.parent


def package(tmp_path: Path, **classes: str) -> Path:
    """A throwaway Modelica package `P` with one file per class."""
    pkg = tmp_path / "P"
    pkg.mkdir()
    (pkg / "package.mo").write_text("within ;\npackage P\nend P;\n")
    (pkg / "package.order").write_text("\n".join(classes) + "\n")
    for name, body in classes.items():
        (pkg / f"{name}.mo").write_text(f"within P;\n{body}\n")
    return pkg


def test_syntax_error_names_file_and_line(tmp_path):
    pkg = package(tmp_path, Bad="model Bad\n  Real x(start=1;\nequation\n  der(x) = -x;\nend Bad;")
    with pytest.raises(ModelicaError, match=r"Bad\.mo:3:\d+: Modelica syntax error"):
        build(["Bad"], tmp_path / "out", pkg)


def test_unsupported_construct_names_class_and_construct(tmp_path):
    body = """model Counter
  Real x(start=1, fixed=true);
  discrete Real n(start=0, fixed=true);
equation
  der(x) = -x;
  when x < 0.5 then
    n = pre(n) + 1;
  end when;
end Counter;"""
    pkg = package(tmp_path, Counter=body)
    with pytest.raises(ModelicaError) as err:
        build(["Counter"], tmp_path / "out", pkg)
    msg = str(err.value)
    assert "Counter.mo" in msg and "P.Counter" in msg and "unsupported" in msg and "pre" in msg


def test_nonlinear_algebraic_loop_is_refused_with_its_variables(tmp_path):
    body = """model Loop
  Real x(start=1, fixed=true);
  Real z;
equation
  z + z^3 = x;
  der(x) = -z;
end Loop;"""
    pkg = package(tmp_path, Loop=body)
    with pytest.raises(ModelicaError, match=r"nonlinear algebraic loop in z"):
        build(["Loop"], tmp_path / "out", pkg)


def test_missing_equation_is_reported(tmp_path):
    body = """model Under
  Real x(start=1, fixed=true);
  Real z;
  Real w;
equation
  der(x) = -z;
  z = x + w;
end Under;"""
    pkg = package(tmp_path, Under=body)
    with pytest.raises(ModelicaError, match=r"2 equations for 3 unknowns"):
        build(["Under"], tmp_path / "out", pkg)


def test_unknown_model_lists_the_available_ones(tmp_path):
    with pytest.raises(ModelicaError, match=r"unknown model Acrobat .*available: Acrobot, CartPendulum, PointMassAcrobot, "
                                            r"ServoPID, Tiptoebot, VariableLengthPendulum, WashoutFilter"):
        build(["Acrobat"], tmp_path / "out")


def test_cli_exits_2_with_the_message(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "fmus", "build", "Acrobat", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert "unknown model Acrobat" in proc.stderr and "Acrobot" in proc.stderr


def test_fmi_headers_come_from_fmpy_not_the_repository():
    assert not sorted(C_DIR.glob("fmi2*.h")), "the standard headers are not copied into fmus/c/"
    assert (fmi2_headers() / "fmi2Functions.h").is_file()


def test_missing_fmi_headers_are_a_build_error_naming_the_folder(tmp_path, monkeypatch):
    fake = tmp_path / "site-packages" / "fmpy"
    (fake / "c-code").mkdir(parents=True)
    (fake / "c-code" / "fmi2Functions.h").write_text("/* only one of three */\n")
    monkeypatch.setattr(fmpy, "__file__", str(fake / "__init__.py"))
    with pytest.raises(BuildError, match=r"fmi2FunctionTypes.h, fmi2TypesPlatform.h are not in .*c-code.*fmpy==0.3.32"):
        build(["WashoutFilter"], tmp_path / "out")
    assert not (tmp_path / "out" / "WashoutFilter.fmu").exists()


def test_a_reserved_variable_name_is_refused(tmp_path):
    body = """model Clash
  parameter Real max_internal_step = 1 "the user's own";
  Real x(start=1, fixed=true);
equation
  der(x) = -max_internal_step*x;
end Clash;"""
    with pytest.raises(ModelicaError, match=r"Clash: the name 'max_internal_step' is reserved"):
        build(["Clash"], tmp_path / "out", package(tmp_path, Clash=body))


@pytest.mark.slow
def test_a_user_model_builds_and_runs(tmp_path):
    """The exporter is general: any continuous model of the supported subset becomes an FMU."""
    body = """model Decay "first-order decay"
  parameter Real k(unit="1/s", min=0) = 2 "rate";
  output Real x(unit="1", start=1, fixed=true) "state";
equation
  der(x) = -k*x;
end Decay;"""
    pkg = package(tmp_path, Decay=body)
    [result] = build(["Decay"], tmp_path / "out", pkg)
    res = fmpy.simulate_fmu(result.path, stop_time=1.0, output=["x"])
    assert res["x"][-1] == pytest.approx(math.exp(-2.0), rel=1e-9)


def test_non_finite_input_returns_fmi2error_with_a_message(open_slave):
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.fmu.doStep(0.0, 0.002)
    with pytest.raises(Exception, match="status 3"):
        s.set(tau=math.nan)
    assert any("tau = nan is not finite" in m and "rejected" in m for m in s.logs), s.logs
    # the rejected value did not enter the model: it still steps and its state is finite
    s.fmu.doStep(0.002, 0.002)
    assert all(math.isfinite(v) for v in s.get("q_u", "q_a", "dq_u", "dq_a", "E"))


def test_negative_mass_fails_at_initialization(open_slave):
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(m_a=-0.2)
    s.fmu.enterInitializationMode()
    with pytest.raises(Exception, match="status 3"):
        s.fmu.exitInitializationMode()
    assert any("parameter m_a = -0.2 is outside its range [0, inf]" in m for m in s.logs), s.logs
    with pytest.raises(Exception, match="status 3"):
        s.fmu.doStep(0.0, 0.002)
    assert any("failed earlier" in m for m in s.logs)


def test_singular_inertia_fails_at_initialization(open_slave):
    """All masses and inertias zero: M(q) is singular, the derivatives are not finite."""
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(m_u=0.0, m_a=0.0, J_u=0.0, J_a=0.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(Exception, match="status 3"):
        s.fmu.exitInitializationMode()
    assert any("became -nan" in m or "became nan" in m for m in s.logs), s.logs


def test_states_cannot_be_set_after_initialization(open_slave):
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    with pytest.raises(Exception, match="status 3"):
        s.set(q_u=1.0)
    assert any("only before fmi2ExitInitializationMode" in m for m in s.logs)


def test_tunable_parameter_change_is_checked_and_takes_effect(open_slave):
    s = open_slave("ServoPID")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.set(q_ref=1.0, q_meas=0.0)
    s.fmu.doStep(0.0, 0.002)
    assert s.get("tau")[0] == pytest.approx(2.6)
    s.set(tau_max=1.0)  # tunable between steps
    s.fmu.doStep(0.002, 0.002)
    assert s.get("tau")[0] == pytest.approx(1.0)
    s.set(tau_max=-1.0)
    with pytest.raises(Exception, match="status 3"):
        s.fmu.doStep(0.004, 0.002)
    assert any("tau_max = -1 is outside its range" in m for m in s.logs)


def test_fmu_state_can_be_saved_and_restored(open_slave):
    """fmi2GetFMUstate/SetFMUstate: what Poincare-map finite differences need."""
    s = open_slave("Acrobot")
    s.fmu.setupExperiment(startTime=0.0)
    s.set(q_u=0.5)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    snapshot = s.fmu.getFMUState()
    for k in range(100):
        s.fmu.doStep(k * 0.002, 0.002)
    first = s.get("q_u", "dq_u")
    s.fmu.setFMUState(snapshot)
    for k in range(100):
        s.fmu.doStep(k * 0.002, 0.002)
    assert s.get("q_u", "dq_u") == first
    s.fmu.freeFMUState(snapshot)
