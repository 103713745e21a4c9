"""Every scenario, shortened, through both schedules: the Python loop and the native core give the
same trace bit for bit.

Why short runs of every scenario beside tests/test_native.py's full ones: the full ICPM runs are
slow-marked, so the quick tier would not see them; 3000 ticks (or 2 s) of each still cross a
flush point and reach each scenario's blocks, FMUs and delays.  The device-clocked hil_* scenarios
are left out: the device ticks on its own time, so no two runs repeat.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

import pysim
from pysim.cosim.master import Master
from pysim.cosim.schedule import PythonSchedule

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = [p for p in sorted((ROOT / "scenarios").glob("*.toml")) if not p.stem.startswith("hil_")]


def short(scenario: Path) -> pysim.System:
    step = tomllib.loads(scenario.read_text())["simulation"]["step"]
    return pysim.load(scenario, stop_time=min(2.0, 3000 * step))


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_both_schedules_give_every_scenario_bit_for_bit(fmu_dir, scenario):
    system = short(scenario)
    a, b = pysim.simulate(system, native=False), pysim.simulate(system, native=True)
    assert a.status == b.status == "completed", (a.error, b.error)
    assert a.rows == b.rows == system.n_ticks + 1
    assert a.columns == b.columns
    assert a.data.tobytes() == b.data.tobytes()
    assert a.events == b.events


def test_the_native_schedule_runs_fmus_and_the_python_one_the_rest(fmu_dir):
    """The schedule is chosen from what the components declare (``native``), not probed."""
    system = short(ROOT / "scenarios" / "bench_servo.toml")
    native = Master(system, native=True)
    native.start()
    assert type(native.schedule).__name__ == "NativeSchedule"
    native.close()
    python = Master(system, native=False)
    python.start()
    assert isinstance(python.schedule, PythonSchedule)
    python.close()
