"""PNG figures in the style of the VNHC paper (Figs. 5-9) and simple time plots.

Agg backend: figures are produced by batch runs and CI without a display.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pysim.acrobot_dynamics import AcrobotParams  # noqa: E402
from pysim.analysis import crossings, nominal_energy, wrap  # noqa: E402


def _break_wraps(q: np.ndarray, *ys: np.ndarray) -> tuple[np.ndarray, ...]:
    """Insert NaN where the wrapped angle jumps, so no line crosses the plot."""
    jumps = np.nonzero(np.abs(np.diff(q)) > np.pi)[0] + 1
    return tuple(np.insert(np.asarray(a, dtype=float), jumps, np.nan) for a in (q, *ys))


def phase_portrait(path: str | Path, t: Sequence[float], q_u: Sequence[float], p_u: Sequence[float],
                   params: AcrobotParams | Mapping[str, float], decisions: list[dict] | None = None,
                   regulated_mask: Sequence[bool] | None = None, title: str = "") -> Path:
    """(q_u wrapped, p_u) orbit with the E_pi level set, exits and decisions marked.

    Black stars: every exit from the E_pi sublevel set and a red star at the
    final departure (or, when the run ends inside E_pi after a final entry as
    in the paper's Fig. 7, every entry and the final entry); diamonds: supervisor decisions; red line: samples flagged in
    regulated_mask (straight-leg parts of a supervised run).
    """
    path = Path(path)
    t = np.asarray(t, dtype=float)
    qu_unw = np.unwrap(np.asarray(q_u, dtype=float))
    pu = np.asarray(p_u, dtype=float)
    qw = wrap(qu_unw)
    nom = nominal_energy(params)

    fig, ax = plt.subplots(figsize=(7, 5))
    x, y = _break_wraps(qw, pu)
    ax.plot(x, y, color="tab:blue", lw=0.8, label="orbit")
    if regulated_mask is not None:
        m = np.asarray(regulated_mask, dtype=bool)
        xr, yr = np.where(m, qw, np.nan), np.where(m, pu, np.nan)
        xr, yr = _break_wraps(xr, yr) if np.any(m) else (xr, yr)
        ax.plot(xr, yr, color="red", lw=1.2, label="legs straight")
    qq = np.linspace(-np.pi, np.pi, 721)
    pp = nom.level_set_pu(qq)
    ax.plot(qq, pp, "k-", lw=1.5, label=r"$E_\pi$")
    ax.plot(qq, -pp, "k-", lw=1.5)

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
    if decisions:
        dq = np.array([d["q_u"] for d in decisions], dtype=float)
        dp = np.array([d["p_u"] for d in decisions], dtype=float)
        ax.plot(wrap(dq), dp, "D", color="darkorange", ms=5, mfc="none", ls="none", label="decision")

    ax.set_xlim(-np.pi, np.pi)
    ax.set_xticks([-np.pi, -np.pi / 2, 0, np.pi / 2, np.pi])
    ax.set_xticklabels([r"$-\pi$", r"$-\pi/2$", "0", r"$\pi/2$", r"$\pi$"])
    ax.set_xlabel(r"$q_u$ [rad]")
    ax.set_ylabel(r"$p_u$ [kg m$^2$/s]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def time_plots(path: str | Path, t: Sequence[float], signals: Mapping[str, Sequence[float]],
               title: str = "") -> Path:
    """One stacked subplot per signal, shared time axis."""
    path = Path(path)
    t = np.asarray(t, dtype=float)
    n = max(len(signals), 1)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.8 * n + 0.6), sharex=True, squeeze=False)
    for ax, (name, sig) in zip(axes[:, 0], signals.items()):
        ax.plot(t, np.asarray(sig, dtype=float), lw=0.8)
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
