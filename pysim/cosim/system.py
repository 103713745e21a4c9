"""Load and validate a system description (TOML) before anything runs.

Why validate everything up front: a co-simulation that fails after ten
minutes because a connection pointed at the wrong variable, or silently
feeds rad/s into a rad input, wastes the run and, worse, can look plausible.
So every check that can be done from the files alone is done here, and each
error names the problem and lists what *is* available.

Format (see also docs/system-format.md)::

    order = ["supervisor", "controller"]   # optional, TOP-LEVEL: must come before the first [table]

    [simulation]
    step = 0.002          # s, fixed communication step h (CLI --step overrides)
    stop_time = 30.0      # s, must be a whole number of steps (CLI --stop-time overrides)

    [components.plant]                      # an FMU (FMI 2.0 Co-Simulation)
    fmu = "${FMU_DIR}/Acrobot.fmu"          # ${FMU_DIR}: the project's built FMUs; other relative
                                            # paths are relative to this TOML file's folder
    parameters = { b_u = 0.001 }            # set before initialization
    start = { q_u = 0.1 }                   # start values (states with initial="exact", inputs)
    roles = { q_u = "phi1" }                # role name -> this FMU's variable name (plant swapping)

    [components.controller]                 # a Python block (see pysim.cosim.blocks)
    block = "pysim.acrobot.vnhc:VNHCController"     # "module:Class" import path
    parameters = { mode = "torque" }        # keyword arguments of the constructor
    model_from = "plant"                    # the block gets model=dict(role -> value) read from this FMU
    inputs = { I = 10.0 }                   # constant inputs (instead of a connection)

    [[connections]]
    from = "plant.q_u"                      # an FMU output or a block output
    to = "controller.q_u"                   # an FMU input or a block input
    delay = 0                               # 1: use the source's value of the previous tick

    [recording]
    signals = ["plant.q_u", "controller.tau"]   # default: every output and every FMU input

    [analysis]                              # which recorded signals mean what, for summary.json
    q_u = "plant.q_u"
    q_a = "plant.q_a"
    p_u = "plant.p_u"
    tau = "plant.tau"                       # optional (e.g. setpoint runs)
    plant = "plant"                         # optional: whose parameters describe the plant
                                            # (default: the component of q_u)

``${FMU_DIR}`` is ``$PYSIM_FMU_DIR`` if set, else ``<repo>/build/fmus`` (where
``python -m fmus build`` puts them), so scenarios in the repo never hard-code
a build location.

Names of FMU variables anywhere (connections, parameters, start, recording,
analysis, model parameters) are *role names*: looked up in ``roles`` first,
then used as the FMU's own name.  This is what lets a scenario swap the plant
FMU without touching the controller.

Checks done at load: unknown keys, components and variables (listing the
available ones); an FMU that is not FMI 2.0 co-simulation; parameters that
are not parameters, start values on variables that cannot take one; wrong
causality (connecting from an input, or to an output); unit mismatch between
connected variables (FMU units from modelDescription.xml, block units from
``Block.units``; only compared when both sides declare one); an input
connected twice; an unconnected block input (an unconnected FMU input is
fine: it keeps its start value); a connection from a block that is evaluated
later (or the same block) without ``delay = 1``; a step that is not > 0 or a
stop time that is not a whole number of steps; a block's model parameter
that the ``model_from`` FMU does not have.

Overrides such as ``"plant.b_u=0.001"`` (CLI ``--set``) are applied before
validation: for an FMU they go to ``parameters`` if the variable is a
parameter, else to ``start``; for a block to ``inputs`` if it names a
constant input, else to ``parameters``.  Values are parsed as TOML literals
(``0.1``, ``true``, ``nan``, ``"text"``), bare words are taken as strings.
"""

from __future__ import annotations

import copy
import importlib
import math
import os
import tomllib
from pathlib import Path
from typing import Any, Sequence

from fmpy.model_description import ModelDescription, read_model_description

from pysim.cosim.blocks import check_block_instance
from pysim.cosim.spec import BlockSpec, Connection, Endpoint, FMUSpec, SystemDescription

REPO_ROOT = Path(__file__).resolve().parents[2]
FMU_DIR_PLACEHOLDER = "${FMU_DIR}"
FMU_DIR_ENV = "PYSIM_FMU_DIR"

TOP_KEYS = {"simulation", "components", "connections", "order", "recording", "analysis", "initial"}
INITIAL_KEYS = {"component", "q_u", "p_u", "I", "qbar_a"}
PLANT_STATES = ("q_u", "q_a", "dq_u", "dq_a")
SIM_KEYS = {"step", "stop_time"}
FMU_KEYS = {"fmu", "parameters", "start", "roles"}
BLOCK_KEYS = {"block", "parameters", "model_from", "inputs"}
CONN_KEYS = {"from", "to", "delay"}
ANALYSIS_SIGNALS = ("q_u", "q_a", "p_u", "tau")
ANALYSIS_REQUIRED = ("q_u", "q_a", "p_u")
SETTABLE_INITIAL = {"exact", "approx"}


class SystemFileError(ValueError):
    """The system description is invalid; the message lists every problem found."""

    def __init__(self, source: str, problems: Sequence[str]) -> None:
        self.problems = list(problems)
        head = f"invalid system description {source}:" if source else "invalid system description:"
        super().__init__(head + "".join(f"\n  - {p}" for p in self.problems))


def default_fmu_dir() -> Path:
    """Where ``${FMU_DIR}`` points: ``$PYSIM_FMU_DIR`` or ``<repo>/build/fmus``."""
    env = os.environ.get(FMU_DIR_ENV)
    return Path(env) if env else REPO_ROOT / "build" / "fmus"


def _listing(names: Sequence[str]) -> str:
    return ", ".join(sorted(names)) if names else "(none)"


# ----------------------------------------------------------------- overrides
def parse_value(text: str) -> Any:
    """A TOML literal (``0.1``, ``true``, ``nan``, ``"s"``, ``[1, 2]``); anything else is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_override(text: str) -> tuple[str, str, Any]:
    """``"plant.b_u=0.001"`` -> ``("plant", "b_u", 0.001)``."""
    lhs, sep, rhs = text.partition("=")
    comp, dot, key = lhs.strip().partition(".")
    if not sep or not dot or not comp or not key.strip():
        raise SystemFileError("", [f"override '{text}' must look like component.name=value"])
    return comp, key.strip(), parse_value(rhs.strip())


# ----------------------------------------------------------------- loading
def load_system(
    path: str | Path,
    overrides: Sequence[str] = (),
    step: float | None = None,
    stop_time: float | None = None,
    fmu_dir: Path | None = None,
) -> SystemDescription:
    """Read a TOML system file and validate it (see module docstring)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SystemFileError(str(path), ["file not found"]) from None
    except tomllib.TOMLDecodeError as exc:
        raise SystemFileError(str(path), [f"not valid TOML: {exc}"]) from None
    return build_system(data, path.parent, str(path), overrides, step, stop_time, fmu_dir)


def build_system(
    data: dict[str, Any],
    base_dir: Path,
    source: str = "<dict>",
    overrides: Sequence[str] = (),
    step: float | None = None,
    stop_time: float | None = None,
    fmu_dir: Path | None = None,
) -> SystemDescription:
    """Validate an already-parsed description (``base_dir`` anchors relative FMU paths)."""
    return _Builder(copy.deepcopy(data), Path(base_dir), source, fmu_dir or default_fmu_dir()).build(
        overrides, step, stop_time
    )


class _Builder:
    """Collects problems stage by stage; later stages need earlier ones to be sound."""

    def __init__(self, data: dict[str, Any], base_dir: Path, source: str, fmu_dir: Path) -> None:
        self.data = data
        self.base_dir = base_dir
        self.source = source
        self.fmu_dir = fmu_dir
        self.problems: list[str] = []
        self.components: dict[str, FMUSpec | BlockSpec] = {}

    def fail_if_new(self, mark: int) -> None:
        if len(self.problems) > mark:
            self.fail_if_problems()

    def fail_if_problems(self) -> None:
        if self.problems:
            raise SystemFileError(self.source, self.problems)

    # -------------------------------------------------------------- top
    def build(self, overrides: Sequence[str], step: float | None, stop_time: float | None) -> SystemDescription:
        data = self.data
        unknown = set(data) - TOP_KEYS
        if unknown:
            self.problems.append(f"unknown top-level keys {sorted(unknown)}; allowed: {_listing(TOP_KEYS)}")
        comps = data.get("components")
        if not isinstance(comps, dict) or not comps:
            self.problems.append("no [components.<name>] tables")
            self.fail_if_problems()
        structural = []
        for name, table in comps.items():
            if "." in name:
                structural.append(f"component name '{name}' must not contain '.'")
            if not isinstance(table, dict):
                structural.append(f"components.{name} must be a table")
        if structural:
            self.problems += structural
            self.fail_if_problems()

        h, t_end, n_ticks = self._simulation(data.get("simulation", {}), step, stop_time)
        self._apply_overrides(overrides)
        # FMUs first: a block's model_from may name an FMU declared after it.
        mark = len(self.problems)
        for name, table in comps.items():
            if "fmu" in table:
                self._component(name, table)
        for name, table in comps.items():
            if "fmu" not in table:
                self._component(name, table)
        # A later stage needs the earlier ones sound; stop only on a stage's own problems.
        self.fail_if_new(mark)
        if "initial" in data:
            self._initial(data["initial"])
            self.fail_if_new(mark)
        mark = len(self.problems)
        order = self._order(data.get("order"))
        self.fail_if_new(mark)
        connections = self._connections(data.get("connections", []), order)
        recording, analysis, plant = self._recording_and_analysis(connections)
        self.fail_if_problems()

        resolved = self._resolved(h, t_end, order, recording, analysis, plant)
        return SystemDescription(
            source=self.source,
            step=h,
            stop_time=t_end,
            n_ticks=n_ticks,
            components=self.components,
            connections=connections,
            order=order,
            recording=recording,
            analysis=analysis,
            analysis_plant=plant,
            resolved=resolved,
        )

    # -------------------------------------------------------------- [simulation]
    def _simulation(self, sim: Any, step: float | None, stop_time: float | None) -> tuple[float, float, int]:
        if not isinstance(sim, dict):
            self.problems.append("[simulation] must be a table")
            sim = {}
        unknown = set(sim) - SIM_KEYS
        if unknown:
            self.problems.append(f"unknown keys in [simulation]: {sorted(unknown)}; allowed: {_listing(SIM_KEYS)}")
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
                f"({t_end / h:.6g} steps); choose e.g. stop_time = {max(n, 1) * h:.12g}"
            )
            self.fail_if_problems()
        return float(h), float(t_end), int(n)

    # -------------------------------------------------------------- overrides
    def _apply_overrides(self, overrides: Sequence[str]) -> None:
        comps = self.data["components"]
        parsed = []
        for text in overrides:
            try:
                parsed.append((text, *parse_override(text)))
            except SystemFileError as exc:
                self.problems += exc.problems
        # "comp.fmu=path" swaps the FMU (plant swapping); it goes first so that the other
        # overrides of that component are checked against the new FMU.
        for text, comp, key, value in sorted(parsed, key=lambda o: o[2] != "fmu"):
            if comp == "initial":  # "initial.I=20": the [initial] table is overridable too
                initial = self.data.get("initial")
                if not isinstance(initial, dict):
                    self.problems.append(f"override '{text}': the system has no [initial] table")
                else:
                    initial[key] = value
                continue
            table = comps.get(comp)
            if table is None:
                self.problems.append(f"override '{text}': no component '{comp}'; components: {_listing(list(comps))}")
                continue
            if key == "fmu":
                if "fmu" not in table or not isinstance(value, str):
                    self.problems.append(f"override '{text}': only an FMU component takes fmu = \"path.fmu\"")
                else:
                    table["fmu"] = value
                continue
            if "fmu" in table:
                md = self._model_description(comp, table)
                if md is None:
                    continue
                var = {v.name: v for v in md.modelVariables}.get(table.get("roles", {}).get(key, key))
                section = "parameters" if var is not None and var.causality == "parameter" else "start"
            else:
                section = "inputs" if key in table.get("inputs", {}) else "parameters"
            table.setdefault(section, {})[key] = value

    # -------------------------------------------------------------- components
    def _fmu_path(self, ref: str) -> Path:
        if ref.startswith(FMU_DIR_PLACEHOLDER):
            return (self.fmu_dir / ref[len(FMU_DIR_PLACEHOLDER):].lstrip("/\\")).resolve()
        p = Path(ref)
        return (p if p.is_absolute() else self.base_dir / p).resolve()

    _md_cache: dict[tuple[Path, int], ModelDescription] = {}

    def _model_description(self, name: str, table: dict[str, Any]) -> ModelDescription | None:
        ref = table.get("fmu")
        if not isinstance(ref, str):
            self.problems.append(f"components.{name}.fmu must be a path string")
            return None
        path = self._fmu_path(ref)
        if not path.is_file():
            hint = " (build the project's FMUs with: python -m fmus build)" if ref.startswith(FMU_DIR_PLACEHOLDER) else ""
            self.problems.append(f"component '{name}': FMU file not found: {path}{hint}")
            return None
        key = (path, path.stat().st_mtime_ns)
        md = self._md_cache.get(key)
        if md is None:
            try:
                md = read_model_description(str(path))
            except Exception as exc:
                self.problems.append(f"component '{name}': cannot read {path}: {exc}")
                return None
            self._md_cache[key] = md
        return md

    def _component(self, name: str, table: dict[str, Any]) -> None:
        has_fmu, has_block = "fmu" in table, "block" in table
        if has_fmu == has_block:
            self.problems.append(f"component '{name}' needs exactly one of 'fmu = \"path.fmu\"' or 'block = \"module:Class\"'")
            return
        if has_fmu:
            self._fmu_component(name, table)
        else:
            self._block_component(name, table)

    def _numbers(self, where: str, values: Any) -> dict[str, float]:
        if not isinstance(values, dict):
            self.problems.append(f"{where} must be a table of name = number")
            return {}
        out: dict[str, float] = {}
        for k, v in values.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                self.problems.append(f"{where}.{k} must be a number, got {v!r}")
            else:
                out[k] = float(v)
        return out

    def _fmu_component(self, name: str, table: dict[str, Any]) -> None:
        unknown = set(table) - FMU_KEYS
        if unknown:
            hint = " (constant inputs of an FMU are 'start' values)" if "inputs" in unknown else ""
            self.problems.append(f"component '{name}': unknown keys {sorted(unknown)}; allowed for an FMU: {_listing(FMU_KEYS)}{hint}")
        md = self._model_description(name, table)
        if md is None:
            return
        path = self._fmu_path(table["fmu"])
        if md.fmiVersion != "2.0":
            self.problems.append(f"component '{name}': {path.name} is FMI {md.fmiVersion}; only FMI 2.0 is supported")
            return
        if md.coSimulation is None:
            self.problems.append(
                f"component '{name}': {path.name} is not a co-simulation FMU (it only offers Model Exchange); "
                "rebuild it with the Co-Simulation interface"
            )
            return
        variables = {v.name: v for v in md.modelVariables}
        roles = table.get("roles", {})
        if not isinstance(roles, dict) or not all(isinstance(v, str) for v in roles.values()):
            self.problems.append(f"component '{name}': roles must be a table of role = \"fmu_variable\"")
            roles = {}
        for role, var in roles.items():
            if var not in variables:
                self.problems.append(
                    f"component '{name}': role '{role}' maps to '{var}', which {path.name} does not have; "
                    f"its variables: {_listing(list(variables))}"
                )
        spec = FMUSpec(name, path, md, {}, {}, dict(roles), variables)
        for role, value in self._numbers(f"components.{name}.parameters", table.get("parameters", {})).items():
            var = variables.get(spec.resolve(role))
            if var is None:
                self.problems.append(
                    f"component '{name}': no parameter '{role}'; parameters of {path.name}: "
                    f"{_listing(spec.names_with_causality('parameter'))}"
                )
            elif var.causality != "parameter" or var.variability not in ("fixed", "tunable"):
                self.problems.append(
                    f"component '{name}': '{role}' is not a settable parameter (causality {var.causality}, "
                    f"variability {var.variability}); set states and inputs with 'start'"
                )
            elif var.type != "Real":
                self.problems.append(f"component '{name}': parameter '{role}' is {var.type}; only Real is supported")
            else:
                spec.parameters[var.name] = value
        for role, value in self._numbers(f"components.{name}.start", table.get("start", {})).items():
            var = variables.get(spec.resolve(role))
            settable = [v.name for v in md.modelVariables if v.causality == "input" or v.initial in SETTABLE_INITIAL]
            if var is None:
                self.problems.append(f"component '{name}': no variable '{role}'; variables that take a start value: {_listing(settable)}")
            elif var.causality == "parameter":
                spec.parameters[var.name] = value
            elif var.name not in settable:
                self.problems.append(
                    f"component '{name}': '{role}' cannot take a start value (causality {var.causality}, initial "
                    f"{var.initial}); variables that can: {_listing(settable)}"
                )
            else:
                spec.start[var.name] = value
        self.components[name] = spec

    def _initial(self, table: Any) -> None:
        """[initial]: start the plant on the VNHC constraint manifold at the paper's (q_u, p_u).

        The plant's states follow from its own parameters (read from the FMU, overrides applied),
        so a scenario stays right when the plant is swapped or re-parameterized.
        """
        from pysim.acrobot.dynamics import INERTIAL_ROLES
        from pysim.acrobot.manifold import on_manifold

        if not isinstance(table, dict):
            self.problems.append("[initial] must be a table: component, q_u, p_u, I (and qbar_a)")
            return
        unknown = set(table) - INITIAL_KEYS
        if unknown:
            self.problems.append(f"unknown keys in [initial]: {sorted(unknown)}; allowed: {_listing(INITIAL_KEYS)}")
        values = self._numbers("[initial]", {k: v for k, v in table.items() if k != "component"})
        missing = [k for k in ("q_u", "p_u", "I") if k not in values]
        if missing:
            self.problems.append(f"[initial] needs {', '.join(missing)} (the point (q_u, p_u) and the VNHC gain I)")
            return
        name = table.get("component", "plant")
        spec = self.components.get(name)
        if not isinstance(spec, FMUSpec):
            self.problems.append(f"[initial] component '{name}' is not an FMU component; FMUs: {_listing(self._fmu_names())}")
            return
        for role in PLANT_STATES:
            var = spec.variables.get(spec.resolve(role))
            if var is None or var.initial not in SETTABLE_INITIAL:
                self.problems.append(
                    f"[initial]: the plant '{name}' has no settable state '{role}'; map it with roles "
                    f"(variables: {_listing(list(spec.variables))})"
                )
                return
        try:
            model = read_model_values(spec, INERTIAL_ROLES)
        except Exception as exc:  # a missing role or an FMU that fails to initialize
            self.problems.append(f"[initial]: cannot read the parameters {', '.join(INERTIAL_ROLES)} of '{name}': {exc}")
            return
        state = on_manifold(model, values["q_u"], values["p_u"], values["I"], values.get("qbar_a", 1.0))
        for role, value in state.items():
            spec.start[spec.resolve(role)] = value

    def _fmu_names(self) -> list[str]:
        """The FMU components validated so far (for error messages)."""
        return [k for k, v in self.components.items() if isinstance(v, FMUSpec)]

    def _block_component(self, name: str, table: dict[str, Any]) -> None:
        unknown = set(table) - BLOCK_KEYS
        if unknown:
            self.problems.append(f"component '{name}': unknown keys {sorted(unknown)}; allowed for a block: {_listing(BLOCK_KEYS)}")
        target = table["block"]
        cls = self._import(name, target)
        if cls is None:
            return
        params = table.get("parameters", {})
        if not isinstance(params, dict):
            self.problems.append(f"components.{name}.parameters must be a table")
            return
        constants = self._numbers(f"components.{name}.inputs", table.get("inputs", {}))
        model_parameters = tuple(getattr(cls, "model_parameters", ()) or ())
        model_from = table.get("model_from")
        spec = BlockSpec(name, target, cls, dict(params), model_from, constants, model_parameters=model_parameters)
        model: dict[str, float] | None = None
        if model_parameters:
            model = self._provisional_model(name, spec)
            if model is None:
                return
        elif model_from is not None:
            self.problems.append(f"component '{name}': model_from is set but {target} declares no model_parameters")
        try:
            instance = spec.create(model)
        except Exception as exc:
            self.problems.append(f"component '{name}': {target}(**parameters) failed: {type(exc).__name__}: {exc}")
            return
        bad = check_block_instance(instance)
        if bad:
            self.problems.append(f"component '{name}': {target} does not follow the block protocol: " + "; ".join(bad))
            return
        spec.inputs, spec.outputs = tuple(instance.inputs), tuple(instance.outputs)
        spec.units = dict(getattr(instance, "units", {}) or {})
        for k in constants:
            if k not in spec.inputs:
                self.problems.append(f"component '{name}': constant input '{k}' is not an input of {target}; inputs: {_listing(spec.inputs)}")
        self.components[name] = spec

    def _import(self, name: str, target: Any) -> type | None:
        if not isinstance(target, str) or ":" not in target:
            self.problems.append(f"component '{name}': block must be \"module:Class\", got {target!r}")
            return None
        module_name, _, attr = target.partition(":")
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:
            self.problems.append(f"component '{name}': cannot import module '{module_name}': {type(exc).__name__}: {exc}")
            return None
        cls = getattr(module, attr, None)
        if cls is None:
            public = [n for n in dir(module) if not n.startswith("_") and isinstance(getattr(module, n), type)]
            self.problems.append(f"component '{name}': module '{module_name}' has no '{attr}'; its classes: {_listing(public)}")
            return None
        return cls

    def _provisional_model(self, name: str, spec: BlockSpec) -> dict[str, float] | None:
        """Model values to construct the block once at load time (to learn its ports).

        The master re-reads the real values from the initialized FMU; here the
        declared start values (with this file's parameters) are enough, and
        for parameters without one (calculated parameters) the FMU is
        instantiated briefly to ask it.
        """
        src = spec.model_from
        plant = self.components.get(src) if isinstance(src, str) else None
        if not isinstance(plant, FMUSpec):
            fmus = self._fmu_names()
            self.problems.append(
                f"component '{name}': {spec.target} needs plant parameters {list(spec.model_parameters)}; "
                f"set model_from to one of the FMU components: {_listing(fmus)}"
                + (f" (got {src!r})" if src is not None else "")
            )
            return None
        missing = [r for r in spec.model_parameters if plant.resolve(r) not in plant.variables]
        if missing:
            self.problems.append(
                f"component '{name}': plant '{src}' ({plant.path.name}) has no variable for required model "
                f"parameter(s) {missing} (add roles = {{{missing[0]} = \"...\"}} to components.{src}); "
                f"its parameters: {_listing(plant.names_with_causality('parameter', 'calculatedParameter'))}"
            )
            return None
        values: dict[str, float] = {}
        unknown: list[str] = []
        for role in spec.model_parameters:
            var = plant.variables[plant.resolve(role)]
            if var.name in plant.parameters:
                values[role] = plant.parameters[var.name]
            elif var.causality == "parameter" and var.start is not None:
                values[role] = float(var.start)
            else:
                unknown.append(role)
        if unknown:
            try:
                values.update(read_model_values(plant, unknown))
            except Exception as exc:
                self.problems.append(f"component '{name}': could not read {unknown} from '{src}': {exc}")
                return None
        return values

    # -------------------------------------------------------------- order
    def _order(self, order: Any) -> list[str]:
        blocks = [k for k, v in self.components.items() if isinstance(v, BlockSpec)]
        if order is None:
            return blocks
        if not isinstance(order, list) or not all(isinstance(x, str) for x in order):
            self.problems.append("order must be a list of block names")
            return []
        for x in order:
            if x not in self.components:
                self.problems.append(f"order: no component '{x}'; blocks: {_listing(blocks)}")
            elif x not in blocks:
                self.problems.append(f"order: '{x}' is an FMU; only blocks are ordered (FMUs step together after them)")
        dup = sorted({x for x in order if order.count(x) > 1})
        if dup:
            self.problems.append(f"order lists {dup} more than once")
        missing = [b for b in blocks if b not in order]
        if missing:
            self.problems.append(f"order does not list the blocks {missing}")
        return list(order)

    # -------------------------------------------------------------- connections
    def _component_ref(self, text: Any, where: str, what: str) -> tuple[str, str, FMUSpec | BlockSpec] | None:
        """``"component.variable"`` -> (component, variable, its spec), or a problem noted."""
        if not isinstance(text, str) or "." not in text:
            self.problems.append(f"{where}: {what} \"component.variable\", got {text!r}")
            return None
        comp, _, name = text.partition(".")
        spec = self.components.get(comp)
        if spec is None:
            self.problems.append(f"{where}: no component '{comp}'; components: {_listing(list(self.components))}")
            return None
        return comp, name, spec

    def _endpoint(self, text: Any, where: str, direction: str) -> Endpoint | None:
        """Parse and check one side of a connection (direction 'from' or 'to')."""
        ref = self._component_ref(text, where, f"'{direction}' must be")
        if ref is None:
            return None
        comp, name, spec = ref
        wanted = "output" if direction == "from" else "input"
        if isinstance(spec, BlockSpec):
            ports = spec.outputs if direction == "from" else spec.inputs
            if name in ports:
                return Endpoint(comp, name, name)
            other = spec.inputs if direction == "from" else spec.outputs
            why = f"'{name}' is an {'input' if direction == 'from' else 'output'} of block '{comp}', a connection goes from an output to an input" if name in other else f"block '{comp}' has no {wanted} '{name}'"
            self.problems.append(f"{where}: {why}; {wanted}s of '{comp}': {_listing(ports)}")
            return None
        var = spec.variables.get(spec.resolve(name))
        available = spec.names_with_causality(wanted)
        if var is None:
            self.problems.append(
                f"{where}: FMU component '{comp}' ({spec.path.name}) has no variable '{name}'"
                + (f" (role -> '{spec.resolve(name)}')" if name in spec.roles else "")
                + f"; its {wanted}s: {_listing(available)}"
            )
            return None
        if var.causality != wanted:
            self.problems.append(
                f"{where}: cannot connect {direction} '{text}': it has causality '{var.causality}' "
                f"(a connection goes from an output to an input); {wanted}s of '{comp}': {_listing(available)}"
            )
            return None
        if var.type != "Real":
            self.problems.append(f"{where}: '{text}' is {var.type}; only Real signals can be connected")
            return None
        return Endpoint(comp, name, var.name)

    def _unit(self, ep: Endpoint) -> str | None:
        spec = self.components[ep.component]
        unit = spec.unit(ep.name)
        return unit.replace(" ", "") if unit else None

    def _connections(self, raw: Any, order: list[str]) -> list[Connection]:
        if not isinstance(raw, list):
            self.problems.append("connections must be an array of tables: [[connections]] from = ..., to = ...")
            return []
        position = {b: i for i, b in enumerate(order)}
        result: list[Connection] = []
        driven: dict[tuple[str, str], str] = {}
        attempted: set[str] = set()  # 'to' of every connection, even broken ones: no second error for those
        for comp, spec in self.components.items():
            if isinstance(spec, BlockSpec):
                for k in spec.constants:
                    driven[(comp, k)] = f"constant {spec.constants[k]} (components.{comp}.inputs)"
        for i, item in enumerate(raw):
            where = f"connection #{i + 1}"
            if not isinstance(item, dict):
                self.problems.append(f"{where} must be a table")
                continue
            if "from" in item and "to" in item:
                where += f" ({item['from']} -> {item['to']})"
            attempted.add(str(item.get("to")))
            unknown = set(item) - CONN_KEYS
            if unknown:
                hint = "; a top-level 'order = [...]' must be written before the first [table]" if "order" in unknown else ""
                self.problems.append(f"{where}: unknown keys {sorted(unknown)}; allowed: {_listing(CONN_KEYS)}{hint}")
            src = self._endpoint(item.get("from"), where, "from")
            dst = self._endpoint(item.get("to"), where, "to")
            delay = item.get("delay", 0)
            if delay not in (0, 1) or isinstance(delay, bool):
                self.problems.append(f"{where}: delay must be 0 or 1, got {delay!r}")
                continue
            if src is None or dst is None:
                continue
            u_src, u_dst = self._unit(src), self._unit(dst)
            if u_src and u_dst and u_src != u_dst:
                self.problems.append(f"{where}: unit mismatch: {src.label} is in '{u_src}' but {dst.label} expects '{u_dst}'")
            key = (dst.component, dst.var)
            if key in driven:
                self.problems.append(f"{where}: input {dst.label} is already driven by {driven[key]}")
                continue
            driven[key] = src.label
            if src.component in position and dst.component in position and not delay:
                if position[src.component] >= position[dst.component]:
                    self.problems.append(
                        f"{where}: block '{src.component}' is evaluated {'at the same time as' if src.component == dst.component else 'after'} "
                        f"'{dst.component}' (order {order}); add delay = 1 to use its previous-tick value, or reorder"
                    )
            result.append(Connection(src, dst, int(delay)))
        for comp, spec in self.components.items():
            if isinstance(spec, BlockSpec):
                for port in spec.inputs:
                    if (comp, port) not in driven and f"{comp}.{port}" not in attempted:
                        self.problems.append(
                            f"block input {comp}.{port} is not connected; connect it or give it a constant "
                            f"in [components.{comp}.inputs] {port} = ..."
                        )
        return result

    # -------------------------------------------------------------- recording / analysis
    def _signal(self, text: Any, where: str) -> Endpoint | None:
        ref = self._component_ref(text, where, "signals are")
        if ref is None:
            return None
        comp, name, spec = ref
        if isinstance(spec, BlockSpec):
            if name in spec.inputs or name in spec.outputs:
                return Endpoint(comp, name, name)
            self.problems.append(f"{where}: block '{comp}' has no port '{name}'; ports: {_listing(spec.inputs + spec.outputs)}")
            return None
        var = spec.variables.get(spec.resolve(name))
        if var is None or var.type != "Real":
            self.problems.append(
                f"{where}: FMU component '{comp}' has no Real variable '{name}'; outputs: "
                f"{_listing(spec.names_with_causality('output'))}, inputs: {_listing(spec.names_with_causality('input'))}"
            )
            return None
        return Endpoint(comp, name, var.name)

    def _recording_and_analysis(self, connections: list[Connection]) -> tuple[list[Endpoint], dict[str, Endpoint], str | None]:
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
                if isinstance(spec, FMUSpec):
                    for name in spec.names_with_causality("output") + spec.names_with_causality("input"):
                        recording.append(Endpoint(comp, name, spec.resolve(name)))
                else:
                    recording += [Endpoint(comp, p, p) for p in spec.outputs]
        ana_table = self.data.get("analysis", {})
        analysis: dict[str, Endpoint] = {}
        plant: str | None = None
        if not isinstance(ana_table, dict):
            self.problems.append("[analysis] must be a table")
            ana_table = {}
        for key, value in ana_table.items():
            if key == "plant":
                if not isinstance(self.components.get(value), FMUSpec):
                    fmus = self._fmu_names()
                    self.problems.append(f"[analysis] plant = {value!r} must name an FMU component: {_listing(fmus)}")
                else:
                    plant = value
            elif key in ANALYSIS_SIGNALS:
                ep = self._signal(value, f"[analysis] {key}")
                if ep is not None:
                    analysis[key] = ep
            else:
                self.problems.append(f"[analysis] unknown key '{key}'; allowed: {_listing(list(ANALYSIS_SIGNALS) + ['plant'])}")
        if ana_table:
            missing = [k for k in ANALYSIS_REQUIRED if k not in ana_table]
            if missing:
                self.problems.append(f"[analysis] misses {missing}; the summary needs {list(ANALYSIS_REQUIRED)} (tau is optional)")
            if plant is None and "q_u" in analysis and isinstance(self.components[analysis["q_u"].component], FMUSpec):
                plant = analysis["q_u"].component
        labels = {ep.label for ep in recording}
        for ep in analysis.values():
            if ep.label not in labels:
                recording.append(ep)
                labels.add(ep.label)
        seen: set[str] = set()
        unique = [ep for ep in recording if not (ep.label in seen or seen.add(ep.label))]
        return unique, analysis, plant

    # -------------------------------------------------------------- resolved copy
    def _resolved(self, h: float, t_end: float, order: list[str], recording: list[Endpoint],
                  analysis: dict[str, Endpoint], plant: str | None) -> dict[str, Any]:
        comps: dict[str, Any] = {}
        for name, spec in self.components.items():
            raw = self.data["components"][name]
            if isinstance(spec, FMUSpec):
                entry: dict[str, Any] = {"fmu": str(spec.path)}
                for key in ("parameters", "start", "roles"):
                    if raw.get(key):
                        entry[key] = dict(raw[key])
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
        if analysis:
            out["analysis"] = {k: v.label for k, v in analysis.items()} | ({"plant": plant} if plant else {})
        if "initial" in self.data:
            out["initial"] = dict(self.data["initial"])
        conns = []
        for item in self.data.get("connections", []):
            c = {"from": item["from"], "to": item["to"]}
            if item.get("delay"):
                c["delay"] = int(item["delay"])
            conns.append(c)
        if conns:
            out["connections"] = conns
        return out


def read_model_values(plant: FMUSpec, roles: Sequence[str]) -> dict[str, float]:
    """Instantiate ``plant`` briefly, enter initialization mode and read ``roles``.

    Used at load time only for parameters the modelDescription gives no value
    for (e.g. calculated parameters of a derived model).
    """
    from pysim.cosim.fmu_component import FMUComponent

    comp = FMUComponent(plant.name, plant.path, plant.md)
    comp.instantiate()
    try:
        comp.enter_initialization(0.0, 1.0, plant.initial_values)
        values = comp.get([plant.resolve(r) for r in roles])
        return {r: float(v) for r, v in zip(roles, values)}
    finally:
        comp.close()
