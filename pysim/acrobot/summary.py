"""The acrobot run summary (summary.json): rotation onset, E_pi crossings, peaks, momenta.

All event times are linearly interpolated inside the sample step: at 500 Hz a
rounded time is off by up to 2 ms, which is larger than the differences the
regression benchmarks look for.  Inputs may be wrapped or unwrapped angles;
q_u is always unwrapped first so that crossings of +-pi are rotations and not
chart jumps.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pysim.acrobot.dynamics import AcrobotParams
from pysim.acrobot.energy import nominal_energy
from pysim.cosim.processors import jsonable
from pysim.signals.crossings import crossings, interp_at, unwrap, wrap


def _f(x: Any) -> float | None:
    """JSON-safe float (None for NaN/inf/None)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def summarize(t: Sequence[float], q_u: Sequence[float], q_a: Sequence[float], p_u: Sequence[float],
              tau: Sequence[float] | None, params: AcrobotParams | Mapping[str, float],
              decisions: list[dict] | None = None, n_last: int = 5) -> dict[str, Any]:
    """Summary of one run (the content of summary.json); every value JSON-serialisable.

    Energies are the *nominal* energy E(q_u, p_u) of the paper's phase portraits,
    not the total mechanical energy, because the E_pi boundary is defined on it.
    ``tau`` may be None (setpoint-mode runs record no torque).
    """
    t = np.asarray(t, dtype=float)
    qu = unwrap(q_u)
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
    pu_q0 = np.abs(interp_at(pu, k_q0, s_q0))
    pu_at_onset = None
    if onset is not None:
        before = np.nonzero(t_q0 <= onset)[0]
        if before.size:
            pu_at_onset = float(pu_q0[before[-1]])

    t_p0, k_p0, s_p0 = crossings(t, pu, level=0.0)
    peaks = np.abs(wrap(interp_at(qu, k_p0, s_p0)))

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
    return jsonable(out)
