"""Theorem 2 of the thesis, checked on co-simulated trajectories of the variable-length pendulum FMU."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import pysim
from pysim.vlp.analysis import VLPAnalysis, e_avg, e_avg_rate
from pysim.vlp.vnhc import VLPConstraint, vnhc_length

ROOT = Path(__file__).resolve().parent.parent


def test_default_vnhc_satisfies_theorem_2_strictly():
    """(l(theta) - l_avg) sin 2 theta = -a l_avg sin^2 2 theta < 0 except where sin 2 theta = 0."""
    for th in np.linspace(-math.pi, math.pi, 721):
        r = 0.7
        q, p = r * math.cos(th), r * math.sin(th)
        lhs = (vnhc_length(q, p, 1.0, 0.1) - 1.0) * math.sin(2 * th)
        assert lhs <= 1e-15
        if abs(math.sin(2 * th)) > 1e-6:
            assert lhs < 0
    with pytest.raises(ValueError, match="|a| must be < 1"):
        VLPConstraint(a=1.5)


def test_energy_rate_formula_matches_finite_differences_of_E_avg():
    """The thesis' dE_avg/dt, with dq = p/(m l^2) and dp = -m g l sin q, at a few states."""
    m, g, l_avg = 1.3, 9.81, 0.8
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, p, l = rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(0.5, 1.2)
        dq, dp = p / (m * l ** 2), -m * g * l * math.sin(q)
        dt = 1e-6
        fd = (e_avg(np.array(q + dq * dt), np.array(p + dp * dt), m, g, l_avg)
              - e_avg(np.array(q - dq * dt), np.array(p - dp * dt), m, g, l_avg)) / (2 * dt)
        assert float(e_avg_rate(np.array(q), np.array(p), np.array(l), g, l_avg) / m) == pytest.approx(float(fd) / m, rel=1e-6)


@pytest.mark.parametrize("T_l,tol", [(0.02, 1e-3), (0.0, 2e-5)], ids=["servo-20ms", "ideal"])
def test_E_avg_is_non_decreasing_along_the_500Hz_injection(fmu_dir, T_l, tol):
    """Theorem 2 with the VNHC sampled at 500 Hz: E_avg never falls below its running maximum by more than
    `tol` of it (the error from the zero-order hold and, with the servo, its lag), and it grows 400x to rotation."""
    result = pysim.simulate(pysim.load(ROOT / "scenarios" / "vlp_injection.toml", {"plant.T_l": T_l}, stop_time=25.0))
    assert result.status == "completed", result.error
    s = result.summary
    print(f"T_l = {T_l}: E_avg {s['E_avg_start']:.4g} -> {s['E_avg_end']:.4g} J, t_rotation {s['t_rotation']}, "
          f"max drop {s['E_avg_max_drop']:.3g} J ({s['E_avg_max_drop_relative']:.3g} relative), "
          f"min dE_avg/dt {s['min_dE_avg_dt']:.3g} W")
    assert s["E_avg_end"] > 400 * s["E_avg_start"]
    assert s["t_rotation"] is not None and s["t_rotation"] < 25.0
    assert s["E_avg_max_drop_relative"] < tol
    assert s["E_avg_max_drop_relative"] > 0, "the sampled system is not exactly the theorem's: the error is measured"


def test_opposite_sign_dissipates(fmu_dir):
    result = pysim.simulate(pysim.load(ROOT / "scenarios" / "vlp_dissipation.toml"))
    s = result.summary
    assert s["E_avg_end"] < 0.01 * s["E_avg_start"]
    assert s["t_rotation"] is None
    assert s["max_dE_avg_dt"] < 0.01 * abs(s["min_dE_avg_dt"]), "E_avg falls (up to the sampling error)"


def test_processor_summarize_on_plain_arrays():
    """The processor on a hand-made trace: a pendulum at constant average length keeps E_avg."""
    t = np.linspace(0, 2, 201)
    w = math.sqrt(9.81)
    q = 0.2 * np.cos(w * t)
    p = -0.2 * w * np.sin(w * t)

    class Run:
        signals = {"q": q, "p": p}
        parameters = {"m": 1.0, "g": 9.81}

    Run.t = t
    s = VLPAnalysis(l_avg=1.0).summarize(Run)
    assert s["E_avg_start"] == pytest.approx(9.81 * (1 - math.cos(0.2)))
    assert abs(s["E_avg_end"] - s["E_avg_start"]) < 1e-3 * s["E_avg_start"]  # small-angle solution
    assert s["t_rotation"] is None
