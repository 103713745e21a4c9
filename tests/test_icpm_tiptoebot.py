"""ICPM on the 3-DOF tiptoebot: the co-simulated Poincare map (coarse step, to keep the test short)
against the closed form of its Floquet multipliers, LQR, and the orientation of the printed A."""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from pysim.icpm.linearize import linearize

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "icpm_tiptoebot.toml"
A_PRINTED = np.array([[-0.380, -0.080, 1.530, 0.800, 0.050], [0.000, -0.460, -0.080, -0.003, 0.730],
                      [1.230, 1.890, 6.120, 2.770, 4.050], [-3.210, -3.770, -13.360, -6.090, -8.100],
                      [0.120, -0.560, 0.670, 0.280, 0.100]])  # printed with a transpose mark


@pytest.fixture(scope="module")
def lin(fmu_dir):
    return linearize(SCENARIO, step=0.001, eps=[1e-3])


def test_multipliers_match_the_closed_form(lin):
    """rho'' + 0.1 rho' + rho = 0 for both constraints: the multiplier pair exp(lambda T) appears twice."""
    T = lin["return_time"]
    lam = np.roots([1.0, 0.1, 1.0])
    eig = np.array([complex(*e) for e in lin["eig_A"]])
    neutral = eig[np.argmin(np.abs(eig - 1.0))]
    remaining = [e for e in eig if e != neutral]
    expected = np.concatenate([np.exp(lam * T)] * 2)
    print("eig(A):", eig, "closed form:", expected, "T =", T)
    for x in expected:  # match each expected multiplier to its nearest computed one
        j = int(np.argmin([abs(x - e) for e in remaining]))
        assert abs(remaining.pop(j) - x) < 0.02
    assert abs(neutral - 1.0) < 0.02


def test_lqr_closes_the_loop_and_the_pair_is_controllable(lin):
    A, B, K = (np.array(lin[k]) for k in ("A", "B", "K"))
    assert A.shape == (5, 5) and B.shape == (5, 2) and K.shape == (2, 5)
    assert lin["controllable"]
    assert np.max(np.abs(np.linalg.eigvals(A + B @ K))) < 0.8


def test_the_printed_A_is_not_transposed(lin):
    """The physics decides the orientation the paper's transpose mark gets wrong (docs/icpm.md)."""
    A = np.array(lin["A"])
    as_printed = np.max(np.abs(A - A_PRINTED))
    transposed = np.max(np.abs(A - A_PRINTED.T))
    print("max |A - printed| =", as_printed, " max |A - printed^T| =", transposed)
    assert as_printed < transposed / 2
    assert np.median(np.abs(A - A_PRINTED)) < 0.2


def test_icpm_stabilizes_the_tiptoebot_from_a_start_near_z_star(fmu_dir):
    """The scenario's run (h = 20 us, mu = 0.1 ms, the gains file) for 9 s from a perturbed start in the
    section: five crossings, ||e(k)|| falling at each, the impulses delivering their jumps (~14 s wall)."""
    import pysim

    start = {"plant.theta1": 0.0, "plant.theta2": 0.05, "plant.theta3": -0.03, "plant.dtheta1": 3.1,
             "plant.dtheta2": -6.1, "plant.dtheta3": 0.35, "icpm.start_on_section": True}
    result = pysim.simulate(pysim.load(SCENARIO, start, stop_time=9.0))
    s = result.summary
    e = s["e_norm_per_crossing"]
    print("||e(k)||:", e, "rate:", s["convergence_rate"])
    assert result.status == "completed" and s["crossings"] >= 5
    assert all(b < a for a, b in pairwise(e)), "||e|| falls at every crossing"
    assert e[-1] < e[0] / 5 and s["convergence_rate"] < 0.8
    assert min(s["impulses"]["jump_achieved_over_desired"]) > 0.99
