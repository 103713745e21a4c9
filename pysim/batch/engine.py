"""The one place the batch touches the co-simulation engine.

Why a shim: the engine's public API (``pysim.load`` / ``pysim.simulate``, see
ENGINE_API.md) is being built now.  Until it lands, :func:`load` and
:func:`simulate` do the same with today's code and have the same signatures,
so switching is a matter of replacing this module's bodies with
``from pysim import load, simulate``.  Nothing else in :mod:`pysim.batch`
imports :mod:`pysim.cosim`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pysim.cosim.system import SystemFileError, load_system
from pysim.cosim.master import Master

__all__ = ["SystemFileError", "SimResult", "load", "simulate", "model_values", "fmu_paths", "timing"]


@dataclass
class SimResult:
    """The subset of the engine's result the batch uses."""

    status: str
    summary: dict[str, Any] | None
    error: str | None
    events: list[dict]
    time: np.ndarray
    columns: list[str]
    data: np.ndarray = field(repr=False)

    def signal(self, label: str) -> np.ndarray:
        return self.data[:, self.columns.index(label)]


def load(path_or_dict: str | Path, overrides: Mapping[str, Any] | None = None,
         step: float | None = None, stop_time: float | None = None) -> Any:
    """A checked system; ``overrides`` are typed values keyed ``component.name``."""
    texts = [f"{k}={json.dumps(v)}" for k, v in (overrides or {}).items()]
    return load_system(Path(path_or_dict), overrides=texts, step=step, stop_time=stop_time)


def simulate(system: Any, out: Path | None = None) -> SimResult:
    """Run ``system`` in this process; the summary as ``python -m pysim run`` computes it."""
    result = Master(system).run(out)
    summary = None
    if system.analysis and result.rows > 1:
        plant = system.analysis_plant
        params = result.model_parameters.get(plant, {}) if plant else {}
        sig = {k: result.signal(ep.label) for k, ep in system.analysis.items()}
        from pysim.analysis.summary import summarize

        summary = {"status": result.status,
                   **summarize(result.time, sig["q_u"], sig["q_a"], sig["p_u"], sig.get("tau"), params,
                               decisions=result.events)}
    return SimResult(result.status, summary, result.error, result.events, result.time, result.columns, result.data)


def model_values(system: Any, component: str, roles: tuple[str, ...]) -> dict[str, float]:
    """Parameter values (by role name) of an FMU component of a loaded system, e.g. for a region."""
    from pysim.cosim.system import read_model_values

    fmus = system.fmus
    if component not in fmus:
        raise KeyError(f"no FMU component '{component}'; FMU components: {', '.join(sorted(fmus)) or '(none)'}")
    return read_model_values(fmus[component], roles)


def fmu_paths(system: Any) -> dict[str, Path]:
    """The FMU file of every FMU component (what a Dask worker is shipped)."""
    return {name: Path(spec.path) for name, spec in system.fmus.items()}


def timing(system: Any) -> tuple[float, int]:
    """(communication step, number of steps) of a loaded system."""
    return float(system.step), int(system.n_ticks)
