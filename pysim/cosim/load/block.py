"""The block loader (``block = "module:Class"``): the class imported and constructed once to
learn its ports (with provisional model parameters read from the stepped component its
``model_from`` names), its protocol checked, its constant inputs checked against its inputs."""

from __future__ import annotations

from typing import Any

from pysim.cosim.block_component import block_interface
from pysim.cosim.blocks import check_block_instance
from pysim.cosim.load.context import Context
from pysim.cosim.load.model_values import read_model_values
from pysim.cosim.plugins import import_target, kwargs_problems, listing
from pysim.cosim.spec import BlockSpec

KEYS = {"block", "parameters", "model_from", "inputs"}


def load(ctx: Context, name: str, table: dict[str, Any]) -> None:
    """``[components.name] block = "module:Class"``: checked, and added to the context if sound.
    Blocks load after every stepped component (see Context)."""
    ctx.unknown_keys(name, table, KEYS, "a block")
    target = table["block"]
    cls, problem = import_target(target, "block")
    if problem:
        ctx.problems.append(f"component '{name}': {problem}")
        return
    params = table.get("parameters", {})
    if not isinstance(params, dict):
        ctx.problems.append(f"components.{name}.parameters must be a table")
        return
    constants = ctx.values(f"components.{name}.inputs", table.get("inputs", {}), numbers_only=True)
    model_parameters = tuple(getattr(cls, "model_parameters", ()) or ())
    bad = kwargs_problems(cls, params, skip=("model",) if model_parameters else ())
    if bad:
        ctx.problems += [f"component '{name}' ({target}): {p}" for p in bad]
        return
    model_from = table.get("model_from")
    spec = BlockSpec(name, {}, {}, target=target, cls=cls, parameters=dict(params), model_from=model_from,
                     constants=constants, model_parameters=model_parameters)
    model: dict[str, float] | None = None
    if model_parameters:
        model = _provisional_model(ctx, name, spec)
        if model is None:
            return
    elif model_from is not None:
        ctx.problems.append(f"component '{name}': model_from is set but {target} declares no model_parameters")
    try:
        instance = spec.create(model)
    except Exception as exc:
        ctx.problems.append(f"component '{name}': {target}(**parameters) failed: {type(exc).__name__}: {exc}")
        return
    bad = check_block_instance(instance)
    if bad:
        ctx.problems.append(f"component '{name}': {target} does not follow the block protocol: " + "; ".join(bad))
        return
    spec.inputs, spec.outputs = tuple(instance.inputs), tuple(instance.outputs)
    spec.variables = block_interface(spec.inputs, spec.outputs, dict(getattr(instance, "units", {}) or {}))
    spec.max_step = getattr(instance, "max_step", None)
    for k in constants:
        if k not in spec.inputs:
            ctx.problems.append(f"component '{name}': constant input '{k}' is not an input of {target}; "
                                f"inputs: {listing(spec.inputs)}")
    ctx.add_block(spec)


def _provisional_model(ctx: Context, name: str, spec: BlockSpec) -> dict[str, float] | None:
    """Model values to construct the block once at load time (to learn its ports).

    The master re-reads the real values from the initialized component; here the declared
    start values (with this file's parameters) are enough, and for parameters without one
    (calculated parameters) the FMU is instantiated briefly to ask it.
    """
    src = spec.model_from
    if isinstance(src, str) and src in ctx.broken:
        return None  # its own error is already listed; no follow-on error here
    plant = ctx.stepped.get(src) if isinstance(src, str) else None
    if plant is None:
        ctx.problems.append(
            f"component '{name}': {spec.target} needs plant parameters {list(spec.model_parameters)}; "
            f"set model_from to one of the FMU components: {listing(ctx.stepped)}"
            + (f" (got {src!r})" if src is not None else ""))
        return None
    missing = [r for r in spec.model_parameters if plant.resolve(r) not in plant.variables]
    if missing:
        ctx.problems.append(
            f"component '{name}': plant '{src}' ({plant.title}) has no variable for required model "
            f"parameter(s) {missing} (add roles = {{{missing[0]} = \"...\"}} to components.{src}); "
            f"its parameters: {listing(plant.names_with_causality('parameter', 'calculatedParameter'))}")
        return None
    values: dict[str, float] = {}
    unknown: list[str] = []
    given = plant.initial_values
    for role in spec.model_parameters:
        var = plant.variables[plant.resolve(role)]
        if var.name in given:
            values[role] = float(given[var.name])
        elif var.causality == "parameter" and var.start is not None:
            values[role] = float(var.start)
        else:
            unknown.append(role)
    if unknown:
        try:
            values.update(read_model_values(plant, unknown))
        except Exception as exc:
            ctx.problems.append(f"component '{name}': could not read {unknown} from '{src}': {exc}")
            return None
    return values


def step_warnings(ctx: Context, h: float) -> None:
    """A block may declare ``max_step`` (s): the largest communication step its discrete-time
    design holds for.  Running coarser is allowed (e.g. a quick look) but said out loud."""
    for name, spec in ctx.blocks.items():
        limit = spec.max_step
        if isinstance(limit, (int, float)) and h > limit:
            ctx.warnings.append(f"step {h:g} s is large for block '{name}' ({spec.target}), whose design holds "
                                f"up to {limit:g} s; results may be inaccurate or unstable")


def resolved_entry(spec: BlockSpec, raw: dict[str, Any]) -> dict[str, Any]:
    """The block's table in the resolved description."""
    entry: dict[str, Any] = {"block": spec.target}
    if spec.parameters:
        entry["parameters"] = dict(spec.parameters)
    if spec.model_from:
        entry["model_from"] = spec.model_from
    if spec.constants:
        entry["inputs"] = dict(spec.constants)
    return entry
