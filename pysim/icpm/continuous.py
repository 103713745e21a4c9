"""The continuous-time Poincare map of the VHC closed loop (scipy, DOP853 with events).

The limit h -> 0 of what ``linearize`` measures on the co-simulation: an independent reference for
it (no FMU, no sampling, no crossing interpolation) and the "physics" the paper's printed A and B
are compared with in docs/icpm.md.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .plant import accelerations
from .vhc import VHCController


class ContinuousMap:
    def __init__(self, controller: VHCController, level: float = 0.0, horizon: float = 10.0) -> None:
        self.c = controller
        self.P = type(controller.plant)
        self.n = controller.n
        self.level, self.horizon = level, horizon

    def _rhs(self, t: float, s: np.ndarray) -> np.ndarray:
        q, dq = s[: self.n], s[self.n:]
        u, _, _ = self.c.control(q, dq)
        return np.concatenate([dq, accelerations(self.c.plant, q, dq, u)])

    def state(self, z: np.ndarray) -> np.ndarray:
        """Full state (q, dq) on the section from z (section_state order)."""
        values = dict(zip(self.P.section_state, z, strict=True))
        names = (*self.P.positions, *self.P.velocities)
        return np.array([values.get(nm, self.level) for nm in names], dtype=float)

    def __call__(self, z: np.ndarray) -> tuple[np.ndarray, float]:
        """(P(z), return time)."""
        n = self.n

        def crossing(t, s):
            return s[n - 1] - self.level

        crossing.direction = 1
        sol = solve_ivp(self._rhs, (0.0, self.horizon), self.state(z), method="DOP853", rtol=1e-12, atol=1e-12,
                        events=crossing)
        hits = [(t, y) for t, y in zip(sol.t_events[0], sol.y_events[0], strict=True) if t > 1e-6]
        if not hits:
            raise RuntimeError(f"no return to the section within {self.horizon} s from z = {list(z)}")
        t, y = hits[0]
        names = (*self.P.positions, *self.P.velocities)
        return np.array([y[names.index(s)] for s in self.P.section_state]), float(t)

    def orbit(self, z: np.ndarray, points: int = 600) -> tuple[np.ndarray, np.ndarray]:
        """(t, states) over one return from z: the desired orbit when z = z*, for the phase portraits."""
        _, T = self(z)
        t = np.linspace(0.0, T, points)
        sol = solve_ivp(self._rhs, (0.0, T), self.state(z), method="DOP853", rtol=1e-10, atol=1e-10, t_eval=t)
        return sol.t, sol.y

    def jacobians(self, z_star: np.ndarray, eps: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
        """Central-difference A and B (eq. 29, 30) of the continuous map."""
        N, m = len(z_star), self.n - 1
        A = np.zeros((N, N))
        for i in range(N):
            d = np.zeros(N)
            d[i] = eps
            A[:, i] = (self(z_star + d)[0] - self(z_star - d)[0]) / (2 * eps)
        Minv = np.linalg.inv(self.c.plant.mass_matrix(self.state(z_star)[: self.n]))
        B = np.zeros((N, m))
        for i in range(m):
            eta = np.zeros(self.n)
            eta[i] = eps
            jump = dict(zip(self.P.velocities, Minv @ eta, strict=True))
            S = np.array([jump.get(s, 0.0) for s in self.P.section_state])
            B[:, i] = (self(z_star + S)[0] - self(z_star - S)[0]) / (2 * eps)
        return A, B
