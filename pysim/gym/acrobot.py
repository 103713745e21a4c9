"""``pysim/Acrobot-v0``: Gymnasium's Acrobot-v1 task on the project's Acrobot FMU.

Why a task of its own over :class:`SystemEnv`: Acrobot-v1 is the benchmark control engineers
train and compare policies on, and here its plant is the Modelica model at 500 Hz with Table I's
parameters (or any others, by override) instead of a hand-written RK4.  What is Acrobot-v1's and
what had to be mapped onto this model (docs/gym.md has the table):

* angles: Acrobot-v1's theta1 (first link from the downward vertical) and theta2 (second link
  relative to the first) are this model's ``q_u`` (torso from the downward vertical) and ``q_a``
  (leg relative to the torso), so the observation is Acrobot-v1's
  ``[cos q_u, sin q_u, cos q_a, sin q_a, dq_u, dq_a]``;
* the goal: Acrobot-v1 ends when ``-cos(theta1) - cos(theta1 + theta2) > 1``, the tip higher
  above the pivot than one first-link length (its links are 1 m).  Here the tip's height above
  the bar is ``-l_u cos q_u - l_a cos(q_u + q_a)`` and the target is ``l_u`` (the torso), both
  read from the FMU, so an override of the lengths moves the goal with them;
* reward -1 per step and 0 on the terminating step, a uniform [-0.1, 0.1] start of the four
  states drawn from the env's generator in Acrobot-v1's order, three actions for a hip torque of
  ``-torque, 0, +torque``, 500 steps (Gymnasium's TimeLimit);
* the scales, mapped: this acrobot is a 0.2 kg, 15 cm one, so Acrobot-v1's 1 N.m would be six
  times its leg's gravity torque and random actions reach the goal in 5-33 steps (measured).
  The default torque is Acrobot-v1's ratio of torque to the hip's gravity torque (1 N.m against
  m2 g lc2 = 4.9 N.m), times this plant's ``m_a g l_ca`` (0.033 N.m for Table I), and the default
  control period is Acrobot-v1's 0.2 s scaled by the two plants' slow natural periods (3.34 s and
  0.96 s: 0.058 s; their fast ones give 0.040 s), rounded to 0.05 s.  With these, random actions
  never reach the goal in 500 steps and simple swing heuristics take 56-237 steps, as on
  Acrobot-v1 (docs/gym.md).  ``torque=1.0`` gives Acrobot-v1's torque literally.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from pysim.gym.system import SystemEnv, Values

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "gym_acrobot.toml"
STATES = ("plant.q_u", "plant.q_a", "plant.dq_u", "plant.dq_a")
FRAME = 500  # pixels, square, as Acrobot-v1's screen
#: Acrobot-v1's torque (1 N.m) over its hip's gravity torque m2 g lc2 (1 kg, 9.8 m/s2, 0.5 m)
TORQUE_RATIO = 1.0 / (1.0 * 9.8 * 0.5)


class AcrobotEnv(SystemEnv):
    """Acrobot-v1's task on the Acrobot FMU (module docstring).  ``torque``: the hip torque of
    actions 0 and 2 in N.m (action 1 is none; default: Acrobot-v1's, scaled to this plant's
    hip gravity torque at each reset); ``control_period``: seconds per step;
    ``target_height``: the tip's goal above the bar in m (default: the torso length ``l_u``);
    ``stop_time``: where the system's run ends, truncating an episode (default: the file's, 100 s)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, system: str | Path = SCENARIO, *, torque: float | None = None, control_period: float = 0.05,
                 target_height: float | None = None, overrides: dict[str, Any] | None = None,
                 stop_time: float | None = None, native: bool | None = None, render_mode: str | None = None) -> None:
        if torque is not None and (isinstance(torque, bool) or not isinstance(torque, (int, float))
                                   or not math.isfinite(torque) or torque <= 0):
            raise ValueError(f"torque must be a positive number of N.m (or None: Acrobot-v1's, scaled), got {torque!r}")
        self._torque = torque
        self._target = target_height
        # Acrobot-v1's observation space, but for the speeds: its dynamics clip them (4 pi, 9 pi);
        # an FMU's are what they are, so their bounds are infinite.
        high = np.array([1.0, 1.0, 1.0, 1.0, np.inf, np.inf], dtype=np.float32)
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        super().__init__(system, "plant.tau", STATES, control_period=control_period, action_space=spaces.Discrete(3),
                         action_map=self._torque_of, initial=self._start, overrides=overrides, stop_time=stop_time, native=native,
                         render_mode=render_mode)

    def _torque_of(self, action: Any) -> tuple[float]:
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r}: one of 0, 1, 2 (hip torque {self.torques[0]}, 0, {self.torques[2]} N.m)")
        return (self.torques[int(action)],)

    @staticmethod
    def _start(rng: np.random.Generator) -> dict[str, float]:
        """Acrobot-v1's start: the four states uniform in [-0.1, 0.1], drawn in its order."""
        return {label: float(x) for label, x in zip(STATES, rng.uniform(low=-0.1, high=0.1, size=(4,)), strict=True)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        get = self.sim.get
        self.l_u, self.l_a = float(get("plant.l_u")), float(get("plant.l_a"))
        self.target = self.l_u if self._target is None else float(self._target)
        tau = TORQUE_RATIO * get("plant.m_a") * get("plant.g") * get("plant.l_ca") if self._torque is None else self._torque
        self.torques = (-float(tau), 0.0, float(tau))
        return obs, info

    def tip_height(self, values: Values) -> float:
        """The tip's height above the bar, in m."""
        q_u, q_a = values["plant.q_u"], values["plant.q_a"]
        return -self.l_u * math.cos(q_u) - self.l_a * math.cos(q_u + q_a)

    def _observe(self, values: Values) -> np.ndarray:
        q_u, q_a, dq_u, dq_a = (values[s] for s in STATES)
        return np.array([math.cos(q_u), math.sin(q_u), math.cos(q_a), math.sin(q_a), dq_u, dq_a], dtype=np.float32)

    def _is_terminated(self, values: Values) -> bool:
        return self.tip_height(values) > self.target

    def _reward_of(self, values: Values, action: Any, terminated: bool) -> float:
        return 0.0 if terminated else -1.0

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the bar, the target height and the two links, as a FRAME x FRAME image."""
        if self.render_mode is None:
            return None
        if self.sim is None:
            raise RuntimeError("render() before reset(): call env.reset() first")
        values = self._read()
        return draw(values["plant.q_u"], values["plant.q_a"], self.l_u, self.l_a, self.target)


_GRID: tuple[np.ndarray, np.ndarray] | None = None


def draw(q_u: float, q_a: float, l_u: float, l_a: float, target: float, size: int = FRAME) -> np.ndarray:
    """An RGB image (uint8, ``size`` x ``size`` x 3) of the acrobot: the bar's pivot in the middle,
    y up, ``q`` from the downward vertical and counter-clockwise; a grey line at the target height."""
    global _GRID
    if _GRID is None or _GRID[0].shape[0] != size:
        y, x = np.mgrid[0:size, 0:size].astype(np.float64)
        _GRID = (x, y)
    x, y = _GRID
    scale = 0.45 * size / (l_u + l_a)  # pixels per metre: both links fit, stretched out
    c = size / 2.0

    def px(px_: float, py_: float) -> tuple[float, float]:
        return c + scale * px_, c - scale * py_

    hip = (l_u * math.sin(q_u), -l_u * math.cos(q_u))
    tip = (hip[0] + l_a * math.sin(q_u + q_a), hip[1] - l_a * math.cos(q_u + q_a))
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    target_row = c - scale * target
    img[np.abs(y - target_row) <= 1.0] = (160, 160, 160)
    img[np.abs(y - c) <= 1.5] = (60, 60, 60)  # the bar
    for (a, b), colour in (((px(0.0, 0.0), px(*hip)), (0, 204, 204)), ((px(*hip), px(*tip)), (0, 153, 204))):
        img[_near_segment(x, y, a, b, 0.02 * size)] = colour
    for j in (px(0.0, 0.0), px(*hip)):
        img[(x - j[0]) ** 2 + (y - j[1]) ** 2 <= (0.02 * size) ** 2] = (204, 204, 0)
    return img


def _near_segment(x: np.ndarray, y: np.ndarray, a: tuple[float, float], b: tuple[float, float], width: float) -> np.ndarray:
    dx, dy = b[0] - a[0], b[1] - a[1]
    t = np.clip(((x - a[0]) * dx + (y - a[1]) * dy) / max(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
    return (x - a[0] - t * dx) ** 2 + (y - a[1] - t * dy) ** 2 <= width * width
