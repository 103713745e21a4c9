"""The post-processor contract: what an ``[analysis] processor`` class gets and returns.

Why pluggable: the engine must not know what a rotation onset or a Poincaré crossing is, yet a
user wants ``summary.json`` next to every run, from the CLI, the Python API and a batch worker
alike.  So the system file names a class (``processor = "module:Class"``) and which recorded
signals it reads under which role names; the engine hands it a :class:`RunData`::

    class MyAnalysis:
        signals_required: tuple[str, ...] = ("angle",)
        signals_optional: tuple[str, ...] = ()
        def __init__(self, **settings) -> None             # the [analysis] table's other keys
        def summarize(self, run: RunData) -> dict           # JSON-able -> summary.json
        def plot(self, run: RunData, out_dir: Path, title: str) -> list[Path]   # optional

A failed or interrupted run is summarized too (over the rows it has), with ``status`` saying so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class RunData:
    """One run's recorded signals, as a processor sees them."""

    t: np.ndarray
    signals: dict[str, np.ndarray]  # processor role -> recorded column
    parameters: dict[str, float]  # of the [analysis] plant, by role name
    events: list[dict]
    status: str
    system: Any  # the SystemDescription
    columns: list[str] = field(default_factory=list)
    data: np.ndarray | None = None

    def recorded(self, label: str) -> np.ndarray:
        """Any recorded signal by its label, e.g. ``run.recorded("controller.h")``."""
        try:
            return self.data[:, self.columns.index(label)]
        except ValueError:
            raise KeyError(f"'{label}' was not recorded; recorded: {', '.join(self.columns[1:])}") from None


def jsonable(obj: Any) -> Any:
    """Plain JSON types; NaN and inf become None (JSON has no such numbers)."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    return obj


def run_data(system: Any, trace: Any) -> RunData | None:
    """The processor's view of a finished (or stopped) run; None without an [analysis] table."""
    spec = system.analysis
    if spec is None:
        return None
    columns = trace.columns
    signals = {k: trace.data[:, columns.index(ep.label)] for k, ep in spec.signals.items()}
    params = trace.model_parameters.get(spec.plant, {}) if spec.plant else {}
    return RunData(trace.data[:, 0], signals, dict(params), list(trace.events), trace.status, system,
                   list(columns), trace.data)


def summarize(system: Any, trace: Any) -> dict[str, Any] | None:
    """The run's summary (``summary.json``): the processor's dict after ``status``."""
    run = run_data(system, trace)
    if run is None or trace.rows < 2:
        return None
    summary = system.analysis.create().summarize(run)
    return jsonable({"status": trace.status, **summary})


def plot(system: Any, trace: Any, out_dir: Path, title: str) -> list[Path]:
    """The processor's figures, if it draws any."""
    run = run_data(system, trace)
    if run is None or trace.rows < 2:
        return []
    processor = system.analysis.create()
    fn = getattr(processor, "plot", None)
    return list(fn(run, Path(out_dir), title) or []) if callable(fn) else []
