"""The ICPM impulse block: at each crossing of the section, I(k) = K e(k), realized by eq. (33).

An impulse is a velocity jump dq1 = B(q) I (eq. 31, B of eq. 3); a real actuator cannot jump, so
the paper drives dq1 to dq1_des = dq1(t_k) + B K e(k) with the high-gain law
u = u_c + u_hg,  u_hg = B^-1 (Lambda (dq1_des - dq1)/mu - A_bar),  A_bar = A + B u_c,
which makes ddq1 = Lambda (dq1_des - dq1)/mu: dq1 reaches dq1_des with time constant mu/lambda.
The law stays on while ||dq1_des - dq1|| >= eps3 (the paper), and at most ``max_duration``
(default 20 mu, a guard in case a sampled loop never gets there).

Sampling matters: the block's output is held over each communication step h, so the sampled
high-gain loop is dq1_err(k+1) = (1 - h lambda/mu) dq1_err(k): it converges monotonically only for
h < mu/lambda and diverges for h > 2 mu/lambda. Each crossing logs the commanded and the achieved
impulse and velocity jump, so a run shows how much of the designed impulse it delivered.

Parameters: ``z_star`` (the fixed point, in the plant's ``section_state`` order), ``K`` (m x (2n-1))
or ``gains`` (a JSON file from ``python -m pysim.icpm linearize``; a relative path is relative to
the repository root), ``Lambda``, ``mu``, ``eps3``, ``max_duration``, ``level`` (q2* of the section),
``direction`` (+1: dq2 >= 0 as in eq. 16), ``start_on_section`` (a start exactly in the section counts
as crossing 1, as for the paper's Fig. 4 start at rest; otherwise a crossing needs q2 - q2* < 0 before),
``enabled`` (false: pass u_c through, log crossings only:
what the linearization runs use). Read by the linearize command only: ``lqr_Q``, ``lqr_R`` (default
identity), ``fd_eps`` (the finite-difference steps), ``return_time`` (longest wait for a crossing).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import ClassVar

import numpy as np

from .plant import MechanicalPlant, mat_vec, partition, small_inverse
from .section import SectionDetector
from .vhc import gain_matrix

REPO_ROOT = Path(__file__).resolve().parents[2]


def resolve_path(path: str | Path) -> Path:
    p = Path(path)
    return p if p.is_absolute() else REPO_ROOT / p


def load_gains(path: str | Path) -> dict:
    """The linearize command's JSON; the error says how to make it."""
    p = resolve_path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"ICPM gains file {p} not found: create it with `python -m pysim.icpm linearize SCENARIO --out {path}` "
            "or give K inline")
    return json.loads(p.read_text())


class ICPMImpulse:
    """Inputs: plant positions, velocities and u_c (ports ``uc_<input>``). Outputs: the plant's inputs."""

    plant_class: ClassVar[type[MechanicalPlant]]
    model_parameters: ClassVar[tuple[str, ...]] = ()

    def __init__(self, z_star, mu: float, K=None, gains: str | None = None, Lambda=1.0, eps3: float = 1e-3,
                 max_duration: float | None = None, level: float = 0.0, direction: int = 1,
                 enabled: bool = True, start_on_section: bool = False, lqr_Q=None, lqr_R=None, fd_eps=None,
                 return_time: float = 10.0,
                 model: dict[str, float] | None = None) -> None:
        P = self.plant_class
        self.plant = P(**(model or {}))
        self.n = n = len(P.positions)
        self.m = m = n - 1
        self.z_star = np.asarray(z_star, dtype=float)
        if self.z_star.shape != (2 * n - 1,):
            raise ValueError(f"z_star must have {2 * n - 1} entries {P.section_state}; got {z_star!r}")
        if mu <= 0:
            raise ValueError(f"mu must be > 0 s; got {mu!r}")
        self.enabled = bool(enabled)
        self.start_on_section = bool(start_on_section)
        # linearization settings (read by pysim.icpm.linearize, kept here so one table holds the design)
        self.lqr_Q, self.lqr_R, self.fd_eps, self.return_time = lqr_Q, lqr_R, fd_eps, float(return_time)
        self.mu, self.eps3 = float(mu), float(eps3)
        self.max_duration = 20.0 * self.mu if max_duration is None else float(max_duration)
        self.Lambda = gain_matrix(Lambda, m, "Lambda")
        self._Lambda = self.Lambda.tolist()  # plain floats for the per-tick code
        self.K = np.zeros((m, 2 * n - 1))
        if self.enabled:
            if K is None and gains is None:
                raise ValueError("give K (a matrix) or gains (a JSON file from `python -m pysim.icpm linearize`)")
            self.K = np.atleast_2d(np.asarray(K if K is not None else load_gains(gains)["K"], dtype=float))
            if self.K.shape != (m, 2 * n - 1):
                raise ValueError(f"K must be {m}x{2 * n - 1}; got shape {self.K.shape}")
        state_names = tuple(P.positions) + tuple(P.velocities)
        self._z_idx = [state_names.index(s) for s in P.section_state]
        self.inputs = state_names + tuple(f"uc_{u}" for u in P.inputs)
        self.outputs = tuple(P.inputs)
        units = dict(zip(P.inputs, P.input_units, strict=True))
        self.units = {**units, **{f"uc_{u}": un for u, un in units.items()}}
        self.detector = SectionDetector(n - 1, level, direction, rate=2 * n - 1,
                                        derivatives={i: n + i for i in range(n)})
        self._events: list[dict] = []
        self._active = False

    def reset(self, t0: float, u: np.ndarray) -> None:
        self.detector.reset()
        self.detector.update(t0, u[:2 * self.n])
        self._events, self._active, self._t_prev, self._k = [], False, t0, 0
        self._first = True

    def _start(self, tc: float, x_c: np.ndarray, t: float, q: list[float], dq: list[float]) -> None:
        m = self.m
        self._k += 1
        z = x_c[self._z_idx]
        e = z - self.z_star
        event = {"t": float(tc), "event": "crossing", "k": self._k, "z": z.tolist(), "e": e.tolist(),
                 "e_norm": float(np.linalg.norm(e))}
        if self.enabled:
            I = (self.K @ e).tolist()
            part = partition(self.plant.mass_matrix(q), self.plant.bias(q, dq))
            jump = mat_vec(part.B, I)  # eq. (31): the velocity jump of the impulse I
            self._dq1_start = dq[:m]
            self._dq1_des = [dq[i] + jump[i] for i in range(m)]
            # eq. (25), the impulse manifold: what an ideal impulse does to the passive velocity
            M = part.M
            self._dq2_start = dq[m]
            self._dq2_ideal = -sum(M[m][i] * jump[i] for i in range(m)) / M[m][m]
            self._t_start, self._I_cmd, self._I_acc, self._active = t, I, [0.0] * m, True
            event.update(I=I, dq1_jump_desired=jump)
        self._events.append(event)

    def _finish(self, t: float, dq: list[float], reason: str) -> None:
        m = self.m
        self._active = False
        self._events.append({
            "t": t, "event": "impulse_done", "k": self._k, "reason": reason, "duration": t - self._t_start,
            "I_commanded": list(self._I_cmd), "I_achieved": list(self._I_acc),
            "dq1_jump_desired": [d - s for d, s in zip(self._dq1_des, self._dq1_start, strict=True)],
            "dq1_jump_achieved": [dq[i] - self._dq1_start[i] for i in range(m)],
            "passive_velocity_after": dq[m],
            "dq2_jump_achieved": dq[m] - self._dq2_start,
            "dq2_jump_impulse_manifold": self._dq2_ideal,
        })

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        n, m = self.n, self.m
        vals = u.tolist()  # one conversion; the per-tick arithmetic is on floats
        q, dq, uc = vals[:n], vals[n:2 * n], vals[2 * n:]
        h = t - self._t_prev
        self._t_prev = t
        if self._active:
            acc = self._I_acc  # the previous output was held over [t - h, t]
            for i in range(m):
                acc[i] += self._u_last_hg[i] * h
            err = [self._dq1_des[i] - dq[i] for i in range(m)]
            if math.sqrt(sum(ei * ei for ei in err)) < self.eps3:
                self._finish(t, dq, "converged")
            elif t - self._t_start >= self.max_duration:
                self._finish(t, dq, "max_duration")
        x = vals[:2 * n]
        hit = self.detector.update(t, x)
        if self._first:
            self._first = False
            d = self.detector
            if self.enabled and self.start_on_section and d._s(x) == 0.0 and d.direction * x[d.rate] >= 0.0:
                hit = (t, np.array(x))  # x(t0) is in the section (eq. 16 includes dq2 = 0): fire at once
        if hit is not None and not self._active:
            self._start(hit[0], hit[1], t, q, dq)
        if self._active:
            # eq. (33): u = B^-1 (Lambda (dq1_des - dq1)/mu - A), so that ddq1 = Lambda (dq1_des - dq1)/mu
            part = partition(self.plant.mass_matrix(q), self.plant.bias(q, dq))
            err = [self._dq1_des[i] - dq[i] for i in range(m)]
            lam_err = mat_vec(self._Lambda, err)
            total = mat_vec(small_inverse(part.B), [lam_err[i] / self.mu - part.A[i] for i in range(m)])
            self._u_last_hg = [total[i] - uc[i] for i in range(m)]
            y[:m] = total
        else:
            y[:m] = uc

    def events(self) -> list[dict]:
        return list(self._events)
