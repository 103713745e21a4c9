"""SSP export: ``pysim export-ssp`` writes a schema-valid SSP 1.0 of a system's FMU part, which
runs again bit for bit; what an SSP cannot hold (Python blocks, their connections) is listed,
and refused with --strict.  The oracle of validity is fmpy's schema check (read_ssd validate=True)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd

import pysim
from pysim.cosim.ssp.writer import PARAMETER_SET, export_ssp

ROOT = Path(__file__).resolve().parent.parent

CHAIN = """
[simulation]
step = 0.002
stop_time = 4.0

[initial]
provider = "pysim.acrobot.manifold:ManifoldStart"
component = "plant"
q_u = 0.3
p_u = 0.1
I = 10.0

[components.plant]
fmu = "${FMU_DIR}/Acrobot.fmu"
parameters = { b_u = 0.001, c_a = 0.002 }

[components."hip servo"]
fmu = "${FMU_DIR}/fmi3/ServoPID.fmu"
parameters = { k_p = 4.0 }
start = { q_ref = 0.2 }

[components.washout]
fmu = "${FMU_DIR}/WashoutFilter.fmu"
interface = "ModelExchange"
rtol = 1e-10

[[connections]]
from = "plant.q_u"
to = "washout.q_u"
[[connections]]
from = "plant.q_a"
to = "washout.q_a"
[[connections]]
from = "plant.q_a"
to = "hip servo.q_meas"
[[connections]]
from = "hip servo.tau"
to = "plant.tau"
"""


@pytest.fixture()
def chain_toml(tmp_path: Path, fmu_dir: Path) -> Path:
    path = tmp_path / "chain.toml"
    path.write_text(CHAIN)
    return path


def test_an_fmu_only_system_exports_valid_and_runs_again_bit_for_bit(chain_toml: Path, tmp_path: Path) -> None:
    system = pysim.load(chain_toml)
    out = tmp_path / "chain.ssp"
    assert export_ssp(system, out) == []
    ssd = read_ssd(str(out), validate=True)  # raises on a schema violation
    assert [e.name for e in ssd.system.elements] == ["plant", "hip servo", "washout"]
    assert len(ssd.system.connections) == 4
    with zipfile.ZipFile(out) as zf:
        names = set(zf.namelist())
        assert {"resources/Acrobot.fmu", "resources/ServoPID.fmu", "resources/WashoutFilter.fmu"} <= names
        plant_ssv = zf.read("resources/plant.ssv").decode()
    assert f'name="{PARAMETER_SET}"' in plant_ssv and 'name="b_u"' in plant_ssv and 'name="dq_u"' in plant_ssv

    again = pysim.load(out)
    assert again.step == system.step and again.stop_time == system.stop_time
    assert again.fmus["washout"].kind.interface == "ModelExchange"
    for name, spec in system.fmus.items():  # every parameter goes out, the FMU's default where the system set none
        defaults = {v.name: v.start for v in spec.variables.values() if v.is_parameter}
        assert again.fmus[name].initial_values == {**defaults, **spec.initial_values}, name
    assert again.fmus["plant"].parameters["m_u"] == 0.2112 and again.fmus["plant"].parameters["b_u"] == 0.001
    a, b = pysim.simulate(system), pysim.simulate(again)
    assert a.status == b.status == "completed"
    assert a.columns == b.columns
    assert np.array_equal(a.data, b.data)
    assert np.ptp(a.signal("plant.q_u")) > 0.1 and np.ptp(a.signal("washout.dq_u")) > 0.1


def test_python_blocks_are_listed_and_left_out_or_refused_with_strict(tmp_path: Path, fmu_dir: Path) -> None:
    out = tmp_path / "bench.ssp"
    cmd = [sys.executable, "-m", "pysim", "export-ssp", "scenarios/bench_servo.toml", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "warning: left out of bench.ssp: block 'controller' (pysim.acrobot.vnhc:VNHCController)" in proc.stderr
    assert "connection controller.q_a_ref -> servo.q_ref" in proc.stderr
    assert "connection washout.dq_u -> controller.dq_u" in proc.stderr
    assert "wrote" in proc.stdout and "3 FMU(s), 4 connection(s); 7 part(s) left out" in proc.stdout
    ssd = read_ssd(str(out), validate=True)
    assert sorted(e.name for e in ssd.system.elements) == ["plant", "servo", "washout"]

    strict_out = tmp_path / "strict.ssp"
    proc = subprocess.run(cmd[:-1] + [str(strict_out), "--strict"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert "cannot go into an SSP (--strict)" in proc.stderr and "block 'controller'" in proc.stderr
    assert not strict_out.exists()


@pytest.mark.slow  # 3.4 s on the shared machine: two CLI processes
def test_cli_runs_the_export_with_the_step_it_carries(chain_toml: Path, tmp_path: Path) -> None:
    out = tmp_path / "chain.ssp"
    proc = subprocess.run([sys.executable, "-m", "pysim", "export-ssp", str(chain_toml), str(out), "--set", "plant.b_u=0.003",
                           "--step", "0.004"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    system = pysim.load(out)
    assert system.step == 0.004 and system.n_ticks == 1000 and system.fmus["plant"].parameters["b_u"] == 0.003
    run = subprocess.run([sys.executable, "-m", "pysim", "run", str(out), "--out", str(tmp_path / "run"), "--no-plots"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "completed: 1000 steps" in run.stdout


def test_integer_boolean_and_string_values_and_connections_round_trip(tmp_path: Path, c_fmu_dir: Path) -> None:
    fmu = str(c_fmu_dir / "TypedIO.fmu")
    data = {"simulation": {"step": 0.1, "stop_time": 1.0},
            "components": {"a": {"fmu": fmu, "parameters": {"offset": 3, "enabled": True, "mode": "quadratic"},
                                 "start": {"increment": 2}},
                           "b": {"fmu": fmu, "parameters": {"enabled": False, "k": 0.5}, "start": {"u": 0.25}}},
            "connections": [{"from": "a.counter", "to": "b.increment"}, {"from": "a.above", "to": "b.invert"}]}
    system = pysim.load(data)
    out = tmp_path / "typed.ssp"
    assert export_ssp(system, out) == []
    read_ssd(str(out), validate=True)
    with zipfile.ZipFile(out) as zf:
        a_ssv = zf.read("resources/a.ssv").decode()
    assert '<ssv:Integer value="3"/>' in a_ssv and '<ssv:Boolean value="true"/>' in a_ssv
    assert '<ssv:String value="quadratic"/>' in a_ssv
    again = pysim.load(out)
    assert again.fmus["a"].parameters == {"k": 1.0, "threshold": 1.0, "offset": 3, "enabled": True, "mode": "quadratic"}
    r1, r2 = pysim.simulate(system), pysim.simulate(again)
    assert r1.status == r2.status == "completed"
    assert r1.columns == r2.columns and np.array_equal(r1.data, r2.data)
    assert np.array_equal(r2.signal("b.increment"), r2.signal("a.counter"))


def test_an_ssp_read_in_goes_back_with_its_linear_transformations(tmp_path: Path, fmu_dir: Path) -> None:
    from tests.test_ssp_import import make_rig

    system = pysim.load(make_rig(tmp_path / "rig", fmu_dir))
    out = tmp_path / "again.ssp"
    missing = export_ssp(system, out)
    # the rad -> deg conversion has lost its units on the way in: it stays a block, listed
    assert missing == ["block 'ssp:bench.io.washout.q_u' (pysim.cosim.ssp.units:ConnectionTransform)",
                       "connection the plant.q_u -> ssp:bench.io.washout.q_u.u",
                       "connection ssp:bench.io.washout.q_u.y -> bench.io.washout.q_u"]
    read_ssd(str(out), validate=True)
    with zipfile.ZipFile(out) as zf:
        text = zf.read("SystemStructure.ssd").decode()
    assert ('<ssd:Connection startElement="the plant" startConnector="q_a" endElement="servo" endConnector="q_meas">\n'
            '        <ssc:LinearTransformation factor="2.0" offset="0.5"/>') in text
    again = pysim.load(out)
    assert again.blocks["ssp:servo.q_meas"].parameters == system.blocks["ssp:servo.q_meas"].parameters
    assert again.fmus["the plant"].parameters["b_u"] == 0.002 and again.fmus["the plant"].start == {"q_u": 0.3}
