"""A Python class in a component's place, declared in the system file and checked against an
FMU's interface: what the HIL bench does, shown on a washout filter with an FMU twin.

Why: the component protocol is only real if something other than an FMU can stand where an
FMU stands, with the same master semantics, and without any I/O before the run starts.
"""

from __future__ import annotations

import numpy as np
import pytest
import python_washout

import pysim

PLANT = {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 1.0, "q_a": 0.4}}


def system(washout: dict, stop: float = 3.0) -> dict:
    return {"simulation": {"step": 0.002, "stop_time": stop},
            "components": {"plant": PLANT, "washout": washout},
            "connections": [{"from": "plant.q_u", "to": "washout.q_u"}, {"from": "plant.q_a", "to": "washout.q_a"}]}


def test_python_component_matches_its_fmu_twin(fmu_dir):
    python_washout.INSTANTIATED.clear()
    ours = system({"component": "python_washout:PythonWashout", "parameters": {"T": 0.01},
                   "interface": "${FMU_DIR}/WashoutFilter.fmu"})
    loaded = pysim.load(ours)
    assert python_washout.INSTANTIATED == []  # no I/O at load: constructed, never instantiated
    assert "class washout: python_washout:PythonWashout" in loaded.wiring()
    a = pysim.simulate(loaded)
    assert python_washout.INSTANTIATED == ["washout"]
    b = pysim.simulate(pysim.load(system({"fmu": "${FMU_DIR}/WashoutFilter.fmu"})))
    assert a.status == b.status == "completed"
    assert a.columns == b.columns
    assert np.array_equal(a.signal("plant.q_u"), b.signal("plant.q_u"))  # the plant does not see the filter
    scale = np.max(np.abs(b.signal("washout.dq_u")))
    for name in ("dq_u", "dq_a"):  # exact ZOH vs the FMU's RK4 at 0.5 ms: ~1e-9 relative per step
        assert np.max(np.abs(a.signal(f"washout.{name}") - b.signal(f"washout.{name}"))) < 1e-6 * scale, name
    assert abs(a.signal("washout.dq_u")[0]) < 1e-12  # initialized from the plant's angle, as the FMU is


def test_interface_mismatch_is_reported_naming_what_differs(fmu_dir):
    bad = system({"component": "python_washout:PythonWashout", "interface": "${FMU_DIR}/Acrobot.fmu"})
    with pytest.raises(pysim.SystemFileError) as info:
        pysim.load(bad)
    msg = str(info.value)
    assert "the interface Acrobot.fmu declares output 'p_u', which python_washout:PythonWashout lacks" in msg
    assert "'q_u' has causality 'input' but the interface Acrobot.fmu says 'output'" in msg


def test_constructor_parameters_are_checked(fmu_dir):
    with pytest.raises(pysim.SystemFileError, match=r"parameter 'T' must be a number, got 'fast'"):
        pysim.load(system({"component": "python_washout:PythonWashout", "parameters": {"T": "fast"}}))
    with pytest.raises(pysim.SystemFileError, match=r"does not follow the component protocol .*'bind' is missing"):
        pysim.load(system({"component": "python_washout:HalfDone"}))


def test_overrides_of_a_python_component_go_to_its_constructor_or_its_start_values(fmu_dir):
    loaded = pysim.load(system({"component": "python_washout:PythonWashout"}),
                        overrides={"washout.T": 0.02, "washout.q_u": 0.5})
    spec = loaded.components["washout"]
    assert spec.parameters == {"T": 0.02} and spec.start == {"q_u": 0.5}
