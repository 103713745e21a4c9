"""Phase portraits: straight-leg mask from a decision log, target level sets, PNG output."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pysim.acrobot.dynamics import AcrobotParams
from pysim.acrobot.energy import nominal_energy
from pysim.acrobot.plots import decision_log, level_curve, mode_mask, phase_portrait, target_levels

PARAMS = AcrobotParams.table_one()
NOM = nominal_energy(PARAMS)


def _d(t: float, mode: str, **kw) -> dict:
    return {"block": "supervisor", "t": t, "q_u": 0.0, "p_u": 0.0, "mode": mode, **kw}


def test_straight_mask_from_decision_log():
    t = np.arange(11) * 0.1
    log = [
        _d(0.05, "inject"),
        _d(t[7], "straight"),          # exactly on a sample: that sample is already straight
        _d(0.25, "straight"),
        _d(0.45, "dissipate"),
        {"block": "other", "t": 0.5},  # not a decision (no mode/q_u/p_u): ignored
        _d(0.95, "inject"),
    ]  # deliberately out of time order
    expected = np.array([0, 0, 0, 1, 1, 0, 0, 1, 1, 1, 0], dtype=bool)
    m = mode_mask(t, log)
    assert m.dtype == bool
    np.testing.assert_array_equal(m, expected)
    assert [d["t"] for d in decision_log(log)] == [0.05, 0.25, 0.45, t[7], 0.95]
    np.testing.assert_array_equal(mode_mask(t, log, mode="inject"),
                                  np.array([0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 1], dtype=bool))
    np.testing.assert_array_equal(mode_mask(t, []), np.zeros(11, dtype=bool))


def test_target_levels_and_level_curves():
    a, b = NOM.a, NOM.b
    E_des, E_lo, E_hi = target_levels(PARAMS, {"q_des": math.pi / 2, "delta": 0.05})
    assert E_des == pytest.approx(b, rel=1e-14)  # E(pi/2, 0) = b (1 - cos pi/2)
    assert E_lo == pytest.approx(b * (1 - math.cos(0.95 * math.pi / 2)), rel=1e-14)
    assert E_hi == pytest.approx(b * (1 - math.cos(1.05 * math.pi / 2)), rel=1e-14)
    R = target_levels(NOM, {"p_des": 0.19, "delta": 0.02})
    assert R == pytest.approx((a * 0.19**2, a * (0.98 * 0.19) ** 2, a * (1.02 * 0.19) ** 2), rel=1e-14)
    assert NOM.level_set_pu(0.0, R[0]) == pytest.approx(0.19, rel=1e-14)
    with pytest.raises(ValueError, match="q_des"):
        target_levels(PARAMS, {"delta": 0.1})

    # oscillation: one closed oval through (+-q_des, 0), every point on the level set
    q, p = level_curve(NOM, E_des)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(p))
    assert q.min() == pytest.approx(-math.pi / 2, abs=1e-12) and q.max() == pytest.approx(math.pi / 2, abs=1e-12)
    assert p.max() == pytest.approx(math.sqrt(b / a), rel=1e-6) and p.min() == pytest.approx(-math.sqrt(b / a), rel=1e-6)
    np.testing.assert_allclose(NOM.E(q, p), E_des, rtol=1e-12, atol=1e-15)
    # rotation: two branches over the whole chart, separated by NaN
    q, p = level_curve(NOM, R[0])
    ok = np.isfinite(q)
    assert np.count_nonzero(~ok) == 1
    assert np.nanmin(q) == -math.pi and np.nanmax(q) == math.pi
    np.testing.assert_allclose(NOM.E(q[ok], p[ok]), R[0], rtol=1e-12)
    assert np.nanmax(p) == pytest.approx(0.19) and np.nanmin(p) == pytest.approx(-0.19)


def _is_png(path) -> bool:
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"


def test_phase_portrait_supervised_png(tmp_path):
    t = np.linspace(0.0, 4.0, 801)
    q_des = math.pi / 2
    amp = q_des * (0.5 + 0.5 * np.minimum(t / 2.0, 1.0))  # grows to q_des, then holds
    q = amp * np.cos(2 * math.pi * t / 1.2)
    p = -np.sqrt(NOM.b / NOM.a) * (amp / q_des) * np.sin(2 * math.pi * t / 1.2)
    log = [_d(0.0, "inject", q_u=q[0], p_u=p[0])]
    for k in np.nonzero(np.diff(np.sign(p)) != 0)[0]:
        log.append(_d(float(t[k]), "straight" if t[k] > 2.0 else "inject", q_u=float(q[k]), p_u=0.0))
    out = phase_portrait(tmp_path / "sup" / "pp.png", t, q, p, PARAMS, decisions=log,
                         target={"q_des": q_des, "delta": 0.05}, title="synthetic")
    assert out.exists() and _is_png(out)
    out2 = phase_portrait(tmp_path / "rot.png", t, q, p, PARAMS, decisions=log,
                          target={"p_des": 0.19, "delta": 0.02})
    assert _is_png(out2)


def test_phase_portrait_unsupervised_png(tmp_path):
    t = np.linspace(0.0, 6.0, 1201)
    q = 0.3 * t * np.sin(2 * math.pi * t / 1.2) + 0.2 * t**2  # grows past pi: exits E_pi, rotates
    p = np.gradient(q, t) * 0.01
    out = phase_portrait(tmp_path / "pp.png", t, q, p, PARAMS.as_dict(), decisions=[])
    assert _is_png(out)
