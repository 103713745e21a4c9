"""Load and validate a system description (TOML file or dict) before anything runs.

Why validate everything up front: a co-simulation that fails after ten minutes because a
connection pointed at the wrong variable, or silently feeds rad/s into a rad input, wastes the
run and, worse, can look plausible.  So every check that can be done from the files alone is
done here, and each error names the problem and lists what *is* available.  The format is
documented in docs/system-format.md.

Names of component variables anywhere (connections, parameters, start, recording, analysis,
model parameters, initial states) are *role names*: looked up in ``roles`` first, then used as
the component's own name.  This is what lets a scenario swap the plant FMU without touching the
controller.  A start value of a state listed in ``starts`` (a plant whose initial state is set
through parameters) is set on its target instead (pysim.cosim.starts).

Overrides (``pysim.load(..., overrides={"plant.b_u": 1e-4})``, CLI ``--set plant.b_u=1e-4``)
are applied before validation: for an FMU they go to ``parameters`` if the variable is a
parameter, else to ``start``; for a block to ``inputs`` if it names a constant input, else to
``parameters``; for a Python component to ``parameters`` if its constructor takes the name,
else to ``start``; ``initial.X``, ``analysis.X`` and ``simulation.X`` edit those tables;
``comp.fmu`` swaps the FMU file.  Values are typed (a float stays a float); the CLI parses its
strings as TOML literals first.

The engine knows no plant family: ``[initial]`` names a start-state provider class and
``[analysis]`` a post-processor class (see pysim.cosim.processors for their contracts).

This module is the entry (load_system, build_system, and the names other code imports from it)
and runs the stages in order; each stage is a module of pysim.cosim.load:

- ``context``: the state every stage shares (tables, problems, the components loaded, split
  into stepped components and blocks once) and the helpers several stages use;
- ``overrides``: parsing ``--set`` and routing each override into its table;
- one loader per component kind: ``fmu`` (also where an FMU is and its cached model
  description), ``python_class``, ``block`` (also its ``max_step`` warning); ``typed`` holds the
  roles, parameters and start values FMUs and Python components share, ``model_values`` the
  calculated parameters read at load;
- ``initial``: ``[initial]`` start-state providers;
- ``wiring``: block order, connections and delays, undriven block inputs, the feedthrough
  plan's loops;
- ``recording``: the recorded signals and ``[analysis]``;
- ``resolved``: the re-loadable copy of the loaded system.

The SSP include (``include = ...``) lives in pysim.cosim.ssp.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from pysim.cosim.errors import SystemFileError
from pysim.cosim.load import block, fmu, python_class, wiring
from pysim.cosim.load.context import Context, split_ref
from pysim.cosim.load.fmu import (
    FMU_DIR_ENV,
    FMU_DIR_PLACEHOLDER,
    default_fmu_dir,
    model_description,
    unreadable_model_description,
)
from pysim.cosim.load.initial import initial as load_initial
from pysim.cosim.load.model_values import read_model_values
from pysim.cosim.load.overrides import apply_overrides, parse_override, parse_value
from pysim.cosim.load.recording import analysis, recorded
from pysim.cosim.load.resolved import resolved
from pysim.cosim.plugins import listing
from pysim.cosim.spec import SystemDescription
from pysim.cosim.starts import verify as verify_starts

TOP_KEYS = {"simulation", "components", "connections", "order", "recording", "analysis", "initial"}
SIM_KEYS = {"step", "stop_time"}

__all__ = ["SystemFileError", "SystemDescription", "load_system", "build_system", "parse_value", "parse_override",
           "split_ref", "default_fmu_dir", "FMU_DIR_ENV", "FMU_DIR_PLACEHOLDER", "model_description",
           "unreadable_model_description", "read_model_values"]


# ----------------------------------------------------------------- loading
def load_system(path: str | Path, overrides: Mapping[str, Any] | None = None, step: float | None = None,
                stop_time: float | None = None, fmu_dir: Path | None = None) -> SystemDescription:
    """Read a TOML system file and validate it (see module docstring)."""
    path = Path(path)
    from pysim.cosim import ssp

    if ssp.is_ssp(path):
        data, base = ssp.read_ssp(path)
        if stop_time is None and "stop_time" not in data.get("simulation", {}) \
                and "simulation.stop_time" not in (overrides or {}):
            raise SystemFileError(str(path), ["the SSP's ssd:DefaultExperiment gives no stopTime; "
                                              "give one with --stop-time T (pysim.load(..., stop_time=T))"])
        return build_system(data, base, str(path), overrides, step, stop_time, fmu_dir)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SystemFileError(str(path), ["file not found"]) from None
    except IsADirectoryError:
        raise SystemFileError(str(path), ["is a folder, not a system file (*.toml)"]) from None
    except tomllib.TOMLDecodeError as exc:
        raise SystemFileError(str(path), [f"not valid TOML: {exc}"]) from None
    except UnicodeDecodeError:
        raise SystemFileError(str(path), ["not a text file (a system file is TOML)"]) from None
    return build_system(data, path.parent, str(path), overrides, step, stop_time, fmu_dir)


def build_system(data: Mapping[str, Any], base_dir: Path, source: str = "<dict>",
                 overrides: Mapping[str, Any] | None = None, step: float | None = None,
                 stop_time: float | None = None, fmu_dir: Path | None = None) -> SystemDescription:
    """Validate an already-parsed description (``base_dir`` anchors relative FMU paths)."""
    data = copy.deepcopy(dict(data))
    brought: set[tuple[str, str, str]] = set()
    if "include" in data:
        from pysim.cosim import ssp

        data, brought = ssp.include(data, Path(base_dir), source)
    ctx = Context(data, Path(base_dir), source, fmu_dir or default_fmu_dir())
    ctx.from_ssp = brought
    return _build(ctx, dict(overrides or {}), step, stop_time)


#: One loader per component kind, chosen by the key naming what the component is.
LOADERS: dict[str, Callable[[Context, str, dict[str, Any]], None]] = {
    "fmu": fmu.load, "block": block.load, "component": python_class.load}


def _build(ctx: Context, overrides: dict[str, Any], step: float | None, stop_time: float | None) -> SystemDescription:
    """The stages in order; problems are collected per stage, and a stage runs only if the ones
    it needs are sound (no follow-on errors about a component that failed to load)."""
    data = ctx.data
    unknown = set(data) - TOP_KEYS
    if unknown:
        ctx.problems.append(f"unknown top-level keys {sorted(unknown)}; allowed: {listing(TOP_KEYS)}")
    comps = data.get("components")
    if not isinstance(comps, dict) or not comps:
        ctx.problems.append("no [components.<name>] tables")
        ctx.fail_if_problems()
    structural = []
    for name, table in comps.items():
        if not isinstance(table, dict):
            structural.append(f"components.{name} must be a table")
    if structural:
        ctx.problems += structural
        ctx.fail_if_problems()

    apply_overrides(ctx, overrides)
    h, t_end, n_ticks = _simulation(ctx, data.get("simulation", {}), step, stop_time)
    mark = len(ctx.problems)
    # Stepped components first: a block's model_from may name one declared after it.
    for name, table in comps.items():
        if "block" not in table:
            _component(ctx, name, table)
    for name, table in comps.items():
        if "block" in table:
            _component(ctx, name, table)
    ctx.fail_if_new(mark)
    initial = load_initial(ctx, data["initial"]) if "initial" in data else None
    ctx.fail_if_new(mark)
    for spec in ctx.components.values():
        ctx.problems += verify_starts(spec)
    ctx.fail_if_new(mark)
    mark = len(ctx.problems)
    order = wiring.block_order(ctx, data.get("order"))
    ctx.fail_if_new(mark)
    connections = wiring.connections(ctx, data.get("connections", []), order)
    recording = recorded(ctx)
    analysis_spec = analysis(ctx, data["analysis"], recording) if "analysis" in data else None
    ctx.fail_if_problems()
    block.step_warnings(ctx, h)

    system = SystemDescription(source=ctx.source, step=h, stop_time=t_end, n_ticks=n_ticks,
                               components=ctx.components, connections=connections, order=order,
                               recording=recording, analysis=analysis_spec, initial=initial,
                               resolved=resolved(ctx, h, t_end, order, recording, analysis_spec, initial),
                               warnings=ctx.warnings)
    wiring.loop_problems(ctx, system)
    ctx.fail_if_problems()
    return system


def _simulation(ctx: Context, sim: Any, step: float | None, stop_time: float | None) -> tuple[float, float, int]:
    """[simulation]: the communication step and stop time (arguments win), a whole number of steps."""
    if not isinstance(sim, dict):
        ctx.problems.append("[simulation] must be a table")
        sim = {}
    unknown = set(sim) - SIM_KEYS
    if unknown:
        ctx.problems.append(f"unknown keys in [simulation]: {sorted(unknown)}; allowed: {listing(SIM_KEYS)}")
    h = step if step is not None else sim.get("step", 0.002)
    t_end = stop_time if stop_time is not None else sim.get("stop_time")
    if t_end is None:
        ctx.problems.append("[simulation] stop_time is missing")
        ctx.fail_if_problems()
    if not isinstance(h, (int, float)) or isinstance(h, bool) or not math.isfinite(h) or h <= 0:
        ctx.problems.append(f"step must be a number > 0 (seconds), got {h!r}")
        ctx.fail_if_problems()
    if not isinstance(t_end, (int, float)) or isinstance(t_end, bool) or not math.isfinite(t_end) or t_end <= 0:
        ctx.problems.append(f"stop_time must be a number > 0 (seconds), got {t_end!r}")
        ctx.fail_if_problems()
    n = round(t_end / h)
    if n < 1 or abs(n * h - t_end) > 1e-9 * max(1.0, abs(t_end)):
        ctx.problems.append(
            f"stop_time {t_end} is not a whole number of steps of {h} s "
            f"({t_end / h:.6g} steps); choose e.g. stop_time = {max(n, 1) * h:.12g}")
        ctx.fail_if_problems()
    return float(h), float(t_end), int(n)


def _component(ctx: Context, name: str, table: dict[str, Any]) -> None:
    """One component, by the loader of its kind; one that fails is marked broken."""
    kinds = [k for k in LOADERS if k in table]
    mark = len(ctx.problems)
    if len(kinds) != 1:
        ctx.problems.append(f"component '{name}' needs exactly one of 'fmu = \"path.fmu\"', "
                            f"'block = \"module:Class\"' or 'component = \"module:Class\"'"
                            + (f" (it has {kinds})" if kinds else ""))
    else:
        LOADERS[kinds[0]](ctx, name, table)
    if len(ctx.problems) > mark or name not in ctx.components:
        ctx.broken.add(name)
