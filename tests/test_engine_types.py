"""Every FMI 2.0 variable type through the engine, with a hand-written FMU from "another tool".

Why TypedIO: the project's own FMUs have only Reals, and an engine that records and reads
every output as a Real stops at t = 0 on a foreign FMU with an Integer counter.  TypedIO
(tests/c_fmus) has Real, Integer, Boolean and String variables of every causality and outputs
in closed form, so each check below has an independent oracle: fmpy.simulate_fmu, or the formula.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import simulate_fmu

import pysim
from pysim.cosim import toml_writer

ROOT = Path(__file__).resolve().parent.parent
GAIN = 2.5  # tests/c_fmus/TypedIO/resources/gain.txt
H = 0.01


def typed(c_fmu_dir: Path, stop: float = 1.0, **components: dict) -> dict:
    comps = {"typed": {"fmu": str(c_fmu_dir / "TypedIO.fmu")}} | components
    return {"simulation": {"step": H, "stop_time": stop}, "components": comps}


def test_cli_run_is_bit_identical_to_fmpy_for_every_output_type(c_fmu_dir, tmp_path):
    """No inputs connected: our loop and fmpy's give the same numbers for Real, Integer and Boolean outputs."""
    data = typed(c_fmu_dir)
    data["components"]["typed"]["parameters"] = {"k": 1.5, "offset": 3, "mode": "quadratic", "threshold": 2.0}
    data["components"]["typed"]["start"] = {"increment": 2, "invert": False, "u": 0.25}
    scenario = tmp_path / "typed.toml"
    scenario.write_text(toml_writer.dumps(data))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "pysim", "run", str(scenario), "--out", str(out), "--no-plots"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    ours = pd.read_csv(out / "trace.csv")
    ref = simulate_fmu(str(c_fmu_dir / "TypedIO.fmu"), step_size=H, stop_time=1.0, output_interval=H,
                       start_values={"k": 1.5, "offset": 3, "mode": "quadratic", "threshold": 2.0,
                                     "increment": 2, "invert": False, "u": 0.25},
                       output=["y", "counter", "above"])
    assert len(ref) == len(ours) == 101
    assert np.array_equal(ref["time"], ours["time"].to_numpy())
    for name in ("y", "counter", "above"):
        assert np.array_equal(ref[name].astype(float), ours[f"typed.{name}"].to_numpy()), name
    # and the closed form, so both are right, not just equal
    t = ours["time"].to_numpy()
    assert np.allclose(ours["typed.y"], GAIN * 1.5 * t**2 + 0.25, rtol=0, atol=1e-12)
    assert np.array_equal(ours["typed.counter"], 3 + 2 * np.arange(101))
    assert np.array_equal(ours["typed.above"], (GAIN * 1.5 * t**2 + 0.25 > 2.0).astype(float))


def test_resources_reach_the_fmu(c_fmu_dir):
    result = pysim.simulate(pysim.load(typed(c_fmu_dir, 0.1)))
    assert result.status == "completed"
    assert result.model_parameters["typed"]["gain"] == GAIN  # read from resources/gain.txt at instantiate


def test_typed_values_are_checked_with_the_variable_named(c_fmu_dir):
    base = typed(c_fmu_dir)
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(base, overrides={"typed.offset": 1.5, "typed.enabled": 1, "typed.mode": 3, "typed.k": "fast"})
    msg = str(info.value)
    assert "parameters 'offset' must be an integer (Integer), got 1.5" in msg
    assert "parameters 'enabled' must be true or false (Boolean), got 1" in msg
    assert "parameters 'mode' must be a string (String), got 3" in msg
    assert "parameters 'k' must be a number (Real), got 'fast'" in msg
    system = pysim.load(base, overrides={"typed.offset": 7, "typed.enabled": False, "typed.mode": "quadratic"})
    assert system.fmus["typed"].parameters == {"offset": 7, "enabled": False, "mode": "quadratic"}
    result = pysim.simulate(system)
    assert np.all(result.signal("typed.counter") == 7)  # disabled: never counts


class Count:
    """A block that sums what it reads (to see an Integer arrive as a number)."""

    inputs = ("n",)
    outputs = ("total",)
    units: dict[str, str] = {}

    def reset(self, t0: float, u: np.ndarray) -> None:
        self.total = 0.0

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        y[0] = u[0]


def test_integer_and_boolean_connections_between_fmus_and_into_blocks(c_fmu_dir):
    data = typed(c_fmu_dir, stop=0.5, second={"fmu": str(c_fmu_dir / "TypedIO.fmu")},
                 count={"block": "test_engine_types:Count"})
    data["components"]["typed"]["parameters"] = {"threshold": 0.5}
    data["connections"] = [{"from": "typed.counter", "to": "second.increment"},  # Integer -> Integer
                           {"from": "typed.above", "to": "second.invert"},  # Boolean -> Boolean
                           {"from": "typed.counter", "to": "count.n"}]  # Integer -> Real block input
    with pytest.raises(pysim.SystemFileError, match=r"type mismatch: typed.counter is Integer but count.n is Real "
                                                    r"\(add convert = true"):
        pysim.load(data)
    data["connections"][2]["convert"] = True
    result = pysim.simulate(pysim.load(data))
    assert result.status == "completed", result.error
    first = result.signal("typed.counter")
    assert np.array_equal(first, np.arange(51))
    assert np.array_equal(result.signal("count.total"), first)
    # Jacobi: second's step k adds first's counter at t_k, so second.counter[k] = sum_{j<k} j
    assert np.array_equal(result.signal("second.counter"), np.cumsum(np.r_[0, first[:-1]]))
    y1, y2 = result.signal("typed.y"), result.signal("second.y")
    above = result.signal("typed.above")
    assert np.array_equal(above, (y1 > 0.5).astype(float))
    # second's y depends on its invert input directly (its ModelStructure), so the master sets it
    # above(t_k) before reading y at t_k: the same instant, not the tick before
    assert np.allclose(y2, np.where(above > 0, -1.0, 1.0) * GAIN * result.time, atol=1e-12)
    assert above.any() and not above.all()  # both signs are exercised


def test_string_and_boolean_mismatches_are_refused_clearly(c_fmu_dir):
    data = typed(c_fmu_dir, second={"fmu": str(c_fmu_dir / "TypedIO.fmu")})
    data["connections"] = [{"from": "typed.above", "to": "second.increment"}]
    with pytest.raises(pysim.SystemFileError, match="typed.above is Boolean but second.increment is Integer; only "
                                                    "Integer/Boolean -> Real converts"):
        pysim.load(data)
    data = typed(c_fmu_dir)
    data["recording"] = {"signals": ["typed.mode"]}
    with pytest.raises(pysim.SystemFileError, match="'typed.mode' is a String, which cannot be recorded"):
        pysim.load(data)


def test_default_recording_has_numeric_outputs_and_inputs_as_numbers(c_fmu_dir, tmp_path):
    result = pysim.simulate(pysim.load(typed(c_fmu_dir, 0.05)), tmp_path / "r")
    assert result.columns == ["time", "typed.y", "typed.counter", "typed.above", "typed.u", "typed.increment",
                              "typed.invert"]
    info = json.loads((tmp_path / "r" / "run.json").read_text())
    assert info["status"] == "completed"
