"""What a batch worker no longer repeats per run: the plant's model values for a start-state provider,
and loading the FMU's library; neither may change a run's result.

Why count calls: the point is that the work is not done again (its time is the benchmark's
business, benchmarks/bench_batch.py --fig6), and that a reused library gives the same trace bit
for bit as a fresh one.
"""

from __future__ import annotations

from pathlib import Path

import pysim
from pysim.cosim import fmu_component

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"


def test_a_second_load_reads_no_model_values_and_starts_the_same(fmu_dir, monkeypatch):
    first = pysim.load(FIG5, {"initial.q_u": 0.05}, stop_time=1.0)
    calls = []
    instantiate = fmu_component.FMUComponent.instantiate
    monkeypatch.setattr(fmu_component.FMUComponent, "instantiate", lambda self: (calls.append(self.name), instantiate(self)))
    again = pysim.load(FIG5, {"initial.q_u": 0.05}, stop_time=1.0)
    other = pysim.load(FIG5, {"initial.q_u": 0.07}, stop_time=1.0)  # another start, the same plant parameters
    assert calls == []
    assert again.fmus["plant"].start == first.fmus["plant"].start
    assert other.fmus["plant"].start != first.fmus["plant"].start
    pysim.load(FIG5, {"plant.m_u": 1.5}, stop_time=1.0)  # other parameters: asked again
    assert calls == ["plant"]


def test_a_reused_library_gives_the_same_trace(fmu_dir, monkeypatch):
    from fmpy.fmi2 import FMU2Slave

    system = pysim.load(FIG5, stop_time=2.0)
    first = pysim.simulate(system)
    assert any(fmu_component._released.values())  # the freed instance's library is kept for the next
    loads = []
    init = FMU2Slave.__init__
    monkeypatch.setattr(FMU2Slave, "__init__", lambda self, **kw: (loads.append(kw["instanceName"]), init(self, **kw))[1])
    second = pysim.simulate(system)
    assert loads == []  # no dlopen, no binding of fmpy's functions
    assert second.status == first.status == "completed"
    assert second.data.tobytes() == first.data.tobytes()
