"""The fixed-step master against the real built FMUs.

Why these tests: they pin down the contract's master semantics (exact tick
time, delay and Jacobi rules, initialization), that the loop is numerically
identical to fmpy's reference loop, and that a failing FMU or Ctrl-C leaves a
readable partial trace and an explicit error on disk.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import pysim
from pysim.cli import app
from pysim.cosim import toml_writer
from pysim.cosim.errors import BlockError, ComponentError
from pysim.cosim.master import Master
from pysim.cosim.system import build_system

H = 0.002


# Test blocks, referenced from system dicts as "test_master:<Class>" (pytest puts tests/ on sys.path).
class Echo:
    """y = u: makes what a block received visible in the trace."""

    inputs = ("u",)
    outputs = ("y",)
    units: dict[str, str] = {}

    def reset(self, t0: float, u: np.ndarray) -> None:
        self.reset_u = float(u[0])

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        y[0] = u[0]


class Raiser:
    """Raises ``error`` (by name) once t >= t_fail; logs one event per call before that."""

    inputs = ()
    outputs = ("y",)
    units: dict[str, str] = {}

    def __init__(self, t_fail: float, error: str = "ValueError") -> None:
        self.t_fail, self.error = t_fail, error
        self._events: list[dict] = []

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        if t >= self.t_fail:
            raise {"ValueError": ValueError, "KeyboardInterrupt": KeyboardInterrupt}[self.error]("boom")
        if len(self._events) < 3:
            self._events.append({"t": t, "mode": "ok"})
        y[0] = 0.0

    def events(self) -> list[dict]:
        return list(self._events)


def plant_only(stop: float = 30.0, **start: float) -> dict:
    return {"simulation": {"step": H, "stop_time": stop},
            "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": start or {"q_u": 1.0}}}}


def nan_at_one_second() -> dict:
    data = plant_only(3.0, q_u=0.5)
    data["components"]["fault"] = {"block": "pysim.cosim.blocks:StepBlock",
                                   "parameters": {"t_step": 1.0, "final": math.nan, "unit": "N.m"}}
    data["connections"] = [{"from": "fault.y", "to": "plant.tau"}]
    return data


def run(data: dict, out: Path | None = None, **kwargs):
    return pysim.simulate(pysim.load(data, **kwargs), out)


def test_tick_exact_time(fmu_dir: Path) -> None:
    result = run(plant_only(30.0))
    assert result.status == "completed"
    assert result.ticks == 15000 and result.rows == 15001
    assert result.time[-1] == 30.0
    assert np.array_equal(result.time, np.arange(15001) * H)


def test_equivalent_to_fmpy_simulate_fmu_free_swing(fmu_dir: Path) -> None:
    from fmpy import simulate_fmu

    start = {"q_u": 1.0, "q_a": 0.3, "dq_u": -0.5}
    params = {"b_u": 0.001, "c_a": 0.002}
    data = plant_only(30.0, **start)
    data["components"]["plant"]["parameters"] = params
    ours = run(data)
    ref = simulate_fmu(str(fmu_dir / "Acrobot.fmu"), step_size=H, stop_time=30.0, output_interval=H,
                       start_values={**start, **params}, output=["q_u", "q_a", "dq_u", "dq_a", "p_u", "p_a", "E"])
    assert len(ref) == ours.rows
    assert np.max(np.abs(ref["time"] - ours.time)) == 0.0
    for name in ("q_u", "q_a", "dq_u", "dq_a", "p_u", "p_a", "E"):
        assert np.max(np.abs(ref[name] - ours.signal(f"plant.{name}"))) <= 1e-12, name


def test_outputs_on_disk_match_memory(fmu_dir: Path, tmp_path: Path) -> None:
    result = run(plant_only(2.0), tmp_path)
    trace = pd.read_csv(tmp_path / "trace.csv")
    assert list(trace.columns) == result.columns
    assert np.array_equal(trace.to_numpy(), result.data)  # repr round-trips exactly
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "completed" and info["ticks_done"] == 1000 and info["t_last_recorded"] == 2.0
    assert set(info["versions"]) == {"python", "fmpy", "numpy", "scipy"}
    assert info["model_parameters"]["plant"]["m_u"] == pytest.approx(0.2112)
    assert "[components.plant]" in (tmp_path / "system.toml").read_text()


def test_fmu_failure_mid_run_leaves_partial_trace(fmu_dir: Path, tmp_path: Path) -> None:
    result = run(nan_at_one_second(), tmp_path)
    assert result.status == "failed"
    assert isinstance(result.exception, ComponentError)
    assert result.exception.component == "plant" and result.exception.time == pytest.approx(1.0)
    assert "component 'plant'" in result.error and "t=1 s" in result.error
    assert result.exception.log, "the FMU's log messages must be attached"
    trace = pd.read_csv(tmp_path / "trace.csv")
    assert trace["time"].iloc[-1] == pytest.approx(1.0)
    assert len(trace) == 501
    assert np.isfinite(trace["plant.q_u"]).all()
    assert trace["plant.tau"].iloc[:-1].eq(0.0).all() and math.isnan(trace["plant.tau"].iloc[-1])
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "failed" and info["failed_component"]["component"] == "plant"
    assert info["failed_component"]["time"] == pytest.approx(1.0)
    with pytest.raises(ComponentError):
        result.raise_for_status()


def test_trace_is_flushed_during_the_run(fmu_dir: Path, tmp_path: Path) -> None:
    """A crash that kills the process mid-run still leaves whole seconds on disk."""
    data = plant_only(5.0)
    data["components"]["probe"] = {"block": "test_master:Raiser", "parameters": {"t_fail": 3.5}}
    seen: list[int] = []

    def progress(k: int, n: int) -> None:
        seen.append(len((tmp_path / "trace.csv").read_text().splitlines()) - 1)

    result = pysim.simulate(pysim.load(data), tmp_path, progress=progress, progress_every=250)
    assert result.status == "failed" and result.rows == 1750
    assert seen == [0, 501, 501, 1001, 1001, 1501]  # whole seconds on disk while running (flush every 1 s)
    assert len(pd.read_csv(tmp_path / "trace.csv")) == 1750  # and everything after the failure


def test_block_failure_names_block_and_time(fmu_dir: Path, tmp_path: Path) -> None:
    data = plant_only(2.0)
    data["components"]["probe"] = {"block": "test_master:Raiser", "parameters": {"t_fail": 0.5}}
    result = run(data, tmp_path)
    assert result.status == "failed" and isinstance(result.exception, BlockError)
    assert "block 'probe' raised at t=0.5 s: ValueError: boom" in result.error
    assert result.rows == 250 and result.time[-1] == pytest.approx(0.498)
    assert [e["block"] for e in result.events] == ["probe"] * 3
    assert json.loads((tmp_path / "run.json").read_text())["failed_component"]["component"] == "probe"


def test_keyboard_interrupt_writes_partial_results(fmu_dir: Path, tmp_path: Path) -> None:
    data = plant_only(2.0)
    data["components"]["probe"] = {"block": "test_master:Raiser",
                                   "parameters": {"t_fail": 0.5, "error": "KeyboardInterrupt"}}
    with pytest.raises(KeyboardInterrupt) as info:
        run(data, tmp_path)
    assert info.value.result.status == "interrupted" and info.value.result.rows == 250
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "interrupted" and info["rows_recorded"] == 250
    assert len(pd.read_csv(tmp_path / "trace.csv")) == 250


def test_delay_gives_previous_tick_and_zero_at_start(fmu_dir: Path) -> None:
    data = plant_only(0.1)
    data["order"] = ["echo", "echo_now", "src"]
    data["components"] |= {
        "src": {"block": "pysim.cosim.blocks:SineBlock", "parameters": {"amplitude": 1.0, "frequency": 2.0, "offset": 0.5}},
        "echo": {"block": "test_master:Echo"},
        "echo_now": {"block": "test_master:Echo"},
    }
    data["connections"] = [{"from": "src.y", "to": "echo.u", "delay": 1},
                           {"from": "plant.q_u", "to": "echo_now.u", "delay": 1}]
    result = run(data)
    src, echo = result.signal("src.y"), result.signal("echo.y")
    assert echo[0] == 0.0  # no block output exists before t_0
    assert np.array_equal(echo[1:], src[:-1])
    q_u, q_u_delayed = result.signal("plant.q_u"), result.signal("echo_now.y")
    assert q_u_delayed[0] == q_u[0]  # an FMU output's "previous" value at t_0 is its initial value
    assert np.array_equal(q_u_delayed[1:], q_u[:-1])


def test_jacobi_coupling_and_initial_propagation(fmu_dir: Path) -> None:
    """Washout filter: initialised from the plant's initial angle; FMU inputs use t_k outputs."""
    data = plant_only(1.0, q_u=0.5)
    data["components"]["washout"] = {"fmu": "${FMU_DIR}/WashoutFilter.fmu"}
    data["connections"] = [{"from": "plant.q_u", "to": "washout.q_u"}, {"from": "plant.q_a", "to": "washout.q_a"}]
    result = run(data)
    assert result.status == "completed"
    dq_est, dq = result.signal("washout.dq_u"), result.signal("plant.dq_u")
    assert abs(dq_est[0]) < 1e-9  # not (0.5 - 0) / T = 50 rad/s
    assert np.array_equal(result.signal("washout.q_u"), result.signal("plant.q_u"))
    assert np.max(np.abs(dq_est[200:] - dq[200:])) < 0.2 * np.max(np.abs(dq))  # ~12 ms of filter + sample lag


def test_servo_chain_runs(fmu_dir: Path) -> None:
    data = plant_only(2.0, q_u=0.3)
    data["components"] |= {
        "servo": {"fmu": "${FMU_DIR}/ServoPID.fmu"},
        "setpoint": {"block": "pysim.cosim.blocks:SineBlock", "parameters": {"amplitude": 0.5, "unit": "rad"}},
    }
    data["connections"] = [{"from": "setpoint.y", "to": "servo.q_ref"}, {"from": "plant.q_a", "to": "servo.q_meas"},
                           {"from": "servo.tau", "to": "plant.tau"}]
    result = run(data)
    assert result.status == "completed"
    err = result.signal("setpoint.y")[500:] - result.signal("plant.q_a")[500:]
    assert np.max(np.abs(err)) < 0.2


def test_block_gets_model_parameters_read_from_the_fmu(fmu_dir: Path) -> None:
    data = plant_only(0.1)
    data["components"]["plant"]["fmu"] = "${FMU_DIR}/PointMassAcrobot.fmu"
    data["components"]["plant"]["parameters"] = {"m": 0.3, "l": 0.2}
    data["components"]["controller"] = {"block": "pysim.acrobot.vnhc:VNHCController", "model_from": "plant",
                                        "inputs": {"I": 10.0}}
    data["connections"] = [{"from": f"plant.{v}", "to": f"controller.{v}"} for v in ("q_u", "q_a", "dq_u", "dq_a")]
    master = Master(build_system(data, Path(".")))
    result = master.run(None)
    assert result.status == "completed"
    params = master.blocks["controller"].block.params
    assert (params.m_u, params.l_ca, params.J_u) == (0.3, 0.2, 0.0)
    assert result.model_parameters["plant"]["m_a"] == 0.3


def test_cli_run_and_check(fmu_dir: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    scenario = tmp_path / "nan.toml"
    scenario.write_text(toml_writer.dumps(nan_at_one_second()))
    checked = runner.invoke(app, ["check", str(scenario)])
    assert checked.exit_code == 0, checked.output
    assert "fault.y -> plant.tau" in checked.output
    out = tmp_path / "out"
    failed = runner.invoke(app, ["run", str(scenario), "--out", str(out), "--no-plots"])
    assert failed.exit_code == 1
    assert (out / "trace.csv").is_file() and json.loads((out / "run.json").read_text())["status"] == "failed"
    again = runner.invoke(app, ["run", str(scenario), "--out", str(out), "--no-plots", "--set", "fault.t_step=10"])
    assert again.exit_code == 1 and "--overwrite" in again.output  # never mixes two runs in one folder
    ok = runner.invoke(app, ["run", str(scenario), "--out", str(out), "--no-plots", "--set", "fault.t_step=10",
                             "--overwrite"])
    assert ok.exit_code == 0, ok.output
    assert json.loads((out / "run.json").read_text())["status"] == "completed"
    bad = runner.invoke(app, ["check", str(scenario), "--set", "plant.nope=1"])
    assert bad.exit_code == 2
