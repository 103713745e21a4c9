"""Nominal energy and run summaries on synthetic signals with known analytic events."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pysim.acrobot.dynamics import AcrobotParams
from pysim.acrobot.energy import nominal_energy
from pysim.acrobot.plots import phase_portrait
from pysim.acrobot.summary import summarize
from pysim.signals.crossings import crossings, wrap
from pysim.signals.time_plots import time_plots

D = AcrobotParams.table_one().as_dict()


def test_nominal_energy_coefficients_table_one():
    nom = nominal_energy(D)
    print("nominal a, b, E_pi, crossing:", nom.a, nom.b, nom.E_pi, nom.pu_at_E_pi)
    assert nom.a == pytest.approx(36.428, abs=5e-3)
    assert nom.b == pytest.approx(0.5997, abs=1e-4)
    assert nom.E_pi == pytest.approx(2 * nom.b)
    assert nom.pu_at_E_pi == pytest.approx(0.1815, abs=5e-4)  # the paper's "|p_u| ~ 0.18"
    assert nom.a != pytest.approx(396.5501, rel=0.5)  # the printed coefficient is not the physics
    assert float(nom.E(math.pi, 0.0)) == pytest.approx(nom.E_pi)
    assert float(nom.E(0.0, nom.pu_at_E_pi)) == pytest.approx(nom.E_pi)


def test_nominal_energy_is_true_energy_with_straight_legs():
    from pysim.acrobot import dynamics as ad
    P = AcrobotParams.table_one()
    nom = nominal_energy(P)
    for qu, dqu in ((0.4, 2.0), (2.9, -1.0)):
        pu, _ = ad.momenta(P, qu, 0.0, dqu, 0.0)
        assert float(nom.E(qu, pu)) == pytest.approx(ad.energy(P, qu, 0.0, dqu, 0.0), rel=1e-12)


def test_crossings_of_sine_to_1e6():
    w = 2 * math.pi * 0.7
    t = np.arange(0.0, 5.0, 1e-3)
    x = np.sin(w * t + 0.3)
    times, _, _ = crossings(t, x, 0.0)
    exact = (np.arange(1, 8) * math.pi - 0.3) / w
    assert times.size == exact.size
    assert np.max(np.abs(times - exact)) < 1e-6
    up, _, _ = crossings(t, x, 0.0, direction=+1)
    assert np.allclose(up, exact[1::2], atol=1e-6)


def test_summary_on_uniform_rotation_wrapped_and_unwrapped():
    w, pu0 = 1.3, 0.2
    t = np.arange(0.0, 10.0, 0.002)
    q = w * t - 0.5  # q_u = 0 at t = 0.5/w, +pi at (pi+0.5)/w
    pu = pu0 + 0.01 * t  # linear, so interpolation is exact
    res = [summarize(t, qq, np.zeros_like(t), pu, 0.1 * np.sin(t), D) for qq in (q, wrap(q))]
    for s in res:
        assert s["rotation_onset_s"] == pytest.approx((math.pi + 0.5) / w, abs=1e-9)
        assert s["pu_at_onset"] == pytest.approx(pu0 + 0.01 * 0.5 / w, abs=1e-9)
        tq0 = 0.5 / w + 2 * math.pi * np.arange(5) / w
        last = tq0[tq0 < 10.0][-5:]
        assert s["last_abs_pu_at_qu0"] == pytest.approx(list(pu0 + 0.01 * last), abs=1e-9)
        assert s["max_abs_tau"] == pytest.approx(0.1 * np.max(np.abs(np.sin(t))))
        json.dumps(s)
    assert res[0].keys() == res[1].keys()
    for k, v in res[0].items():
        other = res[1][k]
        if v is None:
            assert other is None, k
        else:
            assert np.allclose(v, other, rtol=1e-12, atol=1e-12), k


def test_summary_energy_events_exact_on_linear_energy():
    nom = nominal_energy(D)
    t = np.arange(0.0, 4.0, 0.002)
    # q_u = 0 and E(t) = E_pi * t / T0 up to t=2.5, then back down to below E_pi
    T0 = 1.2345
    E_t = np.where(t < 2.5, nom.E_pi * t / T0, nom.E_pi * (2.5 / T0 - 2.0 * (t - 2.5)))
    pu = np.sqrt(np.maximum(E_t, 0.0) / nom.a)
    s = summarize(t, np.zeros_like(t), np.full_like(t, -0.7), pu, None, D)
    assert s["first_exit_s"] == pytest.approx(T0, abs=1e-6)
    assert s["final_departure_s"] == pytest.approx(T0, abs=1e-6)
    t_down = 2.5 + (2.5 / T0 - 1.0) / 2.0
    assert s["final_entry_s"] == pytest.approx(t_down, abs=1e-6)
    assert s["rotation_onset_s"] is None and s["pu_at_onset"] is None
    assert s["max_abs_tau"] is None and s["max_abs_qa"] == pytest.approx(0.7)
    assert s["E_pi"] == pytest.approx(nom.E_pi)


def test_summary_peaks_of_oscillation():
    A, w = 1.1, 5.0
    t = np.arange(0.0, 12.0, 0.001)
    q = A * np.cos(w * t)
    p = -A * w * np.sin(w * t) * 0.01
    s = summarize(t, q, np.zeros_like(t), p, np.zeros_like(t), D, decisions=[{"t": np.float64(1.0), "mode": "inject"}])
    assert len(s["last_peaks_abs_qu"]) == 5
    assert np.allclose(s["last_peaks_abs_qu"], A, atol=1e-6)
    peak_times = math.pi * np.arange(1, 40) / w
    assert s["last_peaks_t"] == pytest.approx(list(peak_times[peak_times < 12.0][-5:]), abs=1e-6)
    assert s["rotation_onset_s"] is None
    assert s["decisions"] == [{"t": 1.0, "mode": "inject"}]
    json.dumps(s)


@pytest.mark.slow
def test_plots_write_pngs(tmp_path):
    t = np.arange(0.0, 20.0, 0.01)
    q = 0.2 * t * np.sin(3 * t) + np.where(t > 15, 2.0 * (t - 15) ** 2, 0.0)
    p = 0.02 * t * np.cos(3 * t) * 0.5 + 0.01
    f1 = phase_portrait(tmp_path / "pp.png", t, q, p, D, decisions=[{"q_u": 0.5, "p_u": 0.0}],
                        regulated_mask=t > 10, title="synthetic")
    f2 = time_plots(tmp_path / "tp.png", t, {"q_u": q, "p_u": p}, title="synthetic")
    for f in (f1, f2):
        assert f.exists() and f.stat().st_size > 5000
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
