"""The Python API: pysim.load / pysim.simulate / Result, as a script or a batch worker uses it.

Why these tests: a batch runs thousands of variants in worker processes, so overrides must be
typed values, ``out=None`` must write nothing, the same input must give the same bits, and a
result (failed ones included) must survive pickling intact.
"""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

import pysim
from pysim.cosim.errors import BlockError, ComponentError, RunFolderError, RunInterrupted, SystemFileError

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"


def test_load_with_typed_overrides_and_simulate_in_memory(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    system = pysim.load(FIG5, overrides={"initial.q_u": 0.2, "plant.b_u": 1e-4, "controller.I": 5.0}, stop_time=2.0)
    assert system.fmus["plant"].parameters["b_u"] == 1e-4
    assert system.fmus["plant"].start["q_u"] == 0.2  # the provider ran with the overridden q_u
    assert system.blocks["controller"].constants == {"I": 5.0}
    result = pysim.simulate(system)
    assert list(tmp_path.iterdir()) == []  # out=None: nothing on disk
    assert result.status == "completed" and result.out_dir is None
    assert result.signal("plant.q_u")[0] == 0.2
    assert result.summary["status"] == "completed" and "rotation_onset_s" in result.summary
    frame = result.to_pandas()
    assert list(frame.columns) == result.columns and len(frame) == 1001
    with pytest.raises(KeyError, match="'plant.nope' was not recorded; recorded: plant.q_u"):
        result.signal("plant.nope")


def test_summary_in_memory_equals_summary_json(fmu_dir, tmp_path):
    system = pysim.load(FIG5, stop_time=5.0)
    on_disk = pysim.simulate(system, tmp_path / "run")
    assert json.loads((tmp_path / "run" / "summary.json").read_text()) == on_disk.summary
    assert pysim.simulate(system).summary == on_disk.summary


def test_same_system_loaded_twice_gives_the_same_bits(fmu_dir):
    a = pysim.simulate(pysim.load(FIG5, stop_time=5.0))
    system = pysim.load(FIG5, stop_time=5.0)
    b = pysim.simulate(system)
    c = pysim.simulate(system)  # reused for a second run
    assert np.array_equal(a.data, b.data) and np.array_equal(b.data, c.data)


def test_a_loaded_system_is_the_base_for_variants(fmu_dir):
    base = pysim.load(FIG5, stop_time=1.0)
    variant = pysim.load(base, overrides={"plant.b_u": 2e-3, "initial.p_u": 0.05})
    assert variant.fmus["plant"].parameters["b_u"] == 2e-3
    assert variant.fmus["plant"].start["q_a"] == pytest.approx(math.atan(10 * 0.05))
    assert base.fmus["plant"].parameters.get("b_u") is None  # the base is untouched


def test_results_and_errors_pickle_intact(fmu_dir):
    data = {"simulation": {"step": 0.002, "stop_time": 2.0},
            "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 0.5}},
                           "fault": {"block": "pysim.cosim.blocks:StepBlock",
                                     "parameters": {"t_step": 1.0, "final": math.nan, "unit": "N.m"}}},
            "connections": [{"from": "fault.y", "to": "plant.tau"}]}
    failed = pysim.simulate(pysim.load(data))
    assert failed.status == "failed" and isinstance(failed.exception, ComponentError)
    back = pickle.loads(pickle.dumps(failed))
    assert back.status == "failed" and np.array_equal(back.data, failed.data, equal_nan=True)
    assert isinstance(back.exception, ComponentError)
    for attr in ("component", "time", "function", "status", "log"):
        assert getattr(back.exception, attr) == getattr(failed.exception, attr)
    assert str(back.exception) == str(failed.exception)
    errors = [SystemFileError("s.toml", ["a", "b"]), ComponentError("p", 1.0, "fmi2DoStep", 3, ["log"], "why"),
              BlockError("c", 0.5, ValueError("boom")), RunFolderError("/x", "is a file"), RunInterrupted("SIGTERM")]
    for exc in errors:
        again = pickle.loads(pickle.dumps(exc))
        assert type(again) is type(exc) and str(again) == str(exc) and again.__dict__ == exc.__dict__
