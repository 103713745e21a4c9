"""Overrides (``pysim.load(..., overrides={"plant.b_u": 1e-4})``, CLI ``--set plant.b_u=1e-4``):
parsed from the CLI's text, and routed into the raw tables before anything is validated, so an
override is checked exactly as if the file had said it."""

from __future__ import annotations

import inspect
import tomllib
from pathlib import Path
from typing import Any

from pysim.cosim.errors import SystemFileError
from pysim.cosim.fmu_kinds import TABLE_KEYS as FMU_TABLE_KEYS
from pysim.cosim.load.context import Context, split_ref
from pysim.cosim.load.fmu import model_description_of
from pysim.cosim.plugins import import_target, listing

SECTIONS = ("initial", "analysis", "simulation")  # top-level tables an override may edit


def parse_value(text: str) -> Any:
    """A TOML literal (``0.1``, ``true``, ``nan``, ``"s"``, ``[1, 2]``); anything else is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_override(text: str) -> tuple[str, Any]:
    """``"plant.b_u=0.001"`` -> ``("plant.b_u", 0.001)`` (the CLI's ``--set``)."""
    lhs, sep, rhs = text.partition("=")
    comp, dot, key = lhs.strip().partition(".")
    if not sep or not dot or not comp or not key.strip():
        raise SystemFileError("", [f"override '{text}' must look like component.name=value"])
    return f"{comp}.{key.strip()}", parse_value(rhs.strip())


def apply_overrides(ctx: Context, overrides: dict[str, Any]) -> None:
    """Write each override into the table it belongs to: for an FMU ``parameters`` if the
    variable is a parameter, else ``start``; for a block ``inputs`` if it names a constant input,
    else ``parameters``; for a Python component ``parameters`` if its constructor takes it, else
    ``start``; ``initial.X``, ``analysis.X`` and ``simulation.X`` edit those tables."""
    comps = ctx.data["components"]
    parsed = []
    for key, value in overrides.items():
        ref = split_ref(str(key), list(comps) + list(SECTIONS))
        if ref is None:
            ctx.problems.append(f"override {key!r} must be named component.name (e.g. plant.b_u)")
            continue
        parsed.append((key, *ref, value))
        ctx.overridden.add(ref)
    # "comp.fmu" swaps the FMU (plant swapping); it goes first so that the other
    # overrides of that component are checked against the new FMU.
    for key, comp, name, value in sorted(parsed, key=lambda o: o[2] != "fmu"):
        if comp in SECTIONS:
            table = ctx.data.get(comp)
            if table is None and comp == "simulation":
                table = ctx.data["simulation"] = {}
            if not isinstance(table, dict):
                ctx.problems.append(f"override '{key}': the system has no [{comp}] table")
            else:
                table[name] = value
            continue
        table = comps.get(comp)
        if table is None:
            ctx.problems.append(f"override '{key}': no component '{comp}'; components: {listing(comps)}")
            continue
        if name == "fmu":
            if "fmu" not in table or not isinstance(value, (str, Path)):
                ctx.problems.append(f"override '{key}': only an FMU component takes fmu = \"path.fmu\"")
            else:
                table["fmu"] = str(value)
            continue
        if name in FMU_TABLE_KEYS and "fmu" in table:  # how the FMU runs, not one of its variables
            table[name] = value
            continue
        roles = table.get("roles", {}) if isinstance(table.get("roles", {}), dict) else {}
        if "fmu" in table:
            md = model_description_of(ctx, comp, table, quiet=True)
            if md is None:
                table.setdefault("parameters", {})[name] = value  # the FMU's own error comes later
                continue
            var = {v.name: v for v in md.modelVariables}.get(roles.get(name, name))
            section = "parameters" if var is not None and var.causality == "parameter" else "start"
        elif "block" in table:
            section = "inputs" if name in table.get("inputs", {}) else "parameters"
        else:  # a constructor parameter, else a start value of one of its variables
            section = "parameters" if _is_constructor_parameter(table.get("component"), name) else "start"
        if not isinstance(table.get(section, {}), dict):
            ctx.problems.append(f"override '{key}': components.{comp}.{section} is not a table")
            continue
        table.setdefault(section, {})[name] = value


def _is_constructor_parameter(target: Any, name: str) -> bool:
    cls, problem = import_target(target, "component")
    if problem:
        return True  # the import error is reported with the component
    try:
        return name in inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return True
