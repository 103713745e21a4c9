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
``parameters``; for a Python component to ``start`` if it names a variable, else to
``parameters``; ``initial.X``, ``analysis.X`` and ``simulation.X`` edit those tables;
``comp.fmu`` swaps the FMU file.  Values are typed (a float stays a float); the CLI parses its
strings as TOML literals first.

The engine knows no plant family: ``[initial]`` names a start-state provider class and
``[analysis]`` a post-processor class (see pysim.cosim.processors for their contracts).
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pysim.cosim.component import NUMERIC_TYPES
from pysim.cosim.errors import SystemFileError
from pysim.cosim.fmu_kinds import TABLE_KEYS as FMU_TABLE_KEYS
from pysim.cosim.load import block, fmu, python_class, wiring
from pysim.cosim.load.context import Context, array_hint, split_ref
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
from pysim.cosim.plugins import kwargs_problems, listing
from pysim.cosim.spec import AnalysisSpec, BlockSpec, ClassSpec, Endpoint, FMUSpec, InitialSpec, SystemDescription
from pysim.cosim.starts import verify as verify_starts

TOP_KEYS = {"simulation", "components", "connections", "order", "recording", "analysis", "initial"}
SIM_KEYS = {"step", "stop_time"}
KIND_KEYS = ("fmu", "block", "component")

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
    if "include" in data:
        from pysim.cosim import ssp

        data = ssp.include(data, Path(base_dir), source)
    return _Builder(data, Path(base_dir), source, fmu_dir or default_fmu_dir()).build(
        dict(overrides or {}), step, stop_time)


class _Builder(Context):
    """Collects problems stage by stage; later stages need earlier ones to be sound."""

    # -------------------------------------------------------------- top
    def build(self, overrides: dict[str, Any], step: float | None, stop_time: float | None) -> SystemDescription:
        data = self.data
        unknown = set(data) - TOP_KEYS
        if unknown:
            self.problems.append(f"unknown top-level keys {sorted(unknown)}; allowed: {listing(TOP_KEYS)}")
        comps = data.get("components")
        if not isinstance(comps, dict) or not comps:
            self.problems.append("no [components.<name>] tables")
            self.fail_if_problems()
        structural = []
        for name, table in comps.items():
            if not isinstance(table, dict):
                structural.append(f"components.{name} must be a table")
        if structural:
            self.problems += structural
            self.fail_if_problems()

        apply_overrides(self, overrides)
        h, t_end, n_ticks = self._simulation(data.get("simulation", {}), step, stop_time)
        mark = len(self.problems)
        # Stepped components first: a block's model_from may name one declared after it.
        for name, table in comps.items():
            if "block" not in table:
                self._component(name, table)
        for name, table in comps.items():
            if "block" in table:
                self._component(name, table)
        self.fail_if_new(mark)
        initial = load_initial(self, data["initial"]) if "initial" in data else None
        self.fail_if_new(mark)
        for spec in self.components.values():
            self.problems += verify_starts(spec)
        self.fail_if_new(mark)
        mark = len(self.problems)
        order = wiring.block_order(self, data.get("order"))
        self.fail_if_new(mark)
        connections = wiring.connections(self, data.get("connections", []), order)
        recording = self._recording()
        analysis = self._analysis(data["analysis"], recording) if "analysis" in data else None
        self.fail_if_problems()
        block.step_warnings(self, h)

        resolved = self._resolved(h, t_end, order, recording, analysis, initial)
        system = SystemDescription(source=self.source, step=h, stop_time=t_end, n_ticks=n_ticks,
                                   components=self.components, connections=connections, order=order,
                                   recording=recording, analysis=analysis, initial=initial,
                                   resolved=resolved, warnings=self.warnings)
        wiring.loop_problems(self, system)
        self.fail_if_problems()
        return system

    # -------------------------------------------------------------- [simulation]
    def _simulation(self, sim: Any, step: float | None, stop_time: float | None) -> tuple[float, float, int]:
        if not isinstance(sim, dict):
            self.problems.append("[simulation] must be a table")
            sim = {}
        unknown = set(sim) - SIM_KEYS
        if unknown:
            self.problems.append(f"unknown keys in [simulation]: {sorted(unknown)}; allowed: {listing(SIM_KEYS)}")
        h = step if step is not None else sim.get("step", 0.002)
        t_end = stop_time if stop_time is not None else sim.get("stop_time")
        if t_end is None:
            self.problems.append("[simulation] stop_time is missing")
            self.fail_if_problems()
        if not isinstance(h, (int, float)) or isinstance(h, bool) or not math.isfinite(h) or h <= 0:
            self.problems.append(f"step must be a number > 0 (seconds), got {h!r}")
            self.fail_if_problems()
        if not isinstance(t_end, (int, float)) or isinstance(t_end, bool) or not math.isfinite(t_end) or t_end <= 0:
            self.problems.append(f"stop_time must be a number > 0 (seconds), got {t_end!r}")
            self.fail_if_problems()
        n = round(t_end / h)
        if n < 1 or abs(n * h - t_end) > 1e-9 * max(1.0, abs(t_end)):
            self.problems.append(
                f"stop_time {t_end} is not a whole number of steps of {h} s "
                f"({t_end / h:.6g} steps); choose e.g. stop_time = {max(n, 1) * h:.12g}")
            self.fail_if_problems()
        return float(h), float(t_end), int(n)

    # -------------------------------------------------------------- components
    def _component(self, name: str, table: dict[str, Any]) -> None:
        kinds = [k for k in KIND_KEYS if k in table]
        mark = len(self.problems)
        if len(kinds) != 1:
            self.problems.append(f"component '{name}' needs exactly one of 'fmu = \"path.fmu\"', "
                                 f"'block = \"module:Class\"' or 'component = \"module:Class\"'"
                                 + (f" (it has {kinds})" if kinds else ""))
        elif kinds[0] == "fmu":
            fmu.load(self, name, table)
        elif kinds[0] == "block":
            block.load(self, name, table)
        else:
            python_class.load(self, name, table)
        if len(self.problems) > mark or name not in self.components:
            self.broken.add(name)

    # -------------------------------------------------------------- recording / analysis
    def _signal(self, text: Any, where: str) -> Endpoint | None:
        ref = self.component_ref(text, where, "signals are")
        if ref is None:
            return None
        comp, name, spec = ref
        var = spec.variables.get(spec.resolve(name))
        if var is None or var.type not in NUMERIC_TYPES or var.causality not in ("input", "output", "local"):
            recordable = [spec.role_of(v.name) for v in spec.variables.values()
                          if v.type in NUMERIC_TYPES and v.causality in ("input", "output")]
            why = f"is a {var.type}, which cannot be recorded" if var is not None and var.type not in NUMERIC_TYPES else (
                f"is a {var.causality}, not a signal" if var is not None and var.type in NUMERIC_TYPES
                else "does not exist" + array_hint(spec.variables, spec.resolve(name)))
            self.problems.append(f"{where}: '{comp}.{name}' {why}; signals of '{comp}': {listing(recordable)}")
            return None
        return Endpoint(comp, name, var.name)

    def _recording(self) -> list[Endpoint]:
        rec_table = self.data.get("recording", {})
        if not isinstance(rec_table, dict) or set(rec_table) - {"signals"}:
            self.problems.append("[recording] may only contain signals = [\"component.variable\", ...]")
            rec_table = {}
        recording: list[Endpoint] = []
        if "signals" in rec_table:
            for s in rec_table["signals"]:
                ep = self._signal(s, "[recording]")
                if ep is not None:
                    recording.append(ep)
        else:
            for comp, spec in self.components.items():
                if isinstance(spec, BlockSpec):
                    recording += [Endpoint(comp, p, p) for p in spec.outputs]
                else:
                    for v in spec.variables.values():
                        if v.causality == "output" and v.type in NUMERIC_TYPES:
                            recording.append(Endpoint(comp, spec.role_of(v.name), v.name))
                    for v in spec.variables.values():
                        if v.causality == "input" and v.type in NUMERIC_TYPES:
                            recording.append(Endpoint(comp, spec.role_of(v.name), v.name))
        return recording

    def _analysis(self, table: Any, recording: list[Endpoint]) -> AnalysisSpec | None:
        found = self.plugin(table, "analysis", "processor", "signals = { role = \"component.variable\" }",
                            "the plant package's post-processor")
        if found is None:
            return None
        target, cls = found
        raw = table.get("signals", {})
        if not isinstance(raw, dict):
            self.problems.append("[analysis] signals must be a table role = \"component.variable\"")
            return None
        required = tuple(getattr(cls, "signals_required", ()))
        allowed = set(required) | set(getattr(cls, "signals_optional", ()))
        unknown = sorted(set(raw) - allowed)
        if unknown:
            self.problems.append(f"[analysis] signals: unknown {unknown}; {target} reads: {listing(allowed)}")
        missing = [k for k in required if k not in raw]
        if missing:
            self.problems.append(f"[analysis] signals misses {missing}; {target} needs {list(required)}")
        signals: dict[str, Endpoint] = {}
        for key, value in raw.items():
            ep = self._signal(value, f"[analysis] signals.{key}")
            if ep is not None:
                signals[key] = ep
        plant = table.get("plant")
        if plant is not None and (plant not in self.components or isinstance(self.components[plant], BlockSpec)):
            stepped = [k for k, v in self.components.items() if not isinstance(v, BlockSpec)]
            self.problems.append(f"[analysis] plant = {plant!r} must name an FMU or Python component: {listing(stepped)}")
            plant = None
        if plant is None:
            first = next((ep.component for ep in signals.values()
                          if not isinstance(self.components[ep.component], BlockSpec)), None)
            plant = first
        settings = {k: v for k, v in table.items() if k not in ("processor", "signals", "plant")}
        bad = kwargs_problems(cls, settings)
        if bad:
            self.problems += [f"[analysis] ({target}): {p}" for p in bad]
        labels = {ep.label for ep in recording}
        for ep in signals.values():
            if ep.label not in labels:
                recording.append(ep)
                labels.add(ep.label)
        return AnalysisSpec(target, cls, signals, plant, settings)

    # -------------------------------------------------------------- resolved copy
    def _resolved(self, h: float, t_end: float, order: list[str], recording: list[Endpoint],
                  analysis: AnalysisSpec | None, initial: InitialSpec | None) -> dict[str, Any]:
        comps: dict[str, Any] = {}
        for name, spec in self.components.items():
            raw = self.data["components"][name]
            if isinstance(spec, FMUSpec):
                entry: dict[str, Any] = {"fmu": str(spec.path)}
                for key in ("parameters", "start", "roles", "starts", "feedthrough"):
                    if raw.get(key):
                        entry[key] = dict(raw[key])
                entry.update({key: raw[key] for key in sorted(FMU_TABLE_KEYS) if key in raw})
            elif isinstance(spec, ClassSpec):
                entry = {"component": spec.target}
                if spec.parameters:
                    entry["parameters"] = dict(spec.parameters)
                for key in ("start", "roles"):
                    if raw.get(key):
                        entry[key] = dict(raw[key])
                if spec.interface:
                    entry["interface"] = str(spec.interface)
            else:
                entry = {"block": spec.target}
                if spec.parameters:
                    entry["parameters"] = dict(spec.parameters)
                if spec.model_from:
                    entry["model_from"] = spec.model_from
                if spec.constants:
                    entry["inputs"] = dict(spec.constants)
            comps[name] = entry
        out: dict[str, Any] = {
            "order": list(order),
            "simulation": {"step": h, "stop_time": t_end},
            "components": comps,
            "recording": {"signals": [ep.label for ep in recording]},
        }
        if initial is not None:
            out["initial"] = {"provider": initial.target, "component": initial.component, **initial.settings}
        if analysis is not None:
            out["analysis"] = {"processor": analysis.target,
                               "signals": {k: v.label for k, v in analysis.signals.items()},
                               **({"plant": analysis.plant} if analysis.plant else {}), **analysis.settings}
        conns = []
        for item in self.data.get("connections", []):
            c = {"from": item["from"], "to": item["to"]}
            if item.get("delay"):
                c["delay"] = int(item["delay"])
            if item.get("convert"):
                c["convert"] = True
            conns.append(c)
        if conns:
            out["connections"] = conns
        return out
