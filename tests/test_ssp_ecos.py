"""Ecos (``ecospy``, a C++ co-simulation engine) reads the SSP this project exports and steps it
as this master does, at every step.

The FMU-only chain of benchmarks/bench_ecos.py: Acrobot, ServoPID holding the hip at a fixed
setpoint, WashoutFilter on both angles.  Ecos steps every FMU, then passes each connection's
value as its source reads right after its step: a direct-feedthrough output (the servo's
proportional term) reaches its target computed from the previous tick's input.  This master reads
such an output again after its inputs are set (pysim.cosim.feedthrough), so the servo's torque
reaches the plant one tick fresher, and the closed loop's states differ from Ecos's by design
(test below: by more than 1e-4).  Declared as Ecos couples it (``feedthrough = { tau = [] }`` on
the servo: its torque passed as read after the step), the two agree to 1e-12 at every step, on the
states and on the washout's feedthrough outputs, which both engines read after their inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pysim
from pysim.cosim.ssp.writer import PARAMETER_SET, export_ssp

ecospy = pytest.importorskip("ecospy")

STEP, STOP = 0.002, 6.0
STATES = ("plant.q_u", "plant.q_a", "plant.dq_u", "plant.dq_a")
FEEDTHROUGH = ("washout.dq_u", "washout.dq_a", "servo.tau")
CHAIN = {
    "simulation": {"step": STEP, "stop_time": STOP},
    "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 0.3}, "parameters": {"b_u": 0.001}},
                   "servo": {"fmu": "${FMU_DIR}/ServoPID.fmu", "start": {"q_ref": 0.2}},
                   "washout": {"fmu": "${FMU_DIR}/WashoutFilter.fmu"}},
    "connections": [{"from": "plant.q_u", "to": "washout.q_u"}, {"from": "plant.q_a", "to": "washout.q_a"},
                    {"from": "plant.q_a", "to": "servo.q_meas"}, {"from": "servo.tau", "to": "plant.tau"}],
}


ECOS_COUPLING = {"feedthrough": {"tau": []}}  # the servo's torque passed as read right after its step


def coupled_as_ecos(ssp: Path) -> pysim.System:
    """The SSP with the servo's torque declared as Ecos passes it (a TOML around the SSP)."""
    return pysim.load({"include": {"ssp": str(ssp)}, "components": {"servo": dict(ECOS_COUPLING)}})


def ecos_trace(ssp: Path, names: tuple[str, ...]) -> np.ndarray:
    """Ecos's values of ``names`` at t_0 .. t_N, read after every step."""
    from ecospy import EcosSimulation

    ids = [n.replace(".", "::") for n in names]
    rows = []
    with EcosSimulation(step_size=STEP, ssp_path=str(ssp)) as sim:
        sim.init(parameter_set=PARAMETER_SET)
        rows.append([sim.get_real(i) for i in ids])
        for _ in range(round(STOP / STEP)):
            sim.step()
            rows.append([sim.get_real(i) for i in ids])
    return np.array(rows)


@pytest.fixture(scope="module")
def runs(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    system = pysim.load(CHAIN)
    ssp = tmp_path_factory.mktemp("ecos") / "chain.ssp"
    assert export_ssp(system, ssp) == []
    from_toml, from_ssp = pysim.simulate(system), pysim.simulate(pysim.load(ssp))
    as_ecos = pysim.simulate(pysim.load({**CHAIN, "components": {**CHAIN["components"],
                                                               "servo": {**CHAIN["components"]["servo"], **ECOS_COUPLING}}}))
    ssp_as_ecos = pysim.simulate(coupled_as_ecos(ssp))
    assert from_toml.status == from_ssp.status == as_ecos.status == ssp_as_ecos.status == "completed"
    return {"ssp": ssp, "toml": from_toml, "from_ssp": from_ssp, "toml_as_ecos": as_ecos, "ssp_as_ecos": ssp_as_ecos,
            "ecos": ecos_trace(ssp, STATES + FEEDTHROUGH)}


@pytest.mark.parametrize("ours", ["toml_as_ecos", "ssp_as_ecos"])
def test_ecos_reads_the_exported_ssp_and_steps_to_the_same_states(runs: dict, ours: str) -> None:
    result, ecos = runs[ours], runs["ecos"]
    assert ecos.shape == (result.rows, len(STATES) + len(FEEDTHROUGH))
    for j, name in enumerate(STATES):
        mine = result.signal(name)
        assert np.ptp(mine) > 0.05, name  # a moving signal, not a resting one
        assert np.max(np.abs(mine - ecos[:, j])) < 1e-12, (name, np.max(np.abs(mine - ecos[:, j])))


@pytest.mark.parametrize("ours", ["toml_as_ecos", "ssp_as_ecos"])
def test_ecos_and_this_master_agree_on_the_feedthrough_outputs(runs: dict, ours: str) -> None:
    """The washout's outputs depend on its inputs of the same tick, in both engines."""
    result, ecos = runs[ours], runs["ecos"]
    for j, name in enumerate(FEEDTHROUGH[:2], start=len(STATES)):
        mine = result.signal(name)
        assert np.ptp(mine) > 0.05, name
        assert np.max(np.abs(mine - ecos[:, j])) < 1e-12, (name, np.max(np.abs(mine - ecos[:, j])))


def test_the_servo_torque_reaches_the_plant_a_tick_fresher_than_in_ecos(runs: dict) -> None:
    """By default the servo's torque is read after its q_meas is set: the states leave Ecos's."""
    result, ecos = runs["toml"], runs["ecos"]
    assert np.array_equal(result.signal("plant.q_u"), runs["from_ssp"].signal("plant.q_u"))
    gap = max(np.max(np.abs(result.signal(n) - ecos[:, j])) for j, n in enumerate(STATES))
    assert gap > 1e-4, gap
    tau = result.signal("servo.tau")  # what the plant received: the servo's own law at this tick's hip angle
    assert np.max(np.abs(tau - runs["toml_as_ecos"].signal("servo.tau"))) > 1e-6


HANDMADE_BODY = """  <ssd:System name="servo loop">
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/Acrobot.fmu">
        <ssd:Connectors>{plant}</ssd:Connectors>
        {plant_parameters}
      </ssd:Component>
      <ssd:Component name="servo" source="resources/ServoPID.fmu">
        <ssd:Connectors>{servo}</ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding source="resources/servo.ssv"/></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="plant" startConnector="q_a" endElement="servo" endConnector="q_meas">
        <ssc:LinearTransformation factor="0.5" offset="0.1"/>
      </ssd:Connection>
      <ssd:Connection startElement="servo" startConnector="tau" endElement="plant" endConnector="tau"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="6"/>
"""


def test_ecos_and_this_master_read_a_handwritten_ssp_with_a_linear_transformation_alike(
        tmp_path: Path, fmu_dir: Path) -> None:
    """An independent reader of the same hand-written file: Ecos applies ``value*factor + offset``
    and the named parameter set; the states agree at every step."""
    from tests.ssp_files import connector, inline_parameters, ssd, ssv, write_folder, zip_folder

    plant = "".join(connector(n, "output") for n in ("q_u", "q_a", "dq_u", "dq_a")) + connector("tau", "input")
    servo = connector("q_ref", "input") + connector("q_meas", "input") + connector("tau", "output")
    folder = write_folder(tmp_path / "loop", ssd(HANDMADE_BODY.format(
        plant=plant, servo=servo, plant_parameters=inline_parameters({"q_u": 0.4, "b_u": 0.002}, "initialValues"))),
                          {"resources/Acrobot.fmu": fmu_dir / "Acrobot.fmu", "resources/ServoPID.fmu": fmu_dir / "ServoPID.fmu"},
                          {"resources/servo.ssv": ssv({"q_ref": 0.3, "k_p": 4.0}, name=PARAMETER_SET)})
    archive = zip_folder(folder, tmp_path / "loop.ssp")
    ours = pysim.simulate(coupled_as_ecos(archive))
    assert ours.status == "completed", ours.error
    ecos = ecos_trace(archive, STATES)
    assert ecos.shape == (ours.rows, len(STATES))
    for j, name in enumerate(STATES):
        assert np.ptp(ours.signal(name)) > 0.05, name
        diff = np.max(np.abs(ours.signal(name) - ecos[:, j]))
        assert diff < 1e-12, (name, diff)
