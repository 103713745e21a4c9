"""Phase portraits in the style of the VNHC paper (Figs. 5-9).

Agg backend: figures are produced by batch runs and CI without a display.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pysim.acrobot.dynamics import AcrobotParams
from pysim.acrobot.energy import NominalEnergy, nominal_energy
from pysim.signals.crossings import crossings, wrap


def _break_wraps(q: np.ndarray, *ys: np.ndarray) -> tuple[np.ndarray, ...]:
    """Insert NaN where the wrapped angle jumps, so no line crosses the plot."""
    jumps = np.nonzero(np.abs(np.diff(q)) > np.pi)[0] + 1
    return tuple(np.insert(np.asarray(a, dtype=float), jumps, np.nan) for a in (q, *ys))


PI_TICKS = ([-np.pi, -np.pi / 2, 0.0, np.pi / 2, np.pi], [r"$-\pi$", r"$-\pi/2$", "0", r"$\pi/2$", r"$\pi$"])


def decision_log(events: Sequence[Mapping[str, Any]] | None) -> list[Mapping[str, Any]]:
    """The supervisor decisions among a run's events: entries with t, mode, q_u and p_u, in time order."""
    keys = ("t", "mode", "q_u", "p_u")
    return sorted((e for e in events or () if all(k in e for k in keys)), key=lambda e: float(e["t"]))


def mode_mask(t: Sequence[float], decisions: Sequence[Mapping[str, Any]], mode: str = "straight") -> np.ndarray:
    """True at the samples where ``mode`` is in force: from a decision for it up to the next decision.

    A decision at time t_d applies to every sample with t_d <= t < t_next
    (samples before the first decision are False).  This is the rule the
    supervisor follows up to its one-sample causality delay (see
    :mod:`pysim.acrobot.supervisor`), which is invisible at plot scale.
    """
    t = np.asarray(t, dtype=float)
    log = decision_log(decisions)
    if not log:
        return np.zeros(t.shape, dtype=bool)
    td = np.array([float(d["t"]) for d in log])
    is_mode = np.array([d["mode"] == mode for d in log] + [False])  # index -1 -> before the first decision
    return is_mode[np.searchsorted(td, t, side="right") - 1]


def target_levels(params: AcrobotParams | Mapping[str, float] | NominalEnergy,
                  target: Mapping[str, float]) -> tuple[float, float, float]:
    """Nominal energies (desired, lower band, upper band) of a regulation target.

    Oscillation ``{"q_des", "delta"}``: E(q_des, 0) and E((1 -+ delta) q_des, 0).
    Rotation ``{"p_des", "delta"}``: E(0, p_des) and E(0, (1 -+ delta) p_des).
    """
    nom = params if isinstance(params, NominalEnergy) else nominal_energy(params)
    delta = float(target["delta"])
    if "q_des" in target:
        q = float(target["q_des"])
        return tuple(float(nom.E(x, 0.0)) for x in (q, (1.0 - delta) * q, (1.0 + delta) * q))
    if "p_des" in target:
        pd = float(target["p_des"])
        return tuple(float(nom.E(0.0, x)) for x in (pd, (1.0 - delta) * pd, (1.0 + delta) * pd))
    raise ValueError(f"target {dict(target)!r} needs q_des (oscillation) or p_des (rotation), and delta")


def level_curve(nom: NominalEnergy, level: float, n: int = 721) -> tuple[np.ndarray, np.ndarray]:
    """(q_u, p_u) of the level set E = level in the chart (-pi, pi], NaN-separated branches.

    Below E_pi the set is one closed oval through its turning points
    (+-q_max, 0); at or above E_pi it is the upper and the lower branch over
    the whole chart.
    """
    if level < nom.E_pi:
        q_max = float(np.arccos(1.0 - level / nom.b))
        q = q_max * np.sin(np.linspace(-np.pi / 2, np.pi / 2, n))  # dense near the turning points
        p = np.nan_to_num(nom.level_set_pu(q, level))  # exactly 0 at +-q_max; guard rounding
        return np.concatenate([q, q[::-1]]), np.concatenate([p, -p[::-1]])
    q = np.linspace(-np.pi, np.pi, n)
    p = nom.level_set_pu(q, level)
    return np.concatenate([q, [np.nan], q]), np.concatenate([p, [np.nan], -p])


def _target_label(target: Mapping[str, float]) -> str:
    if "q_des" in target:
        q = float(target["q_des"]) / np.pi
        return rf"$q_{{des}}$ = {q:.3g}$\pi$, $\delta$ = {float(target['delta']):g}"
    return rf"$p_{{des}}$ = {float(target['p_des']):g}, $\delta$ = {float(target['delta']):g}"


def phase_portrait(path: str | Path, t: Sequence[float], q_u: Sequence[float], p_u: Sequence[float],
                   params: AcrobotParams | Mapping[str, float], decisions: list[dict] | None = None,
                   regulated_mask: Sequence[bool] | None = None, target: Mapping[str, float] | None = None,
                   title: str = "") -> Path:
    """(q_u wrapped, p_u) orbit with the E_pi level set, in the style of the paper's Figs. 5-9.

    Supervised run (``decisions`` holds supervisor decisions, i.e. entries
    with t, mode, q_u, p_u; other events are ignored), Figs. 8-9: a black
    star at every decision (on the orbit, at the decision time), the orbit red where the legs are straight
    (``regulated_mask``, by default :func:`mode_mask` of the decisions), E_pi
    in grey and, with ``target`` (``{"q_des", "delta"}`` or ``{"p_des",
    "delta"}``, see :func:`target_levels`), the desired orbit solid black and
    the hysteresis band dashed black.

    Unsupervised run, Figs. 5 and 7: E_pi in black, black stars at every exit
    from the E_pi sublevel set and a red star at the final departure (or,
    when the run ends inside E_pi after a final entry as in Fig. 7, every
    entry and the final entry).
    """
    path = Path(path)
    t = np.asarray(t, dtype=float)
    qu_unw = np.unwrap(np.asarray(q_u, dtype=float))
    pu = np.asarray(p_u, dtype=float)
    qw = wrap(qu_unw)
    nom = nominal_energy(params)
    log = decision_log(decisions)
    supervised = bool(log) or regulated_mask is not None

    fig, ax = plt.subplots(figsize=(8.4, 5))
    x, y = _break_wraps(qw, pu)
    ax.plot(x, y, color="tab:blue", lw=0.8, label="orbit")
    qq = np.linspace(-np.pi, np.pi, 721)
    pp = nom.level_set_pu(qq)
    epi_style = dict(color="0.6", lw=1.2) if supervised else dict(color="k", lw=1.5)
    ax.plot(qq, pp, label=r"$E_\pi$", **epi_style)
    ax.plot(qq, -pp, **epi_style)

    if supervised:
        if target:
            E_des, E_lo, E_hi = target_levels(nom, target)
            # drawn over the (wider) red contour so that both stay visible where they coincide
            ax.plot(*level_curve(nom, E_des), "k-", lw=1.0, zorder=4, label="desired orbit")
            ax.plot(*level_curve(nom, E_lo), "k--", lw=0.8, zorder=4, label=r"hysteresis $\pm\delta$")
            ax.plot(*level_curve(nom, E_hi), "k--", lw=0.8, zorder=4)
        m = mode_mask(t, log) if regulated_mask is None else np.asarray(regulated_mask, dtype=bool)
        if np.any(m):
            # widen each run by one sample so the red contour reaches the stars that bound it
            draw = m.copy()
            draw[:-1] |= m[1:]
            draw[1:] |= m[:-1]
            xr, yr = _break_wraps(np.where(draw, qw, np.nan), np.where(draw, pu, np.nan))
            ax.plot(xr, yr, color="red", lw=2.4, zorder=3, label="legs straight")
        if log:
            # stars on the plotted orbit at the decision times (the logged q_u, p_u are the
            # supervisor's inputs, which equal the orbit except where its inputs were stale)
            td = np.array([float(d["t"]) for d in log])
            ax.plot(wrap(np.interp(td, t, qu_unw)), np.interp(td, t, pu), "k*", ms=7, ls="none", zorder=5,
                    clip_on=False, label="decision")
    else:
        E = nom.E(qu_unw, pu)
        # Fig. 5 (injection) stars the exits and the final departure; Fig. 7
        # (dissipation) stars the entries and the final entry.  One rule covers
        # both: star the crossings in the direction of the final crossing.
        t_all, _, _ = crossings(t, E, level=nom.E_pi)
        if t_all.size:
            t_up, _, _ = crossings(t, E, level=nom.E_pi, direction=+1)
            final_up = t_up.size > 0 and t_up[-1] == t_all[-1]
            _, k, s = crossings(t, E, level=nom.E_pi, direction=+1 if final_up else -1)
            xs = wrap(qu_unw[k] + s * (qu_unw[k + 1] - qu_unw[k]))
            ys = pu[k] + s * (pu[k + 1] - pu[k])
            what = ("exit $E_\\pi$", "final departure") if final_up else ("enter $E_\\pi$", "final entry")
            ax.plot(xs[:-1], ys[:-1], "k*", ms=9, ls="none", label=what[0])
            ax.plot(xs[-1:], ys[-1:], "r*", ms=13, ls="none", label=what[1])

    ax.set_xlim(-np.pi, np.pi)
    ax.set_xticks(*PI_TICKS)
    ax.set_xlabel(r"$q_u$ [rad]")
    ax.set_ylabel(r"$p_u$ [kg m$^2$/s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)
    if target and supervised:
        title = f"{title}: {_target_label(target)}" if title else _target_label(target)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
