"""SSP import: hand-written SSP files (folders and .ssp archives, SSP 1.0 and 2.0) load as the
system they describe, run, and refuse what the engine does not support by name and line.

Oracles: fmpy.simulate_fmu for a lone FMU set through .ssv values (bit-identical), the closed
forms of a linear transformation and of a unit conversion evaluated on the recorded source
signal of the same row, and the equivalent TOML system run through the same master."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pysim
from pysim.cosim.errors import SystemFileError
from tests.ssp_files import connector, inline_parameters, ssd, ssv, write_folder, zip_folder

ROOT = Path(__file__).resolve().parent.parent
H = 0.002
DEG = 0.017453292519943295  # rad per degree, as ssd:Units defines "deg" below

UNITS = """  <ssd:Units>
    <ssc:Unit name="rad"><ssc:BaseUnit rad="1"/></ssc:Unit>
    <ssc:Unit name="deg"><ssc:BaseUnit rad="1" factor="0.017453292519943295"/></ssc:Unit>
    <ssc:Unit name="N.m"><ssc:BaseUnit kg="1" m="2" s="-2"/></ssc:Unit>
  </ssd:Units>
"""


def rig_body(extra_system: str = "", extra_connection: str = "", start_time: str = "0") -> str:
    """Acrobot ('the plant'), a washout filter inside the nested system 'bench.io' reached through
    its connector 'angle' in degrees, and a servo fed the hip angle through a linear transformation."""
    return f"""  <ssd:System name="top">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/plant%20params.ssv" prefix="the plant."/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="the plant" source="resources/Acrobot.fmu">
        <ssd:Connectors>
          {connector("q_u", "output", "rad")}
          {connector("q_a", "output")}
          {connector("tau", "input")}
        </ssd:Connectors>
        {inline_parameters({"q_u": 0.3, "b_u": 0.001}, "inline")}
      </ssd:Component>
      <ssd:System name="bench.io">
        <ssd:Connectors>
          {connector("angle", "input", "rad")}
        </ssd:Connectors>
        {inline_parameters({"washout.T": 0.03}, "nested")}
        <ssd:Elements>
          <ssd:Component name="washout" source="resources/WashoutFilter.fmu">
            <ssd:Connectors>
              {connector("q_u", "input", "deg")}
            </ssd:Connectors>
            <ssd:ParameterBindings>
              <ssd:ParameterBinding source="resources/washout.ssv"/>
            </ssd:ParameterBindings>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="angle" endElement="washout" endConnector="q_u"/>
        </ssd:Connections>
      </ssd:System>
      <ssd:Component name="servo" source="resources/ServoPID.fmu">
        <ssd:Connectors>
          {connector("q_meas", "input")}
          {connector("tau", "output", "N.m")}
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="the plant" startConnector="q_u" endElement="bench.io" endConnector="angle"/>
      <ssd:Connection startElement="the plant" startConnector="q_a" endElement="servo" endConnector="q_meas">
        <ssc:LinearTransformation factor="2.0" offset="0.5"/>
      </ssd:Connection>
      <ssd:Connection startElement="servo" startConnector="tau" endElement="the plant" endConnector="tau"/>{extra_connection}
    </ssd:Connections>{extra_system}
  </ssd:System>
{UNITS}  <ssd:DefaultExperiment startTime="{start_time}" stopTime="2.0"/>
"""


def make_rig(folder: Path, fmu_dir: Path, version: str = "1.0", **kw: str) -> Path:
    return write_folder(folder, ssd(rig_body(**kw), version=version),
                        {f"resources/{n}.fmu": fmu_dir / f"{n}.fmu" for n in ("Acrobot", "WashoutFilter", "ServoPID")},
                        {"resources/plant params.ssv": ssv({"b_u": 0.002, "m_a": 0.2}),
                         "resources/washout.ssv": ssv({"T": 0.02})})


@pytest.fixture()
def rig(tmp_path: Path, fmu_dir: Path) -> Path:
    return make_rig(tmp_path / "rig", fmu_dir)


def test_the_handmade_ssp_loads_as_the_system_it_describes(rig: Path) -> None:
    system = pysim.load(rig)
    assert list(system.fmus) == ["the plant", "bench.io.washout", "servo"]  # nested system flattened, path kept
    plant = system.fmus["the plant"]
    # the top system's binding (prefix "the plant.", a file name with a space) wins over the component's own
    assert plant.parameters == {"b_u": 0.002, "m_a": 0.2}
    assert plant.start == {"q_u": 0.3}
    # the nested system's binding ("washout.T", resolved inside 'bench.io') wins over the component's .ssv
    assert system.fmus["bench.io.washout"].parameters == {"T": 0.03}
    assert system.stop_time == 2.0 and system.step == H and system.n_ticks == 1000
    labels = {c.label for c in system.connections}
    assert "servo.tau -> the plant.tau" in labels
    assert "ssp:servo.q_meas.y -> servo.q_meas" in labels and "the plant.q_a -> ssp:servo.q_meas.u" in labels


def test_linear_transformation_and_unit_conversion_reach_the_input_in_the_same_tick(rig: Path) -> None:
    result = pysim.simulate(pysim.load(rig))
    assert result.status == "completed", result.error
    q_u, q_a = result.signal("the plant.q_u"), result.signal("the plant.q_a")
    assert np.ptp(q_a) > 0.01 and np.ptp(q_u) > 0.01  # the signals move: the checks below are not on constants
    # target = factor * source + offset, on the source of the same row
    assert np.array_equal(result.signal("servo.q_meas"), 2.0 * q_a + 0.5)
    # rad -> deg by the units' BaseUnit factors: SI = 1*x + 0, deg = (SI - 0) / factor
    washout_in = result.signal("bench.io.washout.q_u")
    assert np.array_equal(washout_in, (q_u * 1.0 + 0.0 - 0.0) / DEG)
    assert np.max(np.abs(washout_in - np.degrees(q_u))) < 1e-12 * np.max(np.abs(np.degrees(q_u)))


def test_archive_folder_and_ssp_2_0_give_the_same_run(rig: Path, tmp_path: Path, fmu_dir: Path) -> None:
    archive = zip_folder(rig, tmp_path / "rig.ssp")
    v2 = make_rig(tmp_path / "rig2", fmu_dir, version="2.0")
    runs = [pysim.simulate(pysim.load(p)) for p in (rig, archive, v2)]
    assert all(r.status == "completed" for r in runs)
    assert runs[0].columns == runs[1].columns == runs[2].columns
    assert np.array_equal(runs[0].data, runs[1].data) and np.array_equal(runs[0].data, runs[2].data)


def test_a_lone_fmu_set_by_ssv_matches_fmpy_simulate_fmu_bit_for_bit(tmp_path: Path, fmu_dir: Path) -> None:
    from fmpy import simulate_fmu

    body = f"""  <ssd:System name="only">
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/Acrobot.fmu">
        <ssd:Connectors>{connector("q_u", "output")}</ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding source="resources/p.ssv"/></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="3"/>
"""
    values = {"q_u": 1.0, "q_a": 0.3, "dq_u": -0.5, "b_u": 0.001, "c_a": 0.002}
    folder = write_folder(tmp_path / "one", ssd(body), {"resources/Acrobot.fmu": fmu_dir / "Acrobot.fmu"},
                          {"resources/p.ssv": ssv(values)})
    ours = pysim.simulate(pysim.load(folder))
    names = ["q_u", "q_a", "dq_u", "dq_a", "E"]
    ref = simulate_fmu(str(fmu_dir / "Acrobot.fmu"), step_size=H, stop_time=3.0, output_interval=H,
                       start_values=values, output=names)
    assert len(ref) == ours.rows == 1501
    for n in names:
        assert np.array_equal(ref[n], ours.signal(f"plant.{n}")), n


def test_overrides_and_fmu_swaps_address_ssp_components_by_their_names(rig: Path, fmu_dir: Path) -> None:
    system = pysim.load(rig, overrides={"the plant.b_u": 0.003, "bench.io.washout.T": 0.05, "the plant.q_a": 0.1,
                                        "the plant.fmu": str(fmu_dir / "fmi3" / "Acrobot.fmu")})
    plant = system.fmus["the plant"]
    assert plant.parameters["b_u"] == 0.003 and plant.parameters["m_a"] == 0.2 and plant.start == {"q_u": 0.3, "q_a": 0.1}
    assert plant.kind.fmi_version == "3.0"
    assert system.fmus["bench.io.washout"].parameters == {"T": 0.05}
    assert pysim.simulate(system).status == "completed"
    with pytest.raises(SystemFileError, match=r"no parameter 'nope'.*|no variable 'nope'"):
        pysim.load(rig, overrides={"servo.nope": 1.0})


def test_model_exchange_and_fmi_3_components(tmp_path: Path, fmu_dir: Path) -> None:
    body = f"""  <ssd:System name="two">
    <ssd:Elements>
      <ssd:Component name="me" source="resources/Acrobot.fmu" implementation="ModelExchange">
        <ssd:Connectors>{connector("q_u", "output")}</ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="fmi3 cs" source="resources/fmi3/Acrobot.fmu">
        <ssd:Connectors>{connector("q_u", "output")}</ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment stopTime="0.5"/>
"""
    folder = write_folder(tmp_path / "kinds", ssd(body), {"resources/Acrobot.fmu": fmu_dir / "Acrobot.fmu",
                                                           "resources/fmi3/Acrobot.fmu": fmu_dir / "fmi3" / "Acrobot.fmu"})
    system = pysim.load(folder, overrides={"me.q_u": 0.4, "fmi3 cs.q_u": 0.4})
    assert system.fmus["me"].kind.interface == "ModelExchange"
    assert (system.fmus["fmi3 cs"].kind.fmi_version, system.fmus["fmi3 cs"].kind.interface) == ("3.0", "CoSimulation")
    result = pysim.simulate(system)
    assert result.status == "completed", result.error
    # the same pendulum, integrated by the engine's CVode and by the FMU's own solver: close, not equal
    assert abs(result.signal("me.q_u")[-1] - result.signal("fmi3 cs.q_u")[-1]) < 1e-4
    assert result.signal("me.q_u")[-1] != 0.4


def line_of(text: str, needle: str) -> int:
    return text[:text.index(needle)].count("\n") + 1


@pytest.mark.parametrize("extra, element", [
    ({"extra_system": "\n    <ssd:SignalDictionaries><ssd:SignalDictionary name=\"d\" source=\"d.ssb\"/>"
                      "</ssd:SignalDictionaries>"},
     "ssd:SignalDictionaries"),
    ({"extra_connection": "\n      <ssd:Connection startElement=\"the plant\" startConnector=\"q_u\" endElement=\"servo\" "
      "endConnector=\"q_meas\"><ssc:IntegerMappingTransformation/></ssd:Connection>"},
     "ssc:IntegerMappingTransformation"),
])
def test_unsupported_elements_are_refused_by_name_with_their_line(tmp_path: Path, fmu_dir: Path, extra: dict,
                                                                  element: str) -> None:
    folder = make_rig(tmp_path / "bad", fmu_dir, **extra)
    text = (folder / "SystemStructure.ssd").read_text()
    with pytest.raises(SystemFileError) as info:
        pysim.load(folder)
    message = str(info.value)
    assert f"SystemStructure.ssd line {line_of(text, '<' + element)}: {element}" in message
    assert "not supported" in message


def test_a_parameter_mapping_is_refused_by_name(tmp_path: Path, fmu_dir: Path) -> None:
    folder = make_rig(tmp_path / "ssm", fmu_dir)
    ssd_path = folder / "SystemStructure.ssd"
    text = ssd_path.read_text().replace(
        '<ssd:ParameterBinding source="resources/washout.ssv"/>',
        '<ssd:ParameterBinding source="resources/washout.ssv">\n'
        '                <ssd:ParameterMapping source="resources/map.ssm"/>\n              </ssd:ParameterBinding>')
    ssd_path.write_text(text)
    with pytest.raises(SystemFileError, match=rf"line {line_of(text, '<ssd:ParameterMapping')}: ssd:ParameterMapping"):
        pysim.load(folder)


def test_bad_references_name_the_problem_the_line_and_what_exists(tmp_path: Path, fmu_dir: Path) -> None:
    folder = make_rig(tmp_path / "refs", fmu_dir, start_time="1.0",
                      extra_connection='\n      <ssd:Connection startElement="the plant" startConnector="q_x" '
                                       'endElement="servo" endConnector="q_meas"/>')
    text = (folder / "SystemStructure.ssd").read_text()
    with pytest.raises(SystemFileError) as info:
        pysim.load(folder)
    message = str(info.value)
    bad_line = line_of(text, 'startConnector="q_x"')
    assert f"line {bad_line}: 'the plant' has no connector 'q_x'; its connectors: q_a, q_u, tau" in message
    assert "startTime=1: the engine's clock starts at t = 0" in message
    make_rig(folder, fmu_dir)
    (folder / "resources" / "washout.ssv").write_text(ssv({"T": 0.02, "tau_x": 1.0}))
    with pytest.raises(SystemFileError, match=r"washout.ssv line 5: component 'bench.io.washout' \(WashoutFilter.fmu\) "
                                              r"has no variable 'tau_x'; its parameters: T, integrator_order, max_internal_step"):
        pysim.load(folder)


def test_units_of_different_dimensions_are_refused(tmp_path: Path, fmu_dir: Path) -> None:
    folder = make_rig(tmp_path / "dims", fmu_dir)
    ssd_path = folder / "SystemStructure.ssd"
    ssd_path.write_text(ssd_path.read_text().replace(connector("q_u", "input", "deg"), connector("q_u", "input", "N.m")))
    with pytest.raises(SystemFileError, match=r"cannot convert 'rad' \(rad\) to 'N.m' \(kg.m\^2.s\^-2\): different dimensions"):
        pysim.load(folder)


def test_cli_checks_and_runs_an_ssp_with_set(rig: Path, tmp_path: Path) -> None:
    archive = zip_folder(rig, tmp_path / "rig.ssp")
    check = subprocess.run([sys.executable, "-m", "pysim", "check", str(archive), "--set", "the plant.b_u=0.004"],
                           capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert check.returncode == 0, check.stderr
    assert "FMU   bench.io.washout:" in check.stdout and "'b_u': 0.004" in check.stdout
    run = subprocess.run([sys.executable, "-m", "pysim", "run", str(archive), "--out", str(tmp_path / "out"),
                          "--step", "0.004", "--stop-time", "1", "--no-plots"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "completed: 250 steps" in run.stdout
    header = (tmp_path / "out" / "trace.csv").read_text().splitlines()[0]
    assert "the plant.q_u" in header and "bench.io.washout.dq_u" in header
    assert math.isclose(float((tmp_path / "out" / "trace.csv").read_text().splitlines()[-1].split(",")[0]), 1.0)


def test_typed_values_from_an_ssv_reach_an_fmu_with_every_fmi_type(tmp_path: Path, c_fmu_dir: Path) -> None:
    body = f"""  <ssd:System name="typed">
    <ssd:Elements>
      <ssd:Component name="typed io" source="resources/TypedIO.fmu">
        <ssd:Connectors>{connector("y", "output")}{connector("counter", "output", kind_type="Integer")}</ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding source="resources/typed.ssv"/></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
"""
    values = {"offset": 5, "increment": 2, "enabled": True, "mode": "quadratic", "k": 2.0}
    folder = write_folder(tmp_path / "typed", ssd(body), {"resources/TypedIO.fmu": c_fmu_dir / "TypedIO.fmu"},
                          {"resources/typed.ssv": ssv(values)})
    system = pysim.load(folder, step=0.1)
    spec = system.fmus["typed io"]
    assert spec.parameters == {"offset": 5, "enabled": True, "mode": "quadratic", "k": 2.0} and spec.start == {"increment": 2}
    assert [type(spec.parameters[k]) for k in ("offset", "enabled", "mode", "k")] == [int, bool, str, float]
    result = pysim.simulate(system)
    assert result.status == "completed", result.error
    assert np.array_equal(result.signal("typed io.counter"), 5 + 2 * np.arange(11))  # offset + increment per step
    y = result.signal("typed io.y")
    assert np.allclose(y[1:] / y[-1], (np.arange(1, 11) / 10) ** 2, rtol=1e-12, atol=0)  # k t^2: quadratic mode


def test_an_unknown_element_is_refused_listing_the_systems_elements(tmp_path: Path, fmu_dir: Path) -> None:
    folder = make_rig(tmp_path / "elem", fmu_dir,
                      extra_connection='\n      <ssd:Connection startElement="bench" startConnector="angle" '
                                       'endElement="servo" endConnector="q_meas"/>')
    with pytest.raises(SystemFileError, match=r"connection startElement 'bench' is not an element of system 'top'; "
                                              r"elements: bench.io, servo, the plant"):
        pysim.load(folder)


def test_an_ssp_without_a_stop_time_asks_for_one(tmp_path: Path, fmu_dir: Path) -> None:
    folder = make_rig(tmp_path / "nostop", fmu_dir)
    ssd_path = folder / "SystemStructure.ssd"
    ssd_path.write_text(ssd_path.read_text().replace(' stopTime="2.0"', ""))
    with pytest.raises(SystemFileError, match=r"gives no stopTime; give one with --stop-time T"):
        pysim.load(folder)
    assert pysim.load(folder, stop_time=0.5).n_ticks == 250


def test_an_identity_transformation_runs_exactly_as_the_plain_connection(tmp_path: Path, fmu_dir: Path) -> None:
    """The block that carries a transformation adds no tick of delay and changes no initialization:
    in the servo's loop (plant.q_a -> servo -> plant.tau), factor 1 and offset 0 give the plain run's bits."""
    text = (make_rig(tmp_path / "rig", fmu_dir) / "SystemStructure.ssd").read_text()
    identity, plain = make_rig(tmp_path / "identity", fmu_dir), make_rig(tmp_path / "plain", fmu_dir)
    (identity / "SystemStructure.ssd").write_text(text.replace('factor="2.0" offset="0.5"', 'factor="1.0" offset="0.0"'))
    (plain / "SystemStructure.ssd").write_text(text.replace('<ssc:LinearTransformation factor="2.0" offset="0.5"/>', ""))
    a, b = pysim.simulate(pysim.load(identity)), pysim.simulate(pysim.load(plain))
    assert "ssp:servo.q_meas.y" in a.columns and "ssp:servo.q_meas.y" not in b.columns
    for label in b.columns[1:]:
        assert np.array_equal(a.signal(label), b.signal(label)), label
    assert np.ptp(b.signal("servo.tau")) > 0.01


def test_the_run_folder_system_toml_of_an_ssp_run_reruns_it(rig: Path, tmp_path: Path) -> None:
    system = pysim.load(rig)
    (tmp_path / "system.toml").write_text(system.to_toml())
    again = pysim.load(tmp_path / "system.toml")
    assert sorted(again.components) == sorted(system.components)  # the writer puts small tables inline, first
    a, b = pysim.simulate(system), pysim.simulate(again)
    assert sorted(a.columns) == sorted(b.columns)
    for label in a.columns[1:]:
        assert np.array_equal(a.signal(label), b.signal(label)), label
    reloaded = pysim.load(system, overrides={"bench.io.washout.T": 0.05})  # a loaded system re-checked with overrides
    assert reloaded.fmus["bench.io.washout"].parameters == {"T": 0.05}
