"""Signal tools any plant family's analysis uses: angle wrapping and interpolated crossings.

Event times are linearly interpolated inside the sample step: at 500 Hz a rounded time is off
by up to 2 ms, which is larger than the differences the regression benchmarks look for.
"""

from __future__ import annotations

from typing import Any

import numpy as np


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


def interp_at(y: np.ndarray, k: np.ndarray, s: np.ndarray) -> np.ndarray:
    return y[k] + s * (y[k + 1] - y[k])
