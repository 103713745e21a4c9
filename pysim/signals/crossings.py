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


def unwrap(x: Any) -> np.ndarray:
    """``np.unwrap`` of a 1-D signal, bit for bit, with a short cut for the usual case.

    Why: a 50 s run at 2 ms has 25,000 samples and usually no jump of pi or more between two of
    them (the engine records unwrapped states); then ``np.unwrap`` corrects nothing, and its ten
    passes over the signal cost 0.6 ms of a batch run's ~1 ms summary (measured).  Without a jump
    its result is ``x[0]`` followed by ``x[1:] + 0.0`` (its zero correction added: -0.0 becomes
    0.0), which is what is returned; anything else goes to ``np.unwrap`` itself."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1 and x.size > 1 and (np.abs(np.diff(x)) < np.pi).all():
        out = np.empty_like(x)
        out[0] = x[0]
        np.add(x[1:], 0.0, out=out[1:])
        return out
    return np.unwrap(x)


def crossings(t: np.ndarray, x: np.ndarray, level: float = 0.0, period: float | None = None,
              direction: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interpolated crossings of x through level (+ n*period if periodic).

    Returns (times, step index k of the crossing between samples k and k+1,
    fraction s in (0, 1]).  direction: +1 upward only, -1 downward only, 0 both.
    Half-open intervals mean a sample exactly on a level counts once.

    For sample pairs (a, b) = (x[k], x[k+1]): non-periodic, up is a < level <= b and down
    a > level >= b; periodic, up is b > a with floor((b - level)/period) > floor((a - level)/period)
    and down b < a with ceil((a - level)/period) > ceil((b - level)/period), the level crossed
    being level + floor(..b..) * period (up) or level + ceil(..b..) * period (down).  Each
    quotient is computed once per sample and only the direction asked for, and the level only at
    the crossings: the same floats as forming them per pair, in a third of the time (measured
    on 25,000 samples; tests/test_analysis.py checks the bits against the per-pair formulation).
    """
    t = np.asarray(t, dtype=float)
    x = np.ascontiguousarray(x, dtype=float)  # a trace column is strided: one copy beats strided passes
    if x.size < 2:
        empty = np.zeros(0)
        return empty, np.zeros(0, dtype=int), empty
    a, b = x[:-1], x[1:]
    up: Any = False
    dn: Any = False
    if period is None:
        if direction >= 0:
            up = (a < level) & (b >= level)
        if direction <= 0:
            dn = (a > level) & (b <= level)
        k = np.nonzero(up | dn)[0]
        L = np.full(k.shape, float(level))
    else:
        q = (x - level) / period
        if direction >= 0:
            f = np.floor(q)
            up = (b > a) & (f[1:] > f[:-1])
        if direction <= 0:
            c = np.ceil(q)
            dn = (b < a) & (c[:-1] > c[1:])
        k = np.nonzero(up | dn)[0]
        qb = q[k + 1]
        L = np.where(b[k] > a[k], level + np.floor(qb) * period, level + np.ceil(qb) * period)
    ak = a[k]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (L - ak) / (b[k] - ak)
    tk = t[k]
    times = tk + s * (t[k + 1] - tk)
    return times, k, s


def interp_at(y: np.ndarray, k: np.ndarray, s: np.ndarray) -> np.ndarray:
    return y[k] + s * (y[k + 1] - y[k])
