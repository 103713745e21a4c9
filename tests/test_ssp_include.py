"""A TOML system around an SSP (``[include] ssp = ...``): the controller in TOML, the plant part
delivered as a hand-written SSP.  Fig. 5 and the bench chain built that way give today's TOML
results bit for bit (same master, same FMUs, same values: any difference is the SSP path's)."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import pysim
from pysim.cosim import toml_writer
from pysim.cosim.errors import SystemFileError
from tests.ssp_files import connector, inline_parameters, ssd, write_folder, zip_folder

ROOT = Path(__file__).resolve().parent.parent

PLANT_CONNECTORS = "".join(connector(n, "output") for n in ("q_u", "q_a", "dq_u", "dq_a", "p_u", "E")) + connector("tau", "input")
FIG5_SSD = ssd(f"""  <ssd:System name="acrobot plant">
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/Acrobot.fmu">
        <ssd:Connectors>{PLANT_CONNECTORS}</ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="30"/>
""")
BENCH_SSD = ssd(f"""  <ssd:System name="bench plant">
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/Acrobot.fmu">
        <ssd:Connectors>{PLANT_CONNECTORS}</ssd:Connectors>
        {inline_parameters({"integrator_order": 6.0, "max_internal_step": 0.002}, "integrator")}
      </ssd:Component>
      <ssd:Component name="servo" source="resources/ServoPID.fmu">
        <ssd:Connectors>{connector("q_ref", "input")}{connector("q_meas", "input")}{connector("tau", "output")}</ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="washout" source="resources/WashoutFilter.fmu">
        <ssd:Connectors>{connector("q_u", "input")}{connector("q_a", "input")}
          {connector("dq_u", "output")}{connector("dq_a", "output")}</ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="plant" startConnector="q_u" endElement="washout" endConnector="q_u"/>
      <ssd:Connection startElement="plant" startConnector="q_a" endElement="washout" endConnector="q_a"/>
      <ssd:Connection startElement="plant" startConnector="q_a" endElement="servo" endConnector="q_meas"/>
      <ssd:Connection startElement="servo" startConnector="tau" endElement="plant" endConnector="tau"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="30"/>
""")


def around(scenario: str, ssp: str, plant_parts: tuple[str, ...]) -> str:
    """The scenario's TOML with its plant part's tables and inner connections replaced by [include]."""
    data = tomllib.loads((ROOT / "scenarios" / scenario).read_text())
    data["include"] = {"ssp": ssp}
    data["components"] = {k: v for k, v in data["components"].items() if k not in plant_parts}
    data["connections"] = [c for c in data["connections"]
                           if not (c["from"].split(".")[0] in plant_parts and c["to"].split(".")[0] in plant_parts)]
    return toml_writer.dumps(data)


@pytest.mark.parametrize("scenario, ssd_text, parts", [
    ("fig5_injection.toml", FIG5_SSD, ("plant",)),
    ("bench_servo.toml", BENCH_SSD, ("plant", "servo", "washout")),
])
def test_the_controller_around_an_ssp_plant_gives_todays_toml_results(tmp_path: Path, fmu_dir: Path, scenario: str,
                                                                     ssd_text: str, parts: tuple[str, ...]) -> None:
    fmus = {"resources/Acrobot.fmu": fmu_dir / "Acrobot.fmu", "resources/ServoPID.fmu": fmu_dir / "ServoPID.fmu",
            "resources/WashoutFilter.fmu": fmu_dir / "WashoutFilter.fmu"}
    folder = write_folder(tmp_path / "plant", ssd_text, fmus)
    zip_folder(folder, tmp_path / "plant.ssp")  # the TOML includes the archive
    toml = tmp_path / "around.toml"
    toml.write_text(around(scenario, "plant.ssp", parts))
    ours, today = pysim.load(toml), pysim.load(ROOT / "scenarios" / scenario)
    assert set(ours.components) == set(today.components)
    a, b = pysim.simulate(ours), pysim.simulate(today)
    assert a.status == b.status == "completed"
    assert sorted(a.columns) == sorted(b.columns)
    for label in b.columns:
        assert np.array_equal(a.signal(label) if label != "time" else a.time,
                              b.signal(label) if label != "time" else b.time), label
    assert a.summary == b.summary
    assert np.ptp(a.signal("plant.q_u")) > 0.5  # the swing grows: the equality is not one of resting plants


def test_the_toml_adds_to_an_ssp_component_but_does_not_redeclare_it(tmp_path: Path, fmu_dir: Path) -> None:
    write_folder(tmp_path / "plant", FIG5_SSD, {"resources/Acrobot.fmu": fmu_dir / "Acrobot.fmu"})
    base = '[include]\nssp = "plant"\n\n[simulation]\nstop_time = 0.1\n\n'
    (tmp_path / "add.toml").write_text(base + '[components.plant]\nparameters = { b_u = 0.002 }\nroles = { theta = "q_u" }\n'
                                       'start = { theta = 0.5 }\n')
    system = pysim.load(tmp_path / "add.toml")
    assert system.fmus["plant"].parameters == {"b_u": 0.002} and system.fmus["plant"].start == {"q_u": 0.5}
    assert system.stop_time == 0.1  # the TOML's [simulation] wins over the DefaultExperiment's 30 s
    (tmp_path / "redeclare.toml").write_text(base + '[components.plant]\nfmu = "other.fmu"\n')
    with pytest.raises(SystemFileError, match=r"'plant' is a component of plant; add to its table .* \(swap its FMU with "
                                              r"--fmu plant=path.fmu\)"):
        pysim.load(tmp_path / "redeclare.toml")
    (tmp_path / "bad.toml").write_text('[include]\nssp = "missing.ssp"\n')
    with pytest.raises(SystemFileError, match=r"\[include\] ssp: .*missing.ssp not found"):
        pysim.load(tmp_path / "bad.toml")


def test_the_worked_example_of_the_docs_runs_as_it_says(tmp_path: Path, fmu_dir: Path) -> None:
    """docs/system-format.md#blocks-around-an-ssp: the SSP exported from bench_servo, the TOML as printed there."""
    import re
    import subprocess
    import sys

    text = (ROOT / "docs" / "system-format.md").read_text()
    section = text[text.index("## Blocks around an SSP"):text.index("## Swapping the plant")]
    toml = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    proc = subprocess.run([sys.executable, "-m", "pysim", "export-ssp", "scenarios/bench_servo.toml",
                           str(tmp_path / "bench_plant.ssp")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("warning: left out") == 7  # the controller, its five connections, [analysis]
    (tmp_path / "bench_vnhc.toml").write_text(toml)
    a = pysim.simulate(pysim.load(tmp_path / "bench_vnhc.toml"))
    b = pysim.simulate(pysim.load(ROOT / "scenarios" / "bench_servo.toml"))
    assert a.status == b.status == "completed"
    assert sorted(a.columns) == sorted(b.columns)
    assert all(np.array_equal(a.data[:, a.columns.index(c)], b.data[:, b.columns.index(c)]) for c in b.columns)
    assert a.summary == b.summary


def test_a_provider_replaces_the_ssps_starts_but_not_a_start_set_by_hand(tmp_path: Path, fmu_dir: Path) -> None:
    """The SSP's start values are the plant's defaults, as an FMU's own: [initial] replaces them.
    The same start given in the TOML's table, or by --set, is refused naming both."""
    proc = subprocess.run([sys.executable, "-m", "pysim", "export-ssp", "scenarios/bench_servo.toml",
                           str(tmp_path / "bench_plant.ssp")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = tomllib.loads(around("bench_servo.toml", "bench_plant.ssp", ("plant", "servo", "washout")))
    (tmp_path / "ok.toml").write_text(toml_writer.dumps(data))
    system = pysim.load(tmp_path / "ok.toml")
    assert system.components["plant"].start["q_u"] == data["initial"]["q_u"]
    data["components"]["plant"] = {"start": {"q_u": 0.2}}
    (tmp_path / "twice.toml").write_text(toml_writer.dumps(data))
    with pytest.raises(pysim.SystemFileError, match=r"components\.plant\.start\.q_u also sets"):
        pysim.load(tmp_path / "twice.toml")
    with pytest.raises(pysim.SystemFileError, match=r"the override plant\.q_u"):
        pysim.load(tmp_path / "ok.toml", {"plant.q_u": 0.2})
