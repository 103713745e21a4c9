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
from pysim.signals.crossings import crossings, unwrap, wrap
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


def crossings_per_pair(t, x, level=0.0, period=None, direction=0):
    """The specification crossings() must equal bit for bit: every quantity formed per sample pair."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    a, b = x[:-1], x[1:]
    if period is None:
        up, dn = (a < level) & (b >= level), (a > level) & (b <= level)
        L = np.full(a.shape, float(level))
    else:
        fa, fb = np.floor((a - level) / period), np.floor((b - level) / period)
        ca, cb = np.ceil((a - level) / period), np.ceil((b - level) / period)
        up, dn = (b > a) & (fb > fa), (b < a) & (ca > cb)
        L = np.where(b > a, level + fb * period, level + cb * period)
    k = np.nonzero(up if direction > 0 else dn if direction < 0 else up | dn)[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (L[k] - a[k]) / (b[k] - a[k])
    return t[k] + s * (t[k + 1] - t[k]), k, s


def same_bits(x, y):
    x, y = np.asarray(x), np.asarray(y)
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


def awkward_signals():
    """Signals that hit the levels exactly, sit on them, jump, carry -0.0, inf and NaN, and are
    strided like a trace column."""
    rng = np.random.default_rng(21)
    t = np.arange(3001) * 0.002
    walk = np.cumsum(rng.normal(0.0, 0.3, t.size))
    on_grid = np.round(rng.normal(0.0, 4.0, t.size) / (np.pi / 2)) * (np.pi / 2)  # exactly 0, +-pi, +-2pi ...
    flat = np.repeat([0.0, -0.0, np.pi, np.pi, -np.pi, 1.0, 0.0], 5)
    odd = np.array([0.0, np.inf, -np.inf, np.nan, 1.0, -1.0, np.nan, 3.5, -0.0, 7.0])
    trace = np.stack([walk, 12.0 * np.sin(t)], axis=1)
    return [(t, walk), (t, 7.0 * np.sin(3.0 * t)), (t, on_grid), (t[:flat.size], flat), (t[:odd.size], odd),
            (t, trace[:, 0]), (t, trace[:, 1]), (t[:1], walk[:1])]


@pytest.mark.parametrize("level, period", [(0.0, None), (np.pi, None), (0.0, 2 * np.pi), (np.pi, 2 * np.pi),
                                           (0.25, 1.0)])
@pytest.mark.parametrize("direction", [0, 1, -1])
def test_crossings_equal_the_per_pair_formulation_bit_for_bit(level, period, direction):
    for t, x in awkward_signals():
        got = crossings(t, x, level=level, period=period, direction=direction)
        if x.size < 2:
            assert all(g.size == 0 for g in got)
            continue
        want = crossings_per_pair(t, x, level=level, period=period, direction=direction)
        assert all(same_bits(g, w) for g, w in zip(got, want, strict=True)), (level, period, direction, x[:8])


def test_unwrap_equals_numpy_bit_for_bit():
    rng = np.random.default_rng(4)
    smooth = np.cumsum(rng.normal(0.0, 0.1, 5000))  # no jump of pi: the short cut
    smooth[[0, 7, 100]] = -0.0  # whose sign np.unwrap's zero correction drops (but not at x[0])
    cases = [smooth, wrap(smooth * 10.0), np.array([1.0, np.nan, 2.0]), np.array([0.0, np.pi, 0.0]),
             np.array([-0.0]), np.array([]), np.array([3.0, -3.0]), np.stack([smooth, smooth], axis=1)[:, 1]]
    for x in cases:
        assert same_bits(unwrap(x), np.unwrap(np.asarray(x, dtype=float))), x[:5]
    assert np.signbit(unwrap(smooth)[0]) and not np.signbit(unwrap(smooth)[7])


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
