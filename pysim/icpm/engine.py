"""The one place the ICPM/VLP code calls the co-simulation engine: ``load`` and ``simulate``.

A stand-in for the ``pysim.load`` / ``pysim.simulate`` API the engine is growing (ENGINE_API.md),
with the same signatures, so the swap is one import. It runs today's engine
(``pysim.cosim.system.build_system`` + ``Master.run``) and applies the pluggable ``[analysis]``
processor (``processor = "module:Class"``, ``signals = {role = "comp.var"}``, ``plant``, settings)
that today's loader does not know yet: the table is taken out before validation and applied here.
"""

from __future__ import annotations

import importlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pysim.cosim.master import Master
from pysim.cosim.system import build_system


@dataclass
class System:
    """A checked system plus the [analysis] processor table the engine does not check yet."""

    description: Any  # pysim.cosim.spec.SystemDescription
    analysis: dict[str, Any] | None
    source: str

    @property
    def step(self) -> float:
        return self.description.step

    @property
    def blocks(self):
        return self.description.blocks


@dataclass
class RunData:
    """What an [analysis] processor sees (the ENGINE_API.md contract)."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    parameters: dict[str, float]
    events: list[dict]
    status: str
    system: System
    _result: Any = None

    def recorded(self, label: str) -> np.ndarray:
        return self._result.signal(label)


@dataclass
class Result:
    status: str
    summary: dict | None
    error: str | None
    events: list[dict] = field(default_factory=list)
    run: Any = None  # the engine's RunResult

    @property
    def time(self) -> np.ndarray:
        return self.run.time

    def signal(self, label: str) -> np.ndarray:
        return self.run.signal(label)


def _literal(value: Any) -> str:
    """A typed override value as the TOML literal today's loader parses."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float) and not np.isfinite(value):
        return "nan" if np.isnan(value) else ("inf" if value > 0 else "-inf")
    return json.dumps(value)


def load(path_or_dict: str | Path | dict, overrides: dict[str, Any] | None = None,
         step: float | None = None, stop_time: float | None = None) -> System:
    """Read and check a system (TOML file or dict); overrides are typed values keyed "comp.name"."""
    if isinstance(path_or_dict, dict):
        data, base, source = json.loads(json.dumps(path_or_dict)), Path.cwd(), "<dict>"
    else:
        path = Path(path_or_dict)
        data, base, source = tomllib.loads(path.read_text()), path.parent, str(path)
    analysis = data.get("analysis")
    if isinstance(analysis, dict) and "processor" in analysis:
        data.pop("analysis")
        rec = data.get("recording", {}).get("signals")
        if rec is not None:
            for label in analysis.get("signals", {}).values():
                if label not in rec:
                    rec.append(label)
    else:
        analysis = None
    texts = [f"{k}={_literal(v)}" for k, v in (overrides or {}).items()]
    return System(build_system(data, base, source, texts, step, stop_time), analysis, source)


def make_processor(table: dict[str, Any]):
    module, _, cls = table["processor"].partition(":")
    settings = {k: v for k, v in table.items() if k not in ("processor", "signals", "plant")}
    return getattr(importlib.import_module(module), cls)(**settings)


def simulate(system: System, out: str | Path | None = None) -> Result:
    """Run; with ``out`` the engine writes its run folder and this writes summary.json there."""
    run = Master(system.description).run(None if out is None else Path(out))
    summary = None
    if system.analysis is not None and run.rows > 1:
        table = system.analysis
        plant = table.get("plant")
        data = RunData(run.time, {role: run.signal(label) for role, label in table.get("signals", {}).items()},
                       dict(run.model_parameters.get(plant, {})) if plant else {}, run.events, run.status,
                       system, run)
        processor = make_processor(table)
        summary = {"status": run.status, **processor.summarize(data)}
        if out is not None:
            (Path(out) / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            plot = getattr(processor, "plot", None)
            if callable(plot):
                plot(data, Path(out), Path(system.source).stem)
    return Result(run.status, summary, run.error, run.events, run)
