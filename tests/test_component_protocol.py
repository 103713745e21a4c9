"""The component protocol is the whole interface: what the master, the API and the CLI use of a
component is declared in pysim/cosim/component.py, optional members with their defaults.

Why a test: the review that led here found hooks looked up by getattr across the engine, a
required reset() nobody called, and a CLI that guessed any Python class was device-clocked.
These check the declarations against the code that reads them, and their effect.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import python_washout
from test_python_component import system

import pysim
from pysim.cosim import component
from pysim.cosim.block_component import BlockComponent
from pysim.cosim.fmu1_component import FMU1Component
from pysim.cosim.fmu3_component import FMU3Component
from pysim.cosim.fmu_component import FMUComponent
from pysim.cosim.fmu_me import ModelExchangeFMU

ROOT = Path(__file__).resolve().parent.parent
ENGINE = [ROOT / "pysim" / "api.py", ROOT / "pysim" / "cli.py", ROOT / "pysim" / "simulation.py",
          *sorted((ROOT / "pysim" / "cosim").rglob("*.py"))]


def test_every_optional_member_the_engine_reads_is_declared_and_none_is_probed():
    read = set()
    for path in ENGINE:
        text = path.read_text()
        read |= set(re.findall(r"optional\([^,()]+, \"(\w+)\"\)", text))
        for hook in component.OPTIONAL + ("native_unit", "reset"):
            assert not re.search(rf"getattr\((comp|spec\.cls|c|seg), \"{hook}\"", text), (path.name, hook)
    assert read and read <= set(component.OPTIONAL)
    for member in component.OPTIONAL:
        assert hasattr(component.ComponentBase, member), member
    assert "reset" not in component.PROTOCOL_METHODS and not hasattr(BlockComponent, "reset")


def test_optional_gives_the_default_for_an_undeclared_member_and_names_unknown_ones():
    washout = python_washout.PythonWashout("w")
    assert component.optional(washout, "clock") == "host" and component.optional(washout, "events")() == []
    assert component.optional(washout, "native") is False and component.optional(washout, "flush_seconds") is None
    with pytest.raises(AttributeError, match="'reset' is not an optional member .* they are: clock, flush_seconds"):
        component.optional(washout, "reset")


def test_native_capability_is_declared_by_each_fmu_class():
    assert FMUComponent.native is True and FMU3Component.native is True
    assert FMU1Component.native is False and ModelExchangeFMU.native is False
    assert BlockComponent.native is False


def test_a_device_clock_is_declared_not_guessed():
    from hil.bridge.component import BenchComponent

    assert component.optional(BenchComponent, "clock") == "device"
    assert component.optional(python_washout.PythonWashout, "clock") == "host"  # a Python class, host-clocked


def test_an_unknown_clock_is_refused_at_load_naming_the_choices(fmu_dir):
    with pytest.raises(pysim.SystemFileError, match=r"'clock' must be one of 'host', 'device', got 'sundial'"):
        pysim.load(system({"component": "python_washout:SundialWashout"}))
