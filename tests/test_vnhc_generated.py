"""The VNHC torque law as CasADi-generated C against the Python controller (the reference).

Why exact equality: the generated C is built from the same lines of vnhc.py (CasADi's
cos/sin/atan in place of math's) and compiled without FMA contraction, so it performs the same
IEEE operations in the same order; any difference would mean the two statements diverged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pysim
from pysim.acrobot.dynamics import AcrobotParams
from pysim.acrobot.vnhc import VNHCController

ROOT = Path(__file__).resolve().parent.parent
MODEL = AcrobotParams.table_one().as_dict()


@pytest.mark.parametrize("tau_max", [None, 2.0], ids=["free", "saturated"])
def test_generated_step_equals_the_python_step(tau_max):
    ref, gen = VNHCController(model=MODEL, tau_max=tau_max), VNHCController(model=MODEL, tau_max=tau_max, generated=True)
    rng = np.random.default_rng(7)
    u, y_ref, y_gen = np.zeros(5), np.zeros(3), np.zeros(3)
    saturated = 0
    for _ in range(2000):
        u[:] = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-10, 10, 2), rng.uniform(-20, 20)]
        ref.step(0.0, u, y_ref)
        gen.step(0.0, u, y_gen)
        assert y_gen.tobytes() == y_ref.tobytes(), (u, y_ref, y_gen)
        saturated += tau_max is not None and abs(y_ref[0]) == tau_max
    assert tau_max is None or saturated > 100  # the clamp was exercised


def test_fig5_with_the_generated_controller_gives_the_same_trace(fmu_dir):
    path = ROOT / "scenarios" / "fig5_injection.toml"
    a = pysim.simulate(pysim.load(path, stop_time=5.0))
    b = pysim.simulate(pysim.load(path, {"controller.generated": True}, stop_time=5.0))
    assert a.status == b.status == "completed", b.error
    assert a.data.tobytes() == b.data.tobytes()


def test_generated_controller_keeps_the_checks():
    gen = VNHCController(model=MODEL, generated=True)
    with pytest.raises(ValueError, match=r"input I=nan is not finite"):
        gen.step(0.0, np.array([0.1, 0.2, 0.0, 0.0, np.nan]), np.zeros(3))
