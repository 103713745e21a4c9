"""Virtual holonomic constraints rho = q1 - Phi(q2) (eq. 5) with Phi odd about q2 = 0 (Assumption 2)."""

from __future__ import annotations

import math

import numpy as np

KINDS = ("linear", "sine")


class Constraint:
    """Phi(q2) = c * q2 ("linear", the tiptoebot's eq. 46) or c * sin(q2) ("sine", the cart's eq. 37).

    The two shapes cover both papers' examples; both are odd, as Assumption 2 requires.
    """

    def __init__(self, kind: str, c) -> None:
        if kind not in KINDS:
            raise ValueError(f"constraint kind {kind!r} is unknown; use one of {', '.join(KINDS)}")
        self.kind = kind
        self.c = np.atleast_1d(np.asarray(c, dtype=float))

    def phi(self, q2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Phi, dPhi/dq2, d2Phi/dq2^2) at q2."""
        if self.kind == "linear":
            return self.c * q2, self.c.copy(), np.zeros_like(self.c)
        s, co = math.sin(q2), math.cos(q2)
        return self.c * s, self.c * co, -self.c * s

    def rho(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rho, drho/dt) for q = (q1, q2)."""
        m = len(self.c)
        phi, dphi, _ = self.phi(q[m])
        return q[:m] - phi, dq[:m] - dphi * dq[m]
