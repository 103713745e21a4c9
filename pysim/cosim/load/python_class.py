"""The Python component loader (``component = "module:Class"``): the class imported and
constructed once (no I/O: ports open at run time), its protocol checked, optionally its
variables checked against a declared interface (an FMU or modelDescription.xml)."""

from __future__ import annotations

from typing import Any

from pysim.cosim.component import protocol_problems
from pysim.cosim.fmu_component import interface_of
from pysim.cosim.load.context import Context
from pysim.cosim.load.fmu import fmu_path, model_description
from pysim.cosim.load.typed import roles_of, typed
from pysim.cosim.plugins import import_target, kwargs_problems, listing
from pysim.cosim.spec import ClassSpec

KEYS = {"component", "parameters", "start", "roles", "interface"}


def load(ctx: Context, name: str, table: dict[str, Any]) -> None:
    """``[components.name] component = "module:Class"``: checked, and added to the context if sound."""
    ctx.unknown_keys(name, table, KEYS, "a Python component")
    target = table["component"]
    cls, problem = import_target(target, "component")
    if problem:
        ctx.problems.append(f"component '{name}': {problem}")
        return
    params = ctx.values(f"components.{name}.parameters", table.get("parameters", {}))
    bad = kwargs_problems(cls, params, skip=("name",))
    if bad:
        ctx.problems += [f"component '{name}' ({target}): {p}" for p in bad]
        return
    try:
        instance = cls(name, **params)
    except Exception as exc:
        ctx.problems.append(f"component '{name}': {target}(name, **parameters) failed: {type(exc).__name__}: {exc}")
        return
    bad = protocol_problems(instance)
    if bad:
        ctx.problems.append(f"component '{name}': {target} does not follow the component protocol "
                            "(pysim.cosim.component): " + "; ".join(bad))
        return
    variables = dict(instance.variables)
    roles = roles_of(ctx, name, table, variables, target)
    spec = ClassSpec(name, variables, roles, target=target, cls=cls, parameters=params)
    if "interface" in table:
        _check_interface(ctx, name, spec, table["interface"])
    typed(ctx, name, spec, "start", table.get("start", {}))
    ctx.add_stepped(spec)


def _check_interface(ctx: Context, name: str, spec: ClassSpec, ref: Any) -> None:
    """A Python component checked against a declared interface (an FMU or modelDescription.xml)."""
    if not isinstance(ref, str):
        ctx.problems.append(f"component '{name}': interface must be a path to an .fmu or modelDescription.xml")
        return
    path = fmu_path(ctx, ref)
    try:
        md = model_description(path)
    except Exception as exc:
        ctx.problems.append(f"component '{name}': cannot read interface {path}: {type(exc).__name__}: {exc}")
        return
    spec.interface = path
    for var in interface_of(md).values():
        if var.causality not in ("input", "output"):
            continue
        mine = spec.variables.get(var.name)
        if mine is None:
            ctx.problems.append(f"component '{name}': the interface {path.name} declares {var.causality} "
                                f"'{var.name}', which {spec.target} lacks; it has: {listing(spec.variables)}")
            continue
        for attr in ("causality", "type", "unit"):
            a, b = getattr(mine, attr), getattr(var, attr)
            if a != b and not (attr == "unit" and (a is None or b is None)):
                ctx.problems.append(f"component '{name}': '{var.name}' has {attr} {a!r} but the interface "
                                    f"{path.name} says {b!r}")


def resolved_entry(spec: ClassSpec, raw: dict[str, Any]) -> dict[str, Any]:
    """The component's table in the resolved description."""
    entry: dict[str, Any] = {"component": spec.target}
    if spec.parameters:
        entry["parameters"] = dict(spec.parameters)
    for key in ("start", "roles"):
        if raw.get(key):
            entry[key] = dict(raw[key])
    if spec.interface:
        entry["interface"] = str(spec.interface)
    return entry
