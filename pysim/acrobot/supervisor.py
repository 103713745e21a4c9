"""Energy-regulation supervisors of the VNHC paper, Sec. IV-A.

A supervisor toggles the VNHC gain I between injection (I > 0), dissipation
(I < 0) and straight legs (I = 0) at specific points of the orbit, and holds I
constant in between.  Holding between decisions is essential: the paper only
switches where the switch is continuous (p_u = 0 means atan(I p_u) = 0 for any
I in the oscillation case) or where it assumes an instantaneous leg extension
(q_u = 0 in the rotation case).

Sampled-data detail: the blocks run at the master's fixed step, so a crossing
is detected between two consecutive samples.  The decision *time* and the state
used by the rule are linearly interpolated inside the step (this is what the
log reports and what the rule sees); the new I is output from the sample at
which the crossing was detected, the earliest a causal sampled block can act.

Initial mode (before the first crossing): the paper does not say.  We apply
the *same* rule to the state the nominal pendulum (legs straight, energy of
eq. 19 generalised in :mod:`pysim.acrobot.summary`) predicts at the next decision
point, because the raw initial state is often not a decision point (e.g. the
paper's Fig. 8b starts at (0, 0.19) where |q_u| = 0 would wrongly say
"inject" although that orbit is a rotation and the paper's supervisor
dissipates).  Oscillation: predicted peak |q_u| = arccos(1 - E/b), or pi when
E >= E_pi.  Rotation: predicted |p_u| at q_u = 0 is sqrt(E/a).  When no model
is given the rule is applied to the raw initial |q_u| (resp. |p_u|), which is
exact when the start is itself a decision point (p_u = 0, resp. q_u = 0).

``generated = true`` runs the step as compiled C, a native block (:mod:`pysim.acrobot.supervisor_c`):
the same decisions and outputs bit for bit, called by the native core with no Python per tick.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pysim.acrobot.dynamics import DYNAMIC_ROLES, AcrobotParams
from pysim.acrobot.energy import nominal_energy

TWO_PI = 2.0 * math.pi


def wrap_angle(x: float) -> float:
    """Wrap to (-pi, pi] (the paper's S^1 chart, pi included so |q_u| = pi is reachable)."""
    return math.pi - ((math.pi - x) % TWO_PI)


def _periodic_crossing(a: float, b: float, c: float, period: float) -> bool:
    """True if a level c + n*period lies between samples a and b.

    Half-open intervals (a < L <= b upward, b <= L < a downward) make a sample
    that lands exactly on a level count once, not twice.
    """
    if b > a:
        return math.floor((b - c) / period) > math.floor((a - c) / period)
    if b < a:
        return math.ceil((a - c) / period) > math.ceil((b - c) / period)
    return False


def _level_of(a: float, b: float, c: float, period: float) -> float:
    """The crossed level (assumes one crossing per step, true at 500 Hz)."""
    if b > a:
        return c + math.floor((b - c) / period) * period
    return c + math.ceil((b - c) / period) * period


class _Supervisor:
    """Shared sampled crossing bookkeeping and decision log."""

    inputs: tuple[str, ...] = ("q_u", "p_u")
    outputs: tuple[str, ...] = ("I",)
    units: dict[str, str] = {"q_u": "rad", "p_u": "kg.m2/s", "I": "1"}
    model_parameters: tuple[str, ...] = DYNAMIC_ROLES

    kind: str  # "oscillation" or "rotation": which crossings the C step looks for

    def __init__(self, delta: float, I_inject: float, I_dissipate: float, I_straight: float,
                 model: Mapping[str, float] | None, generated: bool = False) -> None:
        if not (isinstance(delta, (int, float)) and 0.0 <= delta <= 1.0):
            raise ValueError(f"hysteresis delta={delta!r} must lie in [0, 1] (paper Sec. IV-A); "
                             "e.g. delta=0.05 for a 5 % band")
        for name, v in (("I_inject", I_inject), ("I_dissipate", I_dissipate), ("I_straight", I_straight)):
            if not math.isfinite(float(v)):
                raise ValueError(f"{name}={v!r} must be finite")
        self.delta = float(delta)
        self.I_by_mode = {"inject": float(I_inject), "dissipate": float(I_dissipate),
                          "straight": float(I_straight)}
        self.params = AcrobotParams.from_mapping(model) if model is not None else None
        self.mode = "straight"
        self.I = self.I_by_mode["straight"]
        self._log: list[dict] = []
        self._t = -math.inf
        self._q_raw = 0.0
        self._q = 0.0  # unwrapped q_u
        self._p = 0.0
        # generated=True: the step as C (pysim.acrobot.supervisor_c), loaded at reset or the first step
        # (not at load: a loaded system stays free of libraries and picklable).
        self.generated = bool(generated)
        self._native: Any = None
        if self.generated:
            self.step = self._step_generated  # type: ignore[method-assign]

    target: float  # q_des or p_des: the value the rule compares against

    def _rule(self, value: float) -> str:
        """Section IV-A: inject below the band, dissipate above it, legs straight inside."""
        if value < (1.0 - self.delta) * self.target:
            return "inject"
        if value > (1.0 + self.delta) * self.target:
            return "dissipate"
        return "straight"

    # subclass hooks -------------------------------------------------------
    def _initial_value(self, q_u: float, p_u: float) -> float:
        raise NotImplementedError

    def _crossings(self, q0: float, p0: float, q1: float, p1: float) -> list[tuple[float, str]]:
        """(fraction in [0, 1], trigger) of decision crossings inside one step."""
        raise NotImplementedError

    def _decision_value(self, q: float, p: float, trigger: str) -> float:
        raise NotImplementedError

    # protocol -------------------------------------------------------------

    def _decide(self, t: float, q_u: float, p_u: float, value: float, trigger: str) -> None:
        self.mode = self._rule(value)
        self.I = self.I_by_mode[self.mode]
        self._log.append({"t": float(t), "q_u": float(wrap_angle(q_u)), "p_u": float(p_u),
                          "mode": self.mode, "I": self.I, "trigger": trigger,
                          "value": float(value)})

    def reset(self, t0: float, u: np.ndarray) -> None:
        """Clear the log and choose the initial mode (see module docstring)."""
        q_u, p_u = float(u[0]), float(u[1])
        self._log = []
        self._t = float(t0)
        self._q_raw = q_u
        self._q = q_u
        self._p = p_u
        self._decide(t0, q_u, p_u, self._initial_value(q_u, p_u), "initial")
        if self.generated:
            self._native_supervisor().restart(self._t, self._q_raw, self._q, self._p, self.mode, self.I)

    def native_step(self) -> Any:
        """The C step (:mod:`pysim.cosim.native_block`) when ``generated``, else None."""
        return self._native_supervisor().step if self.generated else None

    def _native_supervisor(self) -> Any:
        if self._native is None:
            from pysim.acrobot.supervisor_c import NativeSupervisor

            self._native = NativeSupervisor(self.kind, self.delta, self.target, self.I_by_mode, self._native_error)
        return self._native

    @staticmethod
    def _native_error(code: int, u: np.ndarray) -> BaseException:
        return MemoryError("the supervisor's decision log could not grow") if code == 1 else \
            RuntimeError(f"the native supervisor returned error code {code}")

    def _step_generated(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        """:meth:`step` as compiled C (one foreign call; the native core calls the same function)."""
        self._native_supervisor().step(t, u, y)

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        """Detect crossings since the previous sample, decide, output I."""
        if t > self._t:
            q_raw, p1 = float(u[0]), float(u[1])
            q1 = self._q + wrap_angle(q_raw - self._q_raw)  # robust to wrapped or unwrapped input
            q0, p0, t0 = self._q, self._p, self._t
            for s, trigger in sorted(self._crossings(q0, p0, q1, p1)):
                qs = q0 + s * (q1 - q0)
                ps = p0 + s * (p1 - p0)
                self._decide(t0 + s * (t - t0), qs, ps, self._decision_value(qs, ps, trigger), trigger)
            self._t, self._q_raw, self._q, self._p = float(t), q_raw, q1, p1
        y[0] = self.I

    def events(self) -> list[dict]:
        """Decision log: {t, q_u (wrapped), p_u, mode, I, trigger, value}, in time order."""
        if self.generated and self._native is not None:
            return list(self._log) + self._native.decisions()
        return list(self._log)


class OscillationSupervisor(_Supervisor):
    """Stabilise an oscillation of peak angle q_des (paper Sec. IV-A, Fig. 8).

    Decides each time p_u crosses 0 (rule on the interpolated |q_u|) and each
    time |q_u| reaches pi (then |q_u| = pi > (1+delta) q_des: dissipate).
    """

    kind = "oscillation"

    def __init__(self, q_des: float, delta: float, I_inject: float = 10.0, I_dissipate: float = -10.0,
                 I_straight: float = 0.0, model: Mapping[str, float] | None = None, generated: bool = False) -> None:
        if not (isinstance(q_des, (int, float)) and 0.0 < q_des < math.pi):
            raise ValueError(f"q_des={q_des!r} rad must lie in ]0, pi[ (a peak angle of an oscillation)")
        super().__init__(delta, I_inject, I_dissipate, I_straight, model, generated)
        if (1.0 + self.delta) * q_des >= math.pi:
            raise ValueError(
                f"(1+delta)*q_des = {(1.0 + self.delta) * q_des:.4f} must be < pi, otherwise a rotating "
                "acrobot is never told to dissipate; reduce delta or q_des "
                f"(delta < {math.pi / q_des - 1.0:.4f} for this q_des)")
        self.q_des = self.target = float(q_des)

    def _initial_value(self, q_u: float, p_u: float) -> float:
        if self.params is None:
            return abs(wrap_angle(q_u))
        nom = nominal_energy(self.params)
        E = nom.E(q_u, p_u)
        return math.pi if E >= nom.E_pi else math.acos(1.0 - E / nom.b)

    def _crossings(self, q0: float, p0: float, q1: float, p1: float) -> list[tuple[float, str]]:
        out: list[tuple[float, str]] = []
        if (p0 < 0.0 <= p1) or (p0 > 0.0 >= p1):
            out.append((p0 / (p0 - p1), "p_u=0"))
        if _periodic_crossing(q0, q1, math.pi, TWO_PI):
            L = _level_of(q0, q1, math.pi, TWO_PI)
            out.append(((L - q0) / (q1 - q0), "|q_u|=pi"))
        return out

    def _decision_value(self, q: float, p: float, trigger: str) -> float:
        return math.pi if trigger == "|q_u|=pi" else abs(wrap_angle(q))


class RotationSupervisor(_Supervisor):
    """Stabilise a rotation with |p_u| = p_des at the bottom (paper Sec. IV-A, Fig. 9).

    Decides each time q_u crosses 0 (mod 2 pi), with the rule on the
    interpolated |p_u|.  With p_des below the E_pi crossing this regulates an
    oscillation by its bottom momentum, as the paper notes.
    """

    kind = "rotation"

    def __init__(self, p_des: float, delta: float, I_inject: float = 10.0, I_dissipate: float = -10.0,
                 I_straight: float = 0.0, model: Mapping[str, float] | None = None, generated: bool = False) -> None:
        if not (isinstance(p_des, (int, float)) and p_des > 0.0 and math.isfinite(p_des)):
            raise ValueError(f"p_des={p_des!r} kg.m2/s must be > 0 (the rule compares |p_u|); "
                             "use e.g. p_des=0.19 as in the paper's Fig. 9")
        super().__init__(delta, I_inject, I_dissipate, I_straight, model, generated)
        self.p_des = self.target = float(p_des)

    def _initial_value(self, q_u: float, p_u: float) -> float:
        if self.params is None:
            return abs(p_u)
        nom = nominal_energy(self.params)
        return math.sqrt(nom.E(q_u, p_u) / nom.a)

    def _crossings(self, q0: float, p0: float, q1: float, p1: float) -> list[tuple[float, str]]:
        if _periodic_crossing(q0, q1, 0.0, TWO_PI):
            L = _level_of(q0, q1, 0.0, TWO_PI)
            return [((L - q0) / (q1 - q0), "q_u=0")]
        return []

    def _decision_value(self, q: float, p: float, trigger: str) -> float:
        return abs(p)
