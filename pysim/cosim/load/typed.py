"""Roles and typed values (``parameters``, ``start``) of a stepped component (an FMU or a Python
component class), checked against its variables' causality and type; what both loaders share."""

from __future__ import annotations

from typing import Any

from pysim.cosim.component import Variable, coerce
from pysim.cosim.load.context import Context, array_hint
from pysim.cosim.plugins import listing
from pysim.cosim.spec import ClassSpec, FMUSpec
from pysim.cosim.starts import assign, hint


def roles_of(ctx: Context, name: str, table: dict[str, Any], variables: dict[str, Variable], what: str) -> dict[str, str]:
    """``roles = {role = "variable"}``, each checked to name one of ``variables``."""
    roles = table.get("roles", {})
    if not isinstance(roles, dict) or not all(isinstance(v, str) for v in roles.values()):
        ctx.problems.append(f"component '{name}': roles must be a table of role = \"variable\"")
        return {}
    for role, var in roles.items():
        if var not in variables:
            ctx.problems.append(f"component '{name}': role '{role}' maps to '{var}', which {what} does not "
                                f"have; its variables: {listing(variables)}")
    return dict(roles)


def values_for(spec: FMUSpec | ClassSpec, var: Variable) -> dict[str, Any]:
    """Where a value of ``var`` is kept: an FMU's parameters are set as parameters; everything
    else (and every value of a Python component, whose ``parameters`` are its constructor's) is
    a start value."""
    return spec.parameters if (var.is_parameter and isinstance(spec, FMUSpec)) else spec.start


def typed(ctx: Context, name: str, spec: FMUSpec | ClassSpec, section: str, values: dict[str, Any],
          direct: set[str] = frozenset()) -> None:
    """parameters/start values checked against each variable's causality and type; a start value
    of a state mapped by ``starts`` goes to its target (pysim.cosim.starts)."""
    settable = [spec.role_of(v.name) for v in spec.variables.values() if v.takes_start]
    for role, value in ctx.values(f"components.{name}.{section}", values).items():
        var = spec.variables.get(spec.resolve(role))
        if var is None:
            if section == "parameters":
                ctx.problems.append(f"component '{name}': no parameter '{role}'; parameters: "
                                    f"{listing(spec.names_with_causality('parameter'))}")
            else:
                ctx.problems.append(f"component '{name}': no variable '{role}'"
                                    f"{array_hint(spec.variables, spec.resolve(role))}; variables that take a "
                                    f"start value: {listing(settable)}")
            continue
        if var.causality == "structuralParameter":
            ctx.problems.append(f"component '{name}': '{role}' is a structural parameter (it sizes the FMU's arrays, "
                                f"laid out at load time from its start value {var.start}); it cannot be set")
            continue
        if section == "parameters" and not var.is_parameter:
            ctx.problems.append(f"component '{name}': '{role}' is not a settable parameter (causality "
                                f"{var.causality}, variability {var.variability}); set states and inputs with 'start'")
            continue
        if section == "start" and var.name in spec.starts:
            var, problem = assign(spec, var, direct)
            if problem:
                ctx.problems.append(f"component '{name}': {problem}")
                continue
        if section == "start" and not var.takes_start:
            ctx.problems.append(f"component '{name}': '{role}' cannot take a start value (causality "
                                f"{var.causality}, initial {var.initial}); variables that can: {listing(settable)}"
                                + hint(spec, var, role))
            continue
        converted, problem = coerce(var, value)
        if problem:
            ctx.problems.append(f"component '{name}': {section} '{role}' {problem}")
            continue
        values_for(spec, var)[var.name] = converted
