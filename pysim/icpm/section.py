"""A Poincare section as an event on a signal: s = direction * (signal - level) crossing 0 upwards.

The master samples every h, so a crossing is seen one tick late. Why interpolate: the section
state z(t_c) is what the ICPM linearizes and feeds back; taking the tick after the crossing
would add an O(h) error that does not vanish with the finite-difference eps and would make the
identified A depend on where the tick grid falls. The crossing time solves a cubic Hermite
interpolant of s (with its rate when given, error O(h^4)); positions with a known velocity are
Hermite-interpolated too, other signals by the quadratic through the last three samples (O(h^3)).
"""

from __future__ import annotations

import math

import numpy as np


def _hermite(p0: float, p1: float, d0: float, d1: float, h: float, tau: float) -> float:
    t2, t3 = tau * tau, tau * tau * tau
    return ((2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + tau) * h * d0
            + (-2 * t3 + 3 * t2) * p1 + (t3 - t2) * h * d1)


class SectionDetector:
    """Finds crossings in a stream of sample vectors x(t_k) (not a block: blocks embed it).

    ``signal``: index of the watched component; ``rate``: index of its time derivative or None;
    ``derivatives``: {index: index of its derivative} for Hermite interpolation of other components.
    """

    def __init__(self, signal: int, level: float = 0.0, direction: int = 1, rate: int | None = None,
                 derivatives: dict[int, int] | None = None) -> None:
        if direction not in (1, -1):
            raise ValueError(f"direction must be 1 (upwards) or -1 (downwards); got {direction!r}")
        self.signal, self.level, self.direction, self.rate = signal, float(level), direction, rate
        self.derivatives = dict(derivatives or {})
        if rate is not None:
            self.derivatives.setdefault(signal, rate)
        self.history: list[tuple[float, list[float]]] = []

    def reset(self) -> None:
        self.history = []

    def _s(self, x: np.ndarray) -> float:
        return self.direction * (x[self.signal] - self.level)

    def update(self, t: float, x: np.ndarray) -> tuple[float, np.ndarray] | None:
        """Feed one sample; return (t_c, x(t_c)) when the signal crossed since the previous sample.

        A start exactly on the section (s = 0) is not a crossing: it needs s < 0 before.
        """
        x = x.tolist() if isinstance(x, np.ndarray) else list(x)  # floats: the check runs every tick
        if self.history and t == self.history[-1][0]:
            self.history[-1] = (t, x)  # the same instant again (reset, then tick 0)
            return None
        self.history.append((t, x))
        if len(self.history) > 3:
            del self.history[0]
        if len(self.history) < 2:
            return None
        (t0, x0), (t1, x1) = self.history[-2], self.history[-1]
        s0, s1 = self._s(x0), self._s(x1)
        if not (s0 < 0.0 <= s1):
            return None
        h = t1 - t0
        tau = self._root(x0, x1, s0, s1, h)
        return t0 + tau * h, self._interpolate(tau, h)

    def _root(self, x0, x1, s0, s1, h) -> float:
        if self.rate is None:
            return s0 / (s0 - s1)
        d0, d1 = self.direction * x0[self.rate], self.direction * x1[self.rate]
        lo, hi = 0.0, 1.0
        tau = s0 / (s0 - s1)
        for _ in range(60):  # safeguarded Newton: bisection keeps the bracket
            f = _hermite(s0, s1, d0, d1, h, tau)
            if abs(f) < 1e-16:
                break
            if f < 0:
                lo = tau
            else:
                hi = tau
            if hi - lo < 1e-15:
                break
            t2 = tau * tau
            df = ((6 * t2 - 6 * tau) * s0 + (3 * t2 - 4 * tau + 1) * h * d0
                  + (-6 * t2 + 6 * tau) * s1 + (3 * t2 - 2 * tau) * h * d1)
            nxt = tau - f / df if df != 0 else math.nan
            tau = nxt if lo < nxt < hi else 0.5 * (lo + hi)
        return tau

    def _interpolate(self, tau: float, h: float) -> np.ndarray:
        (t0, x0), (t1, x1) = self.history[-2], self.history[-1]
        x0, x1 = np.array(x0), np.array(x1)
        out = x0 + tau * (x1 - x0)
        if len(self.history) == 3:  # quadratic through t_{k-2}, t_{k-1}, t_k at t_c
            tm, xm = self.history[0]
            xm = np.array(xm)
            tc = t0 + tau * h
            lm = (tc - t0) * (tc - t1) / ((tm - t0) * (tm - t1))
            l0 = (tc - tm) * (tc - t1) / ((t0 - tm) * (t0 - t1))
            l1 = (tc - tm) * (tc - t0) / ((t1 - tm) * (t1 - t0))
            out = lm * xm + l0 * x0 + l1 * x1
        for i, d in self.derivatives.items():
            out[i] = _hermite(x0[i], x1[i], x0[d], x1[d], h, tau)
        return out


class PoincareSection:
    """Block: logs each crossing of ``signal`` through ``level`` with the interpolated ``states``.

    Output ``count`` (crossings so far). Events: {"t": t_c, "event": "crossing", "k", "z": {name: value}}.
    ``derivatives`` = {"x": "dx", ...} names velocities for the Hermite interpolation of positions.
    """

    outputs: tuple[str, ...] = ("count",)

    def __init__(self, signal: str, states: list[str], level: float = 0.0, direction: int = 1,
                 rate: str | None = None, derivatives: dict[str, str] | None = None) -> None:
        derivatives = dict(derivatives or {})
        names: list[str] = []
        for n in [signal, *([rate] if rate else []), *states, *derivatives, *derivatives.values()]:
            if n not in names:
                names.append(n)
        self.inputs = tuple(names)
        self.units = {"count": "1"}
        self.states = list(states)
        self._idx = [names.index(s) for s in states]
        self.detector = SectionDetector(names.index(signal), level, direction,
                                        names.index(rate) if rate else None,
                                        {names.index(k): names.index(v) for k, v in derivatives.items()})
        self._events: list[dict] = []

    def reset(self, t0: float, u: np.ndarray) -> None:
        self.detector.reset()
        self._events = []
        self.detector.update(t0, u)

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        hit = self.detector.update(t, u)
        if hit is not None:
            tc, x = hit
            self._events.append({"t": float(tc), "event": "crossing", "k": len(self._events) + 1,
                                 "z": {s: float(x[i]) for s, i in zip(self.states, self._idx, strict=True)}})
        y[0] = len(self._events)

    def events(self) -> list[dict]:
        return list(self._events)
