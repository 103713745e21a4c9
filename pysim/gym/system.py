"""``pysim/System-v0``: a Gymnasium environment over any system file, through the stepwise API.

Why over :func:`pysim.start` rather than over fmpy: the environment then runs the system the
file describes (every FMU, block and connection, parameters and overrides, the master's integer
ticks, both loops) and a trajectory is the one ``pysim.start`` + ``set`` + ``step`` gives with the
same actions, bit for bit (tests/test_gym.py).  One env step is: set the action's inputs, advance
``control_period`` (a whole number of ticks), read the observation.  See docs/gym.md.

Reset starts a new run of the system: the previous run is closed (its FMUs freed) and, when the
episode's start values differ (``initial``), the loaded system is re-checked with them as overrides
(``pysim.load(system, overrides=...)``, ~2 ms), then started (~4 ms).  The stepwise API has no
rewind, and a new run is what makes an episode exactly a ``pysim.start`` run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import pysim
from pysim.cosim.spec import SystemDescription
from pysim.simulation import TICK_TOLERANCE, Simulation

Values = Mapping[str, float]


def _labels(what: str, given: str | Sequence[str]) -> list[str]:
    labels = [given] if isinstance(given, str) else list(given)
    if not labels or not all(isinstance(x, str) for x in labels):
        raise ValueError(f"{what} must name one or more variables as \"component.name\", e.g. \"plant.tau\"; got {given!r}")
    return labels


class SystemEnv(gym.Env):
    """A system file as a Gymnasium environment (module docstring; docs/gym.md).

    ``action``: the variables one action sets (each settable mid-run, see ``Simulation.settable``);
    an action is a vector of their values unless ``action_space``/``action_map`` say otherwise.
    ``observation``: the variables read after each step (recorded or connected in the system, so
    that they stay readable after the run's last tick).  ``control_period``: seconds per env step,
    a whole number of the system's ticks (default: one tick).  ``reward(values, action,
    terminated)`` and ``terminated(values)`` see the observation's values by label; defaults: 0.0 and
    never.  ``initial(np_random)`` gives the start values of an episode (overrides such as
    ``{"plant.q_u": 0.1}``) drawn from the env's seeded generator.  An episode is truncated at the
    system's stop time (``stop_time`` overrides the file's)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, system: str | Path | SystemDescription, action: str | Sequence[str], observation: str | Sequence[str], *,
                 control_period: float | None = None, action_space: spaces.Space | None = None,
                 action_map: Callable[[Any], Sequence[float]] | None = None,
                 reward: Callable[[Values, Any, bool], float] | None = None,
                 terminated: Callable[[Values], bool] | None = None,
                 initial: Callable[[np.random.Generator], Mapping[str, Any]] | None = None,
                 overrides: Mapping[str, Any] | None = None, stop_time: float | None = None,
                 native: bool | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            modes = ", ".join(self.metadata["render_modes"]) or "none"
            raise ValueError(f"render_mode={render_mode!r}: this environment renders {modes}")
        self.render_mode = render_mode
        self.system = pysim.load(system, overrides, stop_time=stop_time)
        self.action_labels = _labels("action", action)
        self.observation_labels = _labels("observation", observation)
        self.ticks_per_step = self._ticks_of(control_period)
        self.control_period = self.ticks_per_step * self.system.step
        self._action_map, self._reward, self._terminated, self._initial = action_map, reward, terminated, initial
        self.native = native
        self.sim: Simulation | None = None
        self._check_names()
        n_act, n_obs = len(self.action_labels), len(self.observation_labels)
        self.action_space = action_space if action_space is not None else spaces.Box(-np.inf, np.inf, (n_act,), np.float64)
        if not hasattr(self, "observation_space"):
            self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float64)

    # ------------------------------------------------------------ set-up checks
    def _ticks_of(self, period: float | None) -> int:
        h = self.system.step
        if period is None:
            return 1
        if isinstance(period, bool) or not isinstance(period, (int, float)) or not math.isfinite(period) or period <= 0:
            raise ValueError(f"control_period must be a positive time in seconds, got {period!r}")
        n = round(period / h)
        if n < 1 or abs(period - n * h) > TICK_TOLERANCE * h:
            below = max(1, math.floor(period / h))
            raise ValueError(f"control_period={period!r} is not a whole number of the system's {h} s ticks; "
                             f"the nearest are {below * h!r} s and {(below + 1) * h!r} s")
        return n

    def _check_names(self) -> None:
        """Every action settable and every observation held by the run, checked on a first start
        (closed at once) so that a wrong name fails in ``make``, not in the first ``step``."""
        recorded = {ep.label for ep in self.system.recording}
        with pysim.start(self.system, native=self.native) as sim:
            settable = sim.settable()
            for label in self.action_labels:
                if label not in settable:
                    try:
                        sim.set(label, sim.get(label))  # its own, precise refusal
                    except (KeyError, ValueError) as exc:
                        raise ValueError(f"action {label!r}: {exc}") from None
            for label in self.observation_labels:
                try:
                    sim.get(label)
                except KeyError as exc:
                    raise ValueError(f"observation {label!r}: {exc}") from None
                if label not in recorded and label not in self.action_labels:
                    raise ValueError(f"observation {label!r} is not recorded by the system, so the run's last tick "
                                     f"would lose it; add it to [recording] signals (recorded: {', '.join(sorted(recorded))})")

    # ------------------------------------------------------------ the Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._close_run()
        starts = dict(self._initial(self.np_random)) if self._initial is not None else {}
        system = pysim.load(self.system, starts) if starts else self.system
        self.sim = pysim.start(system, native=self.native)
        self.steps = 0
        values = self._read()
        return self._observe(values), self._info(values, starts)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        sim = self.sim
        if sim is None:
            raise RuntimeError("step() before reset(): call env.reset() first (Gymnasium's order)")
        if sim.ticks >= self.system.n_ticks:
            raise RuntimeError(f"the episode was truncated at the system's stop time {self.system.stop_time!r} s; "
                               "call env.reset()")
        for label, value in zip(self.action_labels, self._action_values(action), strict=True):
            sim.set(label, value)
        sim.step(min(self.ticks_per_step, self.system.n_ticks - sim.ticks))
        self.steps += 1
        values = self._read()
        done = self._is_terminated(values)
        truncated = not done and sim.ticks >= self.system.n_ticks
        return self._observe(values), float(self._reward_of(values, action, done)), done, truncated, self._info(values)

    def close(self) -> None:
        """Close the episode's run: its FMUs are freed.  Safe to call twice."""
        self._close_run()
        super().close()

    def _close_run(self) -> None:
        if self.sim is not None:
            sim, self.sim = self.sim, None
            sim.close()

    # ------------------------------------------------------------ what a task changes
    def _action_values(self, action: Any) -> Sequence[float]:
        if self._action_map is not None:
            return [float(v) for v in self._action_map(action)]
        values = np.asarray(action, dtype=np.float64).reshape(-1)
        if len(values) != len(self.action_labels):
            raise ValueError(f"an action is {len(self.action_labels)} value(s), for {', '.join(self.action_labels)}; "
                             f"got {action!r}")
        return [float(v) for v in values]

    def _read(self) -> dict[str, float]:
        return {label: self.sim.get(label) for label in self.observation_labels}

    def _observe(self, values: Values) -> np.ndarray:
        return np.array([values[label] for label in self.observation_labels], dtype=np.float64)

    def _is_terminated(self, values: Values) -> bool:
        return bool(self._terminated(values)) if self._terminated is not None else False

    def _reward_of(self, values: Values, action: Any, terminated: bool) -> float:
        return self._reward(values, action, terminated) if self._reward is not None else 0.0

    def _info(self, values: Values, starts: Mapping[str, Any] | None = None) -> dict[str, Any]:
        info: dict[str, Any] = {"time": self.sim.time, "values": dict(values)}
        if starts:
            info["initial"] = dict(starts)
        return info
