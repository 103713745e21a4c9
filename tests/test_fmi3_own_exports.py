"""The project's own FMI 3.0 exports run through the engine as the FMI 2.0 ones do.

The third of issue 16's independent sources of FMI 3.0 FMUs (beside the hand-written TypedIO3
and the pythonfmu3 FMU): the exporter's FMI 3.0 Acrobot and its FMI 2.0 twin run the same C
core, so the engine must give the same trace bit for bit through either, in Fig. 5 with the
controller (CLI) and alone (API), and the FMU alone must equal ``fmpy.simulate_fmu``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pandas as pd
import pytest
from fmpy import simulate_fmu

import pysim

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def acrobot3(fmu_dir) -> Path:
    """The exporter's FMI 3.0 Acrobot, as setup.sh and the session's FMU build write it."""
    path = fmu_dir / "fmi3" / "Acrobot.fmu"
    assert fmpy.read_model_description(str(path)).fmiVersion == "3.0"
    return path


def test_fig5_through_the_fmi3_acrobot_is_the_fmi2_run_bit_for_bit(fmu_dir, acrobot3, tmp_path):
    traces = {}
    for version, fmu in (("2", fmu_dir / "Acrobot.fmu"), ("3", acrobot3)):
        out = tmp_path / f"fmi{version}"
        proc = subprocess.run([sys.executable, "-m", "pysim", "run", "scenarios/fig5_injection.toml", "--out", str(out),
                               "--fmu", f"plant={fmu}", "--stop-time", "10", "--no-plots"],
                              capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        traces[version] = pd.read_csv(out / "trace.csv")
    assert list(traces["3"].columns) == list(traces["2"].columns)
    assert len(traces["3"]) == 5001
    np.testing.assert_array_equal(traces["3"].to_numpy(), traces["2"].to_numpy())


def test_the_fmi3_acrobot_alone_equals_fmpy_simulate_fmu(acrobot3):
    system = pysim.load({"simulation": {"step": 0.002, "stop_time": 5.0},
                         "components": {"plant": {"fmu": str(acrobot3), "start": {"q_u": 0.3, "tau": 0.01}}}})
    result = pysim.simulate(system)
    assert result.status == "completed", result.error
    ref = simulate_fmu(str(acrobot3), step_size=0.002, stop_time=5.0, output_interval=0.002,
                       start_values={"q_u": 0.3, "tau": 0.01}, output=["q_u", "q_a", "p_u"])
    assert len(ref) == len(result.time) == 2501
    np.testing.assert_array_equal(result.time, ref["time"])
    for name in ("q_u", "q_a", "p_u"):
        np.testing.assert_array_equal(result.signal(f"plant.{name}"), ref[name])
    assert float(np.max(np.abs(result.signal("plant.q_u")))) > 0.25  # it swung: the comparison is not of constants
