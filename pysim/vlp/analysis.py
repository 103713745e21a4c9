"""[analysis] processor of the VLP runs: E_avg of Theorem 2 over time, its slope, the time to rotation.

E_avg(q, p) = p^2 / (2 m l_avg^2) + m g l_avg (1 - cos q) is the thesis' anti-Lyapunov function: the energy of
the pendulum *at the average length*, a function of the state only, so it can be evaluated on any trace.
Rotation energy: E_avg = 2 m g l_avg, the separatrix of the average-length pendulum.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def e_avg(q: np.ndarray, p: np.ndarray, m: float, g: float, l_avg: float) -> np.ndarray:
    return p ** 2 / (2.0 * m * l_avg ** 2) + m * g * l_avg * (1.0 - np.cos(q))


def e_avg_rate(q: np.ndarray, p: np.ndarray, l: np.ndarray, g: float, l_avg: float) -> np.ndarray:
    """dE_avg/dt = -g sin(q) p (l^3 - l_avg^3) / (l_avg^2 l^2) (thesis, proof of Theorem 2), at the actual l."""
    return -g * np.sin(q) * p * (l ** 3 - l_avg ** 3) / (l_avg ** 2 * l ** 2)


class VLPAnalysis:
    signals_required: tuple[str, ...] = ("q", "p")
    signals_optional: tuple[str, ...] = ("l",)

    def __init__(self, l_avg: float = 1.0) -> None:
        self.l_avg = float(l_avg)

    def summarize(self, run) -> dict[str, Any]:
        m, g = run.parameters.get("m", 1.0), run.parameters.get("g", 9.81)
        q, p, t = run.signals["q"], run.signals["p"], run.t
        E = e_avg(q, p, m, g, self.l_avg)
        rate = np.diff(E) / np.diff(t)
        E_rot = 2.0 * m * g * self.l_avg
        above = np.nonzero(E >= E_rot)[0]
        drop = np.maximum.accumulate(E) - E
        out: dict[str, Any] = {
            "E_avg_start": float(E[0]),
            "E_avg_end": float(E[-1]),
            "E_avg_max": float(np.max(E)),
            "min_dE_avg_dt": float(np.min(rate)) if rate.size else None,
            "max_dE_avg_dt": float(np.max(rate)) if rate.size else None,
            "E_rotation": E_rot,
            "t_rotation": float(t[above[0]]) if above.size else None,
            # the largest fall of E_avg below its running maximum: 0 for a non-decreasing E_avg
            "E_avg_max_drop": float(np.max(drop)),
            "E_avg_max_drop_relative": float(np.max(drop / np.maximum(np.maximum.accumulate(E), 1e-300))),
        }
        if "l" in run.signals:
            out["min_dE_avg_dt_model"] = float(np.min(e_avg_rate(q, p, run.signals["l"], g, self.l_avg)))
        return out

    def plot(self, run, out_dir: Path, title: str) -> list[Path]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        m, g = run.parameters.get("m", 1.0), run.parameters.get("g", 9.81)
        q, p = run.signals["q"], run.signals["p"]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        axes[0].plot(np.arctan2(np.sin(q), np.cos(q)), p, lw=0.6, label="run")
        # the rotation-energy level E_avg = 2 m g l_avg: p = +-2 m l_avg^1.5 sqrt(g) cos(q/2), the separatrix
        qs = np.linspace(-np.pi, np.pi, 401)
        p_sep = 2.0 * m * self.l_avg ** 1.5 * np.sqrt(g) * np.cos(qs / 2.0)
        axes[0].plot(qs, p_sep, "k--", lw=1.0, label="rotation energy (E_avg = 2 m g l_avg)")
        axes[0].plot(qs, -p_sep, "k--", lw=1.0)
        axes[0].legend(fontsize=8)
        axes[0].set_xlabel("q [rad]")
        axes[0].set_ylabel("p [kg m2/s]")
        axes[0].set_title("phase portrait")
        axes[1].plot(run.t, e_avg(q, p, m, g, self.l_avg))
        axes[1].axhline(2 * m * g * self.l_avg, ls="--", c="k", lw=0.8, label="rotation")
        axes[1].set_xlabel("t [s]")
        axes[1].set_ylabel("E_avg [J]")
        axes[1].legend()
        fig.suptitle(title)
        fig.tight_layout()
        path = Path(out_dir) / "vlp.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return [path]
