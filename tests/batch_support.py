"""Helpers for the batch tests: small study/system files, the Crashy FMU, a block that hangs."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"


class Sleeper:
    """A Python block that never returns from step() once t >= hang_at and hang > 0.5.

    Stands for a controller stuck in a loop: the run hangs without using the FMU's help.
    """

    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ("y",)

    def __init__(self, hang: float = 0.0, hang_at: float = 0.1) -> None:
        self.hang = float(hang)
        self.hang_at = float(hang_at)
        self.units = {"y": "1"}

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        while self.hang > 0.5 and t >= self.hang_at:
            time.sleep(0.01)
        y[0] = t


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def fig5_random_study(folder: Path, runs: int = 12, stop_time: float = 2.0, seed: int = 7, extra: str = "") -> Path:
    """A Monte Carlo over the Fig. 5 start (short runs), with the Fig. 6 region."""
    return write(folder / "study.toml", f"""
system = "{FIG5}"
runs = {runs}
seed = {seed}
metrics = ["E_final", "n_rotations", "rotation_onset_s", "max_abs_tau"]
[simulation]
stop_time = {stop_time}
[sampling.region]
callable = "pysim.acrobot.regions:EnergySublevelSet"
model_from = "plant"
args = {{ q_u = "initial.q_u", p_u = "initial.p_u" }}
settings = {{ q_u = 0.09817477042468103 }}
[vary."initial.q_u"]
low = -0.0982
high = 0.0982
[vary."initial.p_u"]
low = -0.009
high = 0.009
{extra}
""")


def crashy_system(folder: Path, fmu: Path, stop_time: float = 1.0, sleeper: bool = False) -> Path:
    """A system of the Crashy FMU alone (plus, optionally, a block that can hang)."""
    block = """
[components.sleeper]
block = "tests.batch_support:Sleeper"
parameters = { hang = 0.0, hang_at = 0.1 }
""" if sleeper else ""
    return write(folder / "crashy.toml", f"""
[simulation]
step = 0.01
stop_time = {stop_time}
[components.crash]
fmu = "{fmu}"
parameters = {{ threshold = 1.0, t_fault = 0.5 }}
{block}
""")


def table_without_wall(path: Path) -> Any:
    """results.parquet without wall_s (the one column that is a measurement, not a result)."""
    return pq.read_table(path).drop(["wall_s"])
