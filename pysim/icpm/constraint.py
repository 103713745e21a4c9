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
        self.c = np.atleast_1d(np.asarray(c, dtype=float)).tolist()  # plain floats: used every tick

    def phi(self, q2: float) -> tuple[list[float], list[float], list[float]]:
        """(Phi, dPhi/dq2, d2Phi/dq2^2) at q2, one entry per active joint."""
        c = self.c
        if self.kind == "linear":
            return [ci * q2 for ci in c], list(c), [0.0] * len(c)
        s, co = math.sin(q2), math.cos(q2)
        return [ci * s for ci in c], [ci * co for ci in c], [-ci * s for ci in c]

    def rho(self, q, dq) -> tuple[list[float], list[float]]:
        """(rho, drho/dt) for q = (q1, q2): rho = q1 - Phi(q2), drho = dq1 - Phi'(q2) dq2."""
        m = len(self.c)
        phi, dphi, _ = self.phi(q[m])
        return [q[i] - phi[i] for i in range(m)], [dq[i] - dphi[i] * dq[m] for i in range(m)]
