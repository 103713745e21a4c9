"""[initial]: a start-state provider (a class of the plant's package) computes a stepped
component's start values from its own parameters and the table's settings, so a scenario stays
right when the plant is swapped or re-parameterized (pysim.cosim.processors has the contract)."""

from __future__ import annotations

from typing import Any

from pysim.cosim.load.context import Context
from pysim.cosim.load.model_values import read_model_values
from pysim.cosim.load.typed import values_for
from pysim.cosim.plugins import listing
from pysim.cosim.spec import InitialSpec
from pysim.cosim.starts import hint


def initial(ctx: Context, table: Any) -> InitialSpec | None:
    """[initial]: a start-state provider sets a component's start values from its own parameters,
    so a scenario stays right when the plant is swapped or re-parameterized."""
    found = ctx.plugin(table, "initial", "provider", "component = \"...\", settings",
                       "the class of the plant's package that computes the start state")
    if found is None:
        return None
    target, cls = found
    name = table.get("component", "plant")
    spec = ctx.stepped.get(name)
    if spec is None:
        ctx.problems.append(f"[initial] component '{name}' is not an FMU or Python component; they are: {listing(ctx.stepped)}")
        return None
    settings = ctx.values("[initial]", {k: v for k, v in table.items() if k not in ("provider", "component")},
                          numbers_only=True)
    required = tuple(getattr(cls, "settings_required", ()))
    allowed = set(required) | set(getattr(cls, "settings_optional", ()))
    unknown = sorted(set(settings) - allowed)
    if unknown:
        ctx.problems.append(f"unknown keys in [initial]: {unknown}; {target} takes: {listing(allowed)}")
    missing = [k for k in required if k not in settings]
    if missing:
        ctx.problems.append(f"[initial] needs {', '.join(missing)} for {target}")
    if unknown or missing:
        return None
    for role in getattr(cls, "states", ()):
        var = spec.variables.get(spec.resolve(role))
        if var is None or not (var.takes_start or var.name in spec.starts):
            ctx.problems.append(f"[initial]: '{name}' has no settable state '{role}' for {target}; map it with roles "
                                f"(variables: {listing(spec.variables)})"
                                + (hint(spec, var, role) if var is not None else ""))
            return None
    initial = InitialSpec(target, cls, name, settings)
    roles = tuple(getattr(cls, "model_parameters", ()))
    try:
        provider = initial.create()
        model = read_model_values(spec, roles) if roles else {}
        state = provider.start_values(model)
    except Exception as exc:  # a missing role or a component that fails to initialize
        ctx.problems.append(f"[initial]: {target} could not compute the start of '{name}': {type(exc).__name__}: {exc}")
        return None
    raw = ctx.data["components"][name]
    clash = _set_twice(ctx, name, spec, raw, state)
    if clash:
        keys = [k for k in (*required, *getattr(cls, "settings_optional", ())) if k in settings]
        role, _, value = next(((r, w, v) for r, w, v in clash if r in keys), clash[0])
        example = f"--set initial.{role}={value}" if role in keys else f"--set initial.{keys[0]}=..." if keys else ""
        ctx.problems.append(
            f"[initial]: {target} sets the start of {', '.join(repr(r) for r, _, _ in clash)} of '{name}', which "
            f"{' and '.join(w for _, w, _ in clash)} also set{'s' if len(clash) == 1 else ''}: the run would start "
            "from one of the two values without a word. Set it one way: move [initial]'s start with its settings "
            f"({', '.join('initial.' + k for k in keys)}{'; e.g. ' + example if example else ''}), or remove the "
            "[initial] table and give every start by hand")
        return None
    for role, value in state.items():
        var = spec.variables.get(spec.resolve(role))
        if var is None or not (var.takes_start or var.name in spec.starts):
            ctx.problems.append(f"[initial]: {target} sets '{role}', which '{name}' cannot take as a start value")
            continue
        var = spec.variables[spec.starts.get(var.name, var.name)]  # a target set by name too: _set_twice
        values_for(spec, var)[var.name] = float(value)
    return initial


def _set_twice(ctx: Context, name: str, spec: Any, raw: dict[str, Any], state: dict[str, Any]) -> list[tuple[str, str, Any]]:
    """(role, where it is also set, the value given there) for each start of ``state`` the component's
    table or an override gives by hand.  Why refused, not ordered: an override of a start was
    overwritten by [initial] without a word, and letting it win would start from a state the
    provider did not compute (its other states are computed for its own value): either way one
    of the two values the user gave is not the start, so the user says which
    (docs/system-format.md).  A value only an included SSP gives is the plant's default, as an
    FMU's own start value is: the provider replaces it."""
    given: dict[str, tuple[str, str]] = {}  # variable name -> (section, key as written)
    for section in ("start", "parameters"):
        values = raw.get(section, {})
        if isinstance(values, dict):
            for key in values:
                if (name, section, key) not in ctx.from_ssp or (name, key) in ctx.overridden:
                    given.setdefault(spec.resolve(key), (section, key))
    out = []
    for role in state:
        var = spec.resolve(role)
        hit = given.get(var) or given.get(spec.starts.get(var, var))
        if hit is None:
            continue
        section, key = hit
        where = (f"the override {name}.{key} (--set {name}.{key}=...)" if (name, key) in ctx.overridden
                 else f"components.{name}.{section}.{key}")
        out.append((role, where, raw[section][key]))
    return out
