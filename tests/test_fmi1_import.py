"""FMI 1.0 Co-Simulation import, with the hand-written TypedIO1 (tests/c_fmus/TypedIO1/model.c).

No FMI 1.0 producer installs here, so TypedIO1 is written by hand against the FMI 1.0 types
in fmpy's fmi1Functions.h (the functions are declared from the standard in
tests/c_fmus/cs1_layer.c). Oracles: ``fmpy.simulate_fmu`` at the same step, bit for bit, and
TypedIO1's closed forms.
"""

from __future__ import annotations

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
H = 0.01
GAIN = 4.0  # tests/c_fmus/TypedIO1/resources/gain.txt
OUTPUTS = ["y", "gain", "count", "label_len", "above"]


def system(components: dict, stop: float = 1.0, **rest) -> dict:
    return {"simulation": {"step": H, "stop_time": stop}, "components": components, **rest}


def test_cli_run_is_bit_identical_to_fmpy_for_every_fmi1_type(c_fmu_dir, tmp_path):
    fmu = str(c_fmu_dir / "TypedIO1.fmu")
    values = {"k": 2.5, "threshold": 2.0, "offset": 3, "label": "seven!!"}
    data = system({"t1": {"fmu": fmu, "parameters": values, "start": {"u": 0.5, "invert": True}}})
    scenario = tmp_path / "t1.toml"
    scenario.write_text(toml_writer.dumps(data))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "pysim", "run", str(scenario), "--out", str(out), "--no-plots"],
                          cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    ours = pd.read_csv(out / "trace.csv")
    ref = simulate_fmu(fmu, step_size=H, stop_time=1.0, output_interval=H, output=OUTPUTS,
                       start_values={**values, "u": 0.5, "invert": True})
    assert len(ref) == len(ours) == 101
    assert np.array_equal(ref["time"], ours["time"].to_numpy())
    for name in OUTPUTS:
        assert np.array_equal(ref[name].astype(float), ours[f"t1.{name}"].to_numpy()), name
    t = ours["time"].to_numpy()
    y = GAIN * (2.5 * t + 0.5)
    assert np.array_equal(ours["t1.y"], y)
    assert np.array_equal(ours["t1.count"], 3 + np.arange(101))
    assert np.array_equal(ours["t1.above"], ((y > 2.0) ^ True).astype(float))
    assert np.all(ours["t1.label_len"] == 7) and np.all(ours["t1.gain"] == GAIN)  # gain from resources/


@pytest.mark.parametrize("native", [True, False])
def test_fmi1_and_fmi2_fmus_connected_in_one_system(c_fmu_dir, native):
    """TypedIO1.y -> TypedIO (FMI 2.0).u and TypedIO.above -> TypedIO1.invert (a Boolean input, FMI 1.0's
    char): the FMI 2.0 FMU in the native core, the FMI 1.0 one beside it on the Python path.  FMI 1.0
    has no ModelStructure, so every output of t1 would depend on every input (a loop with t2): the
    system file says that y does not, and t1.above is then read after t2.above is set, at the same t_k."""
    data = system({"t1": {"fmu": str(c_fmu_dir / "TypedIO1.fmu"), "feedthrough": {"y": []}},
                   "t2": {"fmu": str(c_fmu_dir / "TypedIO.fmu")}},
                  connections=[{"from": "t1.y", "to": "t2.u"}, {"from": "t2.above", "to": "t1.invert"}])
    result = pysim.simulate(pysim.load(data), native=native)
    assert result.status == "completed", result.error
    t = result.time
    y1 = result.signal("t1.y")
    assert np.array_equal(y1, GAIN * t)
    above2 = result.signal("t2.above")
    assert np.array_equal(result.signal("t1.above"), ((GAIN * t > 1.5) ^ (above2 == 1)).astype(float))
    assert above2.max() == 1.0 and result.signal("t1.above").min() == 0.0  # both branches of the xor were taken


def test_fmi1_values_are_type_checked_and_reported_with_the_version(c_fmu_dir, tmp_path):
    base = system({"t1": {"fmu": str(c_fmu_dir / "TypedIO1.fmu")}})
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(base, overrides={"t1.offset": 0.5, "t1.label": 3})
    assert "parameters 'offset' must be an integer (Integer), got 0.5" in str(info.value)
    assert "parameters 'label' must be a string (String), got 3" in str(info.value)
    assert "FMI 1.0 Co-Simulation" in pysim.load(base).wiring()
