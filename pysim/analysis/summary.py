"""Post-processing: nominal-pendulum energy (paper eq. 19, generalised) and run summaries.

All event times are linearly interpolated inside the sample step: at 500 Hz a
rounded time is off by up to 2 ms, which is larger than the differences the
regression benchmarks look for.  Inputs may be wrapped or unwrapped angles;
q_u is always unwrapped first so that crossings of +-pi are rotations and not
chart jumps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from pysim.acrobot.dynamics import AcrobotParams


@dataclass(frozen=True)
class NominalEnergy:
    """Legs-straight (I = 0) pendulum energy E(q_u, p_u) = a p_u^2 + b (1 - cos q_u).

    a = 1/(2 m11(q_a=0)) and b = g (m_a (l_u + l_ca) + m_u l_cu).  For Table I
    this gives a ~ 36.43 and b ~ 0.5997.  The paper prints 396.5501 for the p_u^2
    coefficient; that value disagrees with the physics and with the paper's own
    statement that E_pi crosses the p_u axis near |p_u| ~ 0.18 (396.55 would put
    the crossing at 0.055).  We use the value computed from Table I.
    """

    a: float
    b: float

    def E(self, q_u: Any, p_u: Any) -> Any:
        """Nominal energy; works on floats and arrays."""
        return self.a * np.square(p_u) + self.b * (1.0 - np.cos(q_u))

    @property
    def E_pi(self) -> float:
        """Energy of the upright equilibrium (pi, 0): the oscillation/rotation boundary."""
        return 2.0 * self.b

    @property
    def pu_at_E_pi(self) -> float:
        """|p_u| where the E_pi level set crosses the p_u axis (q_u = 0)."""
        return math.sqrt(self.E_pi / self.a)

    def level_set_pu(self, q_u: Any, level: float | None = None) -> Any:
        """Upper branch p_u(q_u) >= 0 of a level set (NaN where it does not exist)."""
        lev = self.E_pi if level is None else level
        rad = (lev - self.b * (1.0 - np.cos(q_u))) / self.a
        return np.sqrt(np.where(rad >= 0.0, rad, np.nan))


def nominal_energy(params: AcrobotParams | Mapping[str, float]) -> NominalEnergy:
    """Nominal pendulum of the general acrobot with q_a = 0 (paper Sec. V)."""
    P = params if isinstance(params, AcrobotParams) else AcrobotParams.from_mapping(params)
    m11_0 = P.k0 + 2.0 * P.k1
    return NominalEnergy(a=1.0 / (2.0 * m11_0), b=P.gu + P.ga)


def wrap(x: Any) -> Any:
    """Wrap to (-pi, pi] (vectorised twin of supervisor.wrap_angle)."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)


def crossings(t: np.ndarray, x: np.ndarray, level: float = 0.0, period: float | None = None,
              direction: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interpolated crossings of x through level (+ n*period if periodic).

    Returns (times, step index k of the crossing between samples k and k+1,
    fraction s in (0, 1]).  direction: +1 upward only, -1 downward only, 0 both.
    Half-open intervals mean a sample exactly on a level counts once.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        empty = np.zeros(0)
        return empty, np.zeros(0, dtype=int), empty
    a, b = x[:-1], x[1:]
    if period is None:
        up = (a < level) & (b >= level)
        dn = (a > level) & (b <= level)
        L = np.full(a.shape, float(level))
    else:
        fa, fb = np.floor((a - level) / period), np.floor((b - level) / period)
        ca, cb = np.ceil((a - level) / period), np.ceil((b - level) / period)
        up = (b > a) & (fb > fa)
        dn = (b < a) & (ca > cb)
        L = np.where(b > a, level + fb * period, level + cb * period)
    mask = (up if direction > 0 else dn if direction < 0 else up | dn)
    k = np.nonzero(mask)[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (L[k] - a[k]) / (b[k] - a[k])
    times = t[k] + s * (t[k + 1] - t[k])
    return times, k, s


def _interp_at(y: np.ndarray, k: np.ndarray, s: np.ndarray) -> np.ndarray:
    return y[k] + s * (y[k + 1] - y[k])


def _f(x: Any) -> float | None:
    """JSON-safe float (None for NaN/inf/None)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _f(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    return obj


def summarize(t: Sequence[float], q_u: Sequence[float], q_a: Sequence[float], p_u: Sequence[float],
              tau: Sequence[float] | None, params: AcrobotParams | Mapping[str, float],
              decisions: list[dict] | None = None, n_last: int = 5) -> dict[str, Any]:
    """Summary of one run (the content of summary.json); every value JSON-serialisable.

    Energies are the *nominal* energy E(q_u, p_u) of the paper's phase portraits,
    not the total mechanical energy, because the E_pi boundary is defined on it.
    ``tau`` may be None (setpoint-mode runs record no torque).
    """
    t = np.asarray(t, dtype=float)
    qu = np.unwrap(np.asarray(q_u, dtype=float))
    qa = np.asarray(q_a, dtype=float)
    pu = np.asarray(p_u, dtype=float)
    nom = nominal_energy(params)
    E = nom.E(qu, pu)
    E_pi = nom.E_pi

    t_rot, _, _ = crossings(t, qu, level=np.pi, period=2.0 * np.pi)
    onset = float(t_rot[0]) if t_rot.size else None

    t_up, _, _ = crossings(t, E, level=E_pi, direction=+1)
    t_dn, _, _ = crossings(t, E, level=E_pi, direction=-1)
    if E.size and E[0] > E_pi:
        first_exit = float(t[0])
    else:
        first_exit = float(t_up[0]) if t_up.size else None
    final_departure = float(t_up[-1]) if t_up.size else None
    final_entry = float(t_dn[-1]) if t_dn.size else None

    t_q0, k_q0, s_q0 = crossings(t, qu, level=0.0, period=2.0 * np.pi)
    pu_q0 = np.abs(_interp_at(pu, k_q0, s_q0))
    pu_at_onset = None
    if onset is not None:
        before = np.nonzero(t_q0 <= onset)[0]
        if before.size:
            pu_at_onset = float(pu_q0[before[-1]])

    t_p0, k_p0, s_p0 = crossings(t, pu, level=0.0)
    peaks = np.abs(wrap(_interp_at(qu, k_p0, s_p0)))

    out: dict[str, Any] = {
        "rotation_onset_s": onset,
        "first_exit_s": first_exit,
        "final_departure_s": final_departure,
        "final_entry_s": final_entry,
        "exit_times_s": t_up.tolist(),
        "n_rotations": int(t_rot.size),
        "pu_at_onset": pu_at_onset,
        "max_abs_tau": None if tau is None else _f(np.max(np.abs(np.asarray(tau, dtype=float)))),
        "max_abs_qa": _f(np.max(np.abs(qa))) if qa.size else None,
        "E_final": _f(E[-1]) if E.size else None,
        "E_pi": E_pi,
        "nominal_a": nom.a,
        "nominal_b": nom.b,
        "pu_at_E_pi": nom.pu_at_E_pi,
        "last_peaks_abs_qu": peaks[-n_last:].tolist(),
        "last_peaks_t": t_p0[-n_last:].tolist(),
        "last_abs_pu_at_qu0": pu_q0[-n_last:].tolist(),
        "last_qu0_t": t_q0[-n_last:].tolist(),
    }
    if decisions is not None:
        out["decisions"] = list(decisions)
    return _jsonable(out)
