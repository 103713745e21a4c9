"""Time plots of any run's recorded signals (PNG, Agg backend: batch runs and CI have no display)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def time_plots(path: str | Path, t: Sequence[float], signals: Mapping[str, Sequence[float]],
               title: str = "") -> Path:
    """One stacked subplot per signal, shared time axis."""
    path = Path(path)
    t = np.asarray(t, dtype=float)
    n = max(len(signals), 1)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.8 * n + 0.6), sharex=True, squeeze=False)
    for ax, (name, sig) in zip(axes[:, 0], signals.items(), strict=False):  # no signals: one empty axis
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
