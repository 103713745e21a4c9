"""The one place the batch touches the co-simulation engine: ``pysim.load`` / ``pysim.simulate``.

Why one module: the batch needs a handful of things from a loaded system (its step, its
FMU files for shipping to Dask workers, a plant's parameters for a region); keeping those
here means the rest of :mod:`pysim.batch` sees only the public API, and an API change is
one file's business.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pysim import Result, SystemFileError, load, simulate

__all__ = ["SystemFileError", "Result", "load", "simulate", "model_values", "fmu_paths", "timing"]


def model_values(system: Any, component: str, roles: tuple[str, ...]) -> dict[str, float]:
    """Parameter values (by role name) of an FMU component, e.g. the plant's for a region.

    Read the way the API offers them: from the result of a one-step run of the system
    (the values the FMU itself reports in initialization mode, overrides applied).
    """
    step, _ = timing(system)
    result = simulate(load(system, stop_time=step))
    params = result.model_parameters.get(component)
    if params is None:
        raise KeyError(f"no FMU component '{component}'; FMU components: {', '.join(sorted(result.model_parameters))}")
    missing = [r for r in roles if r not in params]
    if missing:
        raise KeyError(f"component '{component}' has no parameters {missing}; it has: {', '.join(sorted(params))}")
    return {r: params[r] for r in roles}


def fmu_paths(system: Any) -> dict[str, Path]:
    """The FMU file of every FMU component (what a Dask worker is shipped)."""
    return {name: Path(spec.path) for name, spec in system.fmus.items()}


def timing(system: Any) -> tuple[float, int]:
    """(communication step, number of steps) of a loaded system."""
    return float(system.step), int(system.n_ticks)
