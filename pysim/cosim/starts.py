"""``starts = { theta = "theta_0" }``: where a component's start values go when its states take none.

Why a second mapping beside ``roles``: many exporters (Simulink, hand-written C FMUs, some
Modelica tools) give the states no start value (``initial="calculated"``) and set the initial
state through parameters of their own.  A role maps one name to one variable, and ``theta``
must stay the output that the controller and the analysis read; so the *start* of ``theta``
needs its own target.  With the mapping, a start value written for a state by any route (an
``[initial]`` provider, ``start = {...}``, ``--set comp.theta=...``, a batch varying
``initial.*``) is set on its target instead, before initialization, as a PyFMI or OMSimulator
user would set ``theta_0`` by hand.

Everything is checked at load time, each problem naming what is wrong and the candidates:
the key must be a state of the component (a variable it computes, not a parameter or input;
one its modelDescription lists under ``<Derivatives>`` when it lists any), the target must
exist, be settable before initialization, not be a state itself, have the state's type and,
when both declare one, its unit.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import Any

from pysim.cosim.component import Variable
from pysim.cosim.plugins import listing

__all__ = ["parse_starts", "states_of", "settable", "assign", "written_directly", "verify", "describe", "hint"]


def states_of(spec: Any) -> list[str]:
    """An FMU's own names of its states: those its modelDescription lists under ``<Derivatives>``
    if it lists any (a Co-Simulation FMU need not), else every Real output or local."""
    declared = [v.derivative.name for v in spec.md.modelVariables if getattr(v, "derivative", None) is not None]
    if declared:
        return [n for n in declared if n in spec.variables]
    return [v.name for v in spec.variables.values() if v.type == "Real" and v.causality in ("output", "local")]


def settable(var: Variable) -> bool:
    """Can a value be set before initialization and be the one the run starts from (FMI 2.0, Table 2:
    a fixed or tunable parameter, an input, or an exact/approx variable that is not a constant)."""
    return var.takes_start and var.variability != "constant"


def _units_differ(a: Variable, b: Variable) -> bool:
    ua = a.unit.replace(" ", "") if a.unit else None
    ub = b.unit.replace(" ", "") if b.unit else None
    return bool(ua and ub and ua != ub)


def _candidates(spec: Any, state: Variable, role: str, states: list[str]) -> list[str]:
    """Where the start of ``state`` could go: settable variables of its type whose names contain the
    state's name or role (``theta`` -> ``theta_0``), else the closest names, else all."""
    pool = [v for v in spec.variables.values() if settable(v) and v.type == state.type and v.name not in states
            and not _units_differ(v, state)]
    keys = {state.name.lower(), role.lower()}
    named = [v.name for v in pool if any(k in v.name.lower() for k in keys)]
    if named:
        return named
    close = difflib.get_close_matches(state.name, [v.name for v in pool], n=5, cutoff=0.5)
    return close or [v.name for v in pool]


def parse_starts(component: str, raw: Any, spec: Any) -> tuple[dict[str, str], list[str]]:
    """``starts`` of a component's table -> (state's own name -> target's own name, problems)."""
    where = f"component '{component}': starts"
    if raw is None:
        return {}, []
    if not isinstance(raw, Mapping) or not all(isinstance(v, str) for v in raw.values()):
        return {}, [f"{where} must be a table of state = \"variable that sets its start\", "
                    "e.g. starts = { theta = \"theta_0\" }"]
    states = states_of(spec)
    shown_states = listing([spec.role_of(s) for s in states])
    problems: list[str] = []
    mapping: dict[str, str] = {}
    key_of: dict[str, str] = {}
    for key, target_name in raw.items():
        var = spec.variables.get(spec.resolve(key))
        if var is None:
            problems.append(f"{where}: '{key}' is not a variable of '{component}' ({spec.title}); "
                            f"its states: {shown_states}")
            continue
        label = f"'{key}'" + ("" if var.name == key else f" ('{var.name}')")
        if var.name not in states:
            kind = (f"{'an' if var.causality == 'input' else 'a'} {var.causality}: it takes its own value"
                    if var.causality in ("parameter", "calculatedParameter", "input")
                    else "not a state" + (" (not listed under <Derivatives> in its modelDescription)"
                                          if var.causality in ("output", "local") else ""))
            problems.append(f"{where}: {label} is {kind}; starts maps a state to the variable that sets its "
                            f"start; states of '{component}': {shown_states}")
            continue
        if var.name in key_of:
            problems.append(f"{where}: '{key}' and '{key_of[var.name]}' are the same state '{var.name}'; map it once")
            continue
        key_of[var.name] = key
        target = spec.variables.get(spec.resolve(target_name))
        ask = f"{where}.{key} = \"{target_name}\""
        if target is None:
            found = _candidates(spec, var, key, states)
            problems.append(f"{ask}: '{component}' has no variable '{target_name}'; candidates for the start of "
                            f"'{key}': {listing(found)}")
            continue
        if target.name == var.name:
            problems.append(f"{ask}: maps the state to itself"
                            + ("; it takes a start value of its own, so leave it out of starts" if settable(var)
                               else f"; candidates: {listing(_candidates(spec, var, key, states))}"))
            continue
        if target.name in states:
            problems.append(f"{ask}: '{target.name}' is a state itself (the start of '{spec.role_of(target.name)}'), "
                            f"not the variable that sets the start of '{key}'; candidates: "
                            f"{listing(_candidates(spec, var, key, states))}")
            continue
        if not settable(target):
            problems.append(f"{ask}: '{target.name}' cannot be set before initialization (causality "
                            f"{target.causality}, variability {target.variability}, initial {target.initial}); "
                            f"candidates: {listing(_candidates(spec, var, key, states))}")
            continue
        if target.type != var.type:
            problems.append(f"{ask}: type mismatch: '{var.name}' is {var.type} but '{target.name}' is {target.type}; "
                            f"candidates: {listing(_candidates(spec, var, key, states))}")
            continue
        if _units_differ(target, var):
            problems.append(f"{ask}: unit mismatch: '{var.name}' is in '{var.unit}' but '{target.name}' in "
                            f"'{target.unit}'; candidates: {listing(_candidates(spec, var, key, states))}")
            continue
        if target.name in mapping.values():
            other = next(s for s, t in mapping.items() if t == target.name)
            problems.append(f"{ask}: '{target.name}' already sets the start of '{key_of[other]}'; each state needs "
                            "its own target")
            continue
        mapping[var.name] = target.name
    return mapping, problems


def written_directly(spec: Any, table: Mapping[str, Any]) -> set[str]:
    """Own names of the variables the component's table sets by name in ``parameters`` and ``start``,
    as opposed to through the mapping (a state's start value)."""
    names: set[str] = set()
    for section in ("parameters", "start"):
        values = table.get(section, {})
        if isinstance(values, Mapping):
            for key in values:
                var = spec.variables.get(spec.resolve(key))
                if var is not None and var.name not in spec.starts:
                    names.add(var.name)
    return names


def assign(spec: Any, var: Variable, direct: set[str]) -> tuple[Variable, str | None]:
    """(the variable a start value for ``var`` is set on, None), or a problem if the file also sets
    that target by name: the run would then start from one of two values, silently."""
    target = spec.variables[spec.starts.get(var.name, var.name)]
    if target.name != var.name and target.name in direct:
        role = spec.role_of(var.name)
        return target, (f"'{target.name}' is set by name and also as the start of '{role}' "
                        f"(starts = {{ {role} = \"{target.name}\" }}); set it one way")
    return target, None


_verified: set[tuple] = set()  # (FMU file version, mapping) whose targets were seen to set their states


def verify(spec: Any) -> list[str]:
    """Problems if an FMU's states do not start from their targets: instantiated briefly, its
    parameters and start values set, in initialization mode each mapped state must equal the
    value of its target.

    Why at load: every static check passes for two swapped targets of the same type and unit
    (``q = "phi_0"``), and the run would start from a wrong state without a word.  The master
    reads the outputs in initialization mode (the blocks' first tick), so this is the value the
    run starts from.  Whether a target sets a state is a property of the FMU file, not of the
    values, so it is checked once per file version and mapping in a process (a batch worker
    loads the same plant for every run; an instantiation costs about as much as the rest of
    the load).  A state whose value equals its target's by chance passes that once.
    """
    if not spec.starts:
        return []
    stat = spec.path.stat()
    key = (str(spec.path), stat.st_size, stat.st_mtime_ns, tuple(sorted(spec.starts.items())))
    if key in _verified:
        return []
    states, targets = list(spec.starts), list(spec.starts.values())
    comp = spec.create()
    try:
        comp.instantiate()
        comp.setup(0.0, 1.0, spec.initial_values)
        values = comp.get(states + targets)
    except Exception as exc:
        return [f"component '{spec.name}': could not check its starts (instantiate, set the start values, enter "
                f"initialization): {type(exc).__name__}: {exc}"]
    finally:
        comp.close()
    problems = []
    for state, target, got, want in zip(states, targets, values[:len(states)], values[len(states):], strict=True):
        if not math.isclose(got, want, rel_tol=1e-12, abs_tol=1e-12):
            problems.append(f"component '{spec.name}': starts.{spec.role_of(state)} = \"{target}\": in initialization "
                            f"mode '{state}' is {got!r}, not the {want!r} of '{target}'; '{target}' does not set the "
                            f"start of '{state}' (is it another state's?); candidates: "
                            f"{listing(_candidates(spec, spec.variables[state], spec.role_of(state), states_of(spec)))}")
    if not problems:
        _verified.add(key)
    return problems


def describe(spec: Any) -> str:
    """``pysim check``'s line: each state, the variable its start goes to, and the value set there."""
    values = spec.initial_values
    parts = []
    for state, target in spec.starts.items():
        value = values.get(target, spec.variables[target].start)
        parts.append(f"{spec.role_of(state)} ({state}) <- {target}" + (f" = {value!r}" if value is not None else ""))
    return "starts (a state's start value is set on): " + ", ".join(parts)


def hint(spec: Any, var: Variable, role: str) -> str:
    """For a state that cannot take a start value: "; map it with starts = {...}" and the candidates
    (nothing for a variable that is not a state, or for a Python component, which has no starts)."""
    if getattr(spec, "md", None) is None:
        return ""
    states = states_of(spec)
    if var.name not in states:
        return ""
    return (f"; if its start is set through a parameter, map it with starts = {{ {role} = \"...\" }} "
            f"(candidates: {listing(_candidates(spec, var, role, states))})")
