"""Load-time validation of system descriptions, against the real built FMUs.

Why these tests: every check in pysim.cosim.system exists so that a mistake in a
scenario fails before anything runs, with a message that names the problem
and lists what is available.  Each test makes one mistake and checks both
that it is caught and that the message is useful.
"""

from __future__ import annotations

import copy
import re
import zipfile
from pathlib import Path

import pytest

import pysim
from pysim.cosim import toml_writer
from pysim.cosim.system import SystemFileError, build_system, load_system, parse_override


def base() -> dict:
    """A valid torque-mode VNHC loop with a supervisor, as a parsed-TOML dict."""
    conns = [("plant.q_u", "supervisor.q_u"), ("plant.p_u", "supervisor.p_u"), ("supervisor.I", "controller.I")]
    conns += [(f"plant.{v}", f"controller.{v}") for v in ("q_u", "q_a", "dq_u", "dq_a")]
    conns += [("controller.tau", "plant.tau")]
    return {
        "order": ["supervisor", "controller"],
        "simulation": {"step": 0.002, "stop_time": 1.0},
        "components": {
            "plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 0.1}},
            "supervisor": {"block": "pysim.acrobot.supervisor:OscillationSupervisor",
                           "parameters": {"q_des": 1.0, "delta": 0.1}, "model_from": "plant"},
            "controller": {"block": "pysim.acrobot.vnhc:VNHCController", "parameters": {"mode": "torque"},
                           "model_from": "plant"},
        },
        "connections": [{"from": a, "to": b} for a, b in conns],
        "analysis": {"processor": "pysim.acrobot.analysis:VNHCAnalysis",
                     "signals": {"q_u": "plant.q_u", "q_a": "plant.q_a", "p_u": "plant.p_u", "tau": "plant.tau"}},
    }


def problems(data: dict, **kwargs) -> str:
    with pytest.raises(SystemFileError) as info:
        build_system(data, Path("."), **kwargs)
    return str(info.value)


def set_connection(data: dict, index: int, **fields) -> dict:
    data["connections"][index].update(fields)
    return data


def test_valid_system_loads(fmu_dir: Path) -> None:
    system = build_system(base(), Path("."))
    assert system.n_ticks == 500
    assert system.order == ["supervisor", "controller"]
    assert system.blocks["controller"].outputs == ("tau", "p_u", "h")
    assert "controller.tau -> plant.tau" in system.wiring()
    assert system.analysis.plant == "plant"
    assert {"plant.q_u", "plant.tau", "controller.tau", "supervisor.I"} <= {ep.label for ep in system.recording}


def test_resolved_toml_reloads_to_the_same_system(fmu_dir: Path, tmp_path: Path) -> None:
    first = build_system(base(), Path("."), overrides={"plant.b_u": 0.001})
    path = tmp_path / "system.toml"
    path.write_text(first.to_toml())
    second = load_system(path)
    assert second.wiring() == first.wiring()
    assert second.fmus["plant"].parameters == {"b_u": 0.001}
    assert Path(second.fmus["plant"].path).is_absolute()


def test_toml_file_relative_fmu_path(fmu_dir: Path, tmp_path: Path) -> None:
    data = base()
    (tmp_path / "fmus").mkdir()
    (tmp_path / "fmus" / "Plant.fmu").write_bytes((fmu_dir / "Acrobot.fmu").read_bytes())
    data["components"]["plant"]["fmu"] = "fmus/Plant.fmu"
    (tmp_path / "s.toml").write_text(toml_writer.dumps(data))
    system = load_system(tmp_path / "s.toml")
    assert system.fmus["plant"].path == (tmp_path / "fmus" / "Plant.fmu").resolve()


def test_unknown_component_lists_components(fmu_dir: Path) -> None:
    msg = problems(set_connection(base(), 0, **{"from": "plnt.q_u"}))
    assert "no component 'plnt'" in msg
    assert "components: controller, plant, supervisor" in msg


def test_unknown_fmu_variable_lists_outputs(fmu_dir: Path) -> None:
    msg = problems(set_connection(base(), 0, **{"from": "plant.q_x"}))
    assert "has no variable 'q_x'" in msg
    for name in ("q_u", "q_a", "dq_u", "dq_a", "p_u", "p_a", "E"):
        assert re.search(rf"\b{name}\b", msg.split("outputs:")[1])


def test_unknown_block_port_lists_ports(fmu_dir: Path) -> None:
    msg = problems(set_connection(base(), 3, to="controller.qu"))
    assert "block 'controller' has no input 'qu'" in msg
    assert "I, dq_a, dq_u, q_a, q_u" in msg


def test_wrong_causality_from_an_input(fmu_dir: Path) -> None:
    msg = problems(set_connection(base(), 0, **{"from": "plant.tau"}))
    assert "cannot connect from 'plant.tau'" in msg and "causality 'input'" in msg


def test_wrong_causality_to_an_output(fmu_dir: Path) -> None:
    data = base()
    data["connections"].append({"from": "controller.h", "to": "plant.q_u"})
    msg = problems(data)
    assert "cannot connect to 'plant.q_u'" in msg and "causality 'output'" in msg and "inputs of 'plant': tau" in msg


def test_wrong_direction_on_a_block(fmu_dir: Path) -> None:
    data = base()
    data["connections"].append({"from": "controller.q_u", "to": "plant.tau"})
    msg = problems(data)
    assert "'q_u' is an input of block 'controller'" in msg


def test_unit_mismatch(fmu_dir: Path) -> None:
    msg = problems(set_connection(base(), 3, **{"from": "plant.dq_u"}))  # rad/s into q_u [rad]
    assert "unit mismatch" in msg and "'rad/s'" in msg and "expects 'rad'" in msg


def test_block_later_in_order_needs_delay(fmu_dir: Path) -> None:
    data = base()
    data["order"] = ["controller", "supervisor"]
    msg = problems(data)
    assert "block 'supervisor' is evaluated after 'controller'" in msg and "delay = 1" in msg
    set_connection(data, 2, delay=1)
    assert build_system(data, Path(".")).connections[2].delay == 1


def test_self_loop_needs_delay(fmu_dir: Path) -> None:
    data = base()
    data["connections"][2] = {"from": "controller.h", "to": "controller.I"}
    assert "at the same time as 'controller'" in problems(data)


def test_bad_delay_value(fmu_dir: Path) -> None:
    assert "delay must be 0 or 1" in problems(set_connection(base(), 0, delay=2))


def test_missing_role_variable_names_it_and_lists_parameters(fmu_dir: Path) -> None:
    data = base()
    data["components"]["filter"] = {"fmu": "${FMU_DIR}/WashoutFilter.fmu"}
    data["components"]["controller"]["model_from"] = "filter"
    msg = problems(data)
    assert "has no variable for required model parameter(s) ['m_u', 'm_a'" in msg
    assert "its parameters: T" in msg


def test_role_mapping_to_unknown_variable(fmu_dir: Path) -> None:
    data = base()
    data["components"]["plant"]["roles"] = {"m_u": "mass_u"}
    msg = problems(data)
    assert "role 'm_u' maps to 'mass_u'" in msg and "b_u" in msg


def test_point_mass_plant_gives_calculated_model_parameters(fmu_dir: Path) -> None:
    data = base()
    data["components"]["plant"]["fmu"] = "${FMU_DIR}/PointMassAcrobot.fmu"
    data["components"]["plant"]["parameters"] = {"m": 0.3, "l": 0.2}
    system = build_system(data, Path("."))
    assert system.blocks["controller"].outputs == ("tau", "p_u", "h")


def test_input_connected_twice(fmu_dir: Path) -> None:
    data = base()
    data["connections"].append({"from": "plant.q_a", "to": "controller.q_u"})
    msg = problems(data)
    assert "input controller.q_u is already driven by plant.q_u" in msg


def test_constant_and_connection_on_one_input(fmu_dir: Path) -> None:
    data = base()
    data["components"]["controller"]["inputs"] = {"I": 10.0}
    assert "input controller.I is already driven by constant 10.0" in problems(data)


def test_unconnected_block_input_is_an_error(fmu_dir: Path) -> None:
    data = base()
    del data["connections"][2]  # supervisor.I -> controller.I
    msg = problems(data)
    assert "block input controller.I is not connected" in msg and "[components.controller.inputs] I = ..." in msg


def test_unconnected_block_input_with_a_constant(fmu_dir: Path) -> None:
    data = base()
    del data["connections"][2]
    data["components"]["controller"]["inputs"] = {"I": 10.0}
    assert build_system(data, Path(".")).blocks["controller"].constants == {"I": 10.0}


def test_unconnected_fmu_input_is_fine(fmu_dir: Path) -> None:
    data = base()
    del data["connections"][-1]  # controller.tau -> plant.tau
    build_system(data, Path("."))


@pytest.mark.parametrize(
    ("step", "stop", "expected"),
    [(0.0, 1.0, "step must be a number > 0"), (-0.002, 1.0, "step must be a number > 0"),
     (0.002, 1.001, "not a whole number of steps"), (0.002, 0.0, "stop_time must be a number > 0"),
     ("fast", 1.0, "step must be a number > 0")],
)
def test_bad_step(fmu_dir: Path, step, stop, expected: str) -> None:
    data = base()
    data["simulation"] = {"step": step, "stop_time": stop}
    assert expected in problems(data)


def test_step_and_stop_time_overrides(fmu_dir: Path) -> None:
    system = build_system(base(), Path("."), step=0.001, stop_time=2.0)
    assert (system.step, system.stop_time, system.n_ticks) == (0.001, 2.0, 2000)
    assert "not a whole number of steps" in problems(base(), step=0.003)


def test_an_fmu_without_co_simulation_is_integrated_as_model_exchange(fmu_dir: Path, tmp_path: Path) -> None:
    """Once refused; now the engine integrates it (tests/test_model_exchange.py runs it)."""
    me_only = tmp_path / "AcrobotME.fmu"
    with zipfile.ZipFile(fmu_dir / "Acrobot.fmu") as zin, zipfile.ZipFile(me_only, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"<CoSimulation [^>]*/>", b"", data)
            zout.writestr(item, data)
    data = base()
    data["components"]["plant"]["fmu"] = str(me_only)
    assert build_system(data, Path(".")).components["plant"].kind.interface == "ModelExchange"


def test_missing_fmu_file_says_how_to_build(fmu_dir: Path) -> None:
    data = base()
    data["components"]["plant"]["fmu"] = "${FMU_DIR}/Nope.fmu"
    assert "FMU file not found" in (msg := problems(data)) and "python -m fmus build" in msg


def test_unknown_parameter_lists_parameters(fmu_dir: Path) -> None:
    data = base()
    data["components"]["plant"]["parameters"] = {"b_x": 0.1}
    msg = problems(data)
    assert "no parameter 'b_x'" in msg and "b_u" in msg and "m_u" in msg


def test_start_on_a_calculated_output(fmu_dir: Path) -> None:
    data = base()
    data["components"]["plant"]["start"] = {"p_u": 0.1}
    assert "'p_u' cannot take a start value" in problems(data)


def test_unknown_keys_and_misplaced_order(fmu_dir: Path) -> None:
    data = base()
    data["colour"] = "red"
    data["connections"][-1]["order"] = ["controller"]
    msg = problems(data)
    assert "unknown top-level keys ['colour']" in msg
    assert "must be written before the first [table]" in msg


def test_order_problems(fmu_dir: Path) -> None:
    data = base()
    data["order"] = ["controller", "plant", "ghost"]
    msg = problems(data)
    assert "'plant' is not a block" in msg and "no component 'ghost'" in msg and "does not list the blocks ['supervisor']" in msg


def test_block_import_errors(fmu_dir: Path) -> None:
    data = base()
    data["components"]["controller"]["block"] = "pysim.acrobot.vnhc:NoSuchController"
    assert "module 'pysim.acrobot.vnhc' has no 'NoSuchController'" in (msg := problems(data)) and "VNHCController" in msg
    data["components"]["controller"]["block"] = "pysim.nothere:X"
    assert "cannot import module 'pysim.nothere'" in problems(data)


def test_block_constructor_error_is_reported(fmu_dir: Path) -> None:
    data = base()
    data["components"]["controller"]["parameters"] = {"mode": "wobble"}
    assert "pysim.acrobot.vnhc:VNHCController(**parameters) failed: ValueError" in problems(data)


def test_overrides(fmu_dir: Path) -> None:
    data = base()
    del data["connections"][2]
    data["components"]["controller"]["inputs"] = {"I": 10.0}
    system = build_system(data, Path("."), overrides={
        "plant.b_u": 0.001, "plant.q_u": 0.3, "controller.I": 5, "controller.kp": 100.0, "supervisor.q_des": 1.2})
    assert system.fmus["plant"].parameters == {"b_u": 0.001}
    assert system.fmus["plant"].start == {"q_u": 0.3}
    assert system.blocks["controller"].constants == {"I": 5.0}
    assert system.blocks["controller"].parameters["kp"] == 100
    assert system.blocks["supervisor"].parameters["q_des"] == 1.2


def test_override_errors(fmu_dir: Path) -> None:
    assert "no component 'ghost'" in problems(base(), overrides={"ghost.x": 1})
    assert "must be named component.name" in problems(base(), overrides={"plant_b_u": 1})
    assert "no variable 'zzz'" in problems(base(), overrides={"plant.zzz": 1})
    with pytest.raises(SystemFileError, match="must look like component.name=value"):
        parse_override("plant_b_u=1")


def test_parse_override_values() -> None:
    assert parse_override("plant.b_u=1e-3") == ("plant.b_u", 0.001)
    assert parse_override("c.mode=setpoint") == ("c.mode", "setpoint")
    assert parse_override("c.on=true") == ("c.on", True)
    assert parse_override('c.name="x y"') == ("c.name", "x y")


def test_analysis_checks(fmu_dir: Path) -> None:
    data = base()
    data["analysis"]["signals"] = {"q_u": "plant.q_u", "p_u": "plant.pu", "speed": "plant.dq_u"}
    msg = problems(data)
    assert "[analysis] signals.p_u: 'plant.pu' does not exist; signals of 'plant':" in msg
    assert "[analysis] signals misses ['q_a']" in msg
    assert "unknown ['speed']; pysim.acrobot.analysis:VNHCAnalysis reads: p_u, q_a, q_u, tau" in msg
    data = base()
    del data["analysis"]["processor"]
    assert "[analysis] needs processor = " in problems(data)
    data = base()
    data["analysis"]["target"] = 3
    assert "parameter 'target' must be a string or none, got 3" in problems(data)


def test_recording_unknown_signal(fmu_dir: Path) -> None:
    data = base()
    data["recording"] = {"signals": ["plant.q_u", "controller.nope"]}
    assert "[recording]: 'controller.nope' does not exist; signals of 'controller': I, dq_a" in problems(data)


def test_problems_are_collected_not_just_the_first(fmu_dir: Path) -> None:
    data = copy.deepcopy(base())
    set_connection(data, 0, **{"from": "plant.q_x"})
    set_connection(data, 3, **{"from": "plant.dq_u"})
    with pytest.raises(SystemFileError) as info:
        build_system(data, Path("."))
    assert len(info.value.problems) == 2


def test_a_start_set_by_hand_and_by_initial_is_refused_naming_both(fmu_dir: Path) -> None:
    """--set plant.q_u=0.3 beside Fig. 5's [initial] was overwritten by the provider without a word:
    the run started from q_u = pi/32. Now the load names both and the fix; initial.q_u moves the
    start as the user meant (on the manifold: q_a, dq_u, dq_a follow)."""
    data = base()
    data["initial"] = {"provider": "pysim.acrobot.manifold:ManifoldStart", "q_u": 0.098, "p_u": 0.0, "I": 10.0}
    msg = problems(data)  # base() gives plant start = { q_u = 0.1 } in the file
    assert "ManifoldStart sets the start of 'q_u' of 'plant', which components.plant.start.q_u also sets" in msg
    del data["components"]["plant"]["start"]
    msg = problems(data, overrides={"plant.q_u": 0.3, "plant.dq_a": 1.0})
    assert "'q_u', 'dq_a' of 'plant', which the override plant.q_u (--set plant.q_u=...) and the override plant.dq_a" in msg
    assert "e.g. --set initial.q_u=0.3" in msg and "remove the [initial] table" in msg
    moved = build_system(data, Path("."), overrides={"initial.q_u": 0.3}).fmus["plant"].start
    assert moved["q_u"] == 0.3 and moved["dq_u"] != build_system(data, Path(".")).fmus["plant"].start["dq_u"]
    assert build_system(data, Path("."), overrides={"plant.b_u": 1e-3}).fmus["plant"].parameters == {"b_u": 1e-3}


@pytest.mark.parametrize("table, message", [
    ({"fmu": "${FMU_DIR}/Acrobot.fmu", "inputs": {"tau": 0.0}},
     "component 'c': unknown keys ['inputs']; allowed for an FMU: event_mode, feedthrough, fmu, interface, method, "
     "parameters, roles, rtol, start, starts (constant inputs of an FMU are 'start' values)"),
    ({"block": "pysim.cosim.blocks:StepBlock", "bogus": 1},
     "component 'c': unknown keys ['bogus']; allowed for a block: block, inputs, model_from, parameters"),
    ({"component": "tests.python_washout:PythonWashout", "x": 1},
     "component 'c': unknown keys ['x']; allowed for a Python component: component, interface, parameters, roles, start"),
], ids=["fmu", "block", "python-component"])
def test_an_unknown_key_names_what_the_kind_takes(fmu_dir, table, message):
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load({"simulation": {"step": 0.002, "stop_time": 0.01}, "components": {"c": table}})
    assert message in str(info.value)
