"""The component protocol: the only thing the master talks to, all of it declared here.

Why one protocol: an FMU, a Python block, a serial bench and its virtual twin all sit in the
same place of a co-simulation.  If the master reached into an FMU wrapper's buffers, nothing but
an FMU could stand there.  So every component declares its variables up front (no I/O, so
``pysim check`` can validate wiring without opening a port or loading a library) and then
follows one life cycle (:class:`Component`, every method required)::

    instantiate()                        load the library / open the port / construct the object
    setup(t0, stop, values)              parameters and start values, enter initialization
    get(names) / set(values)             set-up path, any type (allocates; never per tick); the
                                         stepwise API's get/set between ticks too
    bind(signals, outputs, out_start, inputs, in_slots)
                                         from now on: outputs land in signals[out_start:...],
                                         inputs are read from signals[in_slots]
    exit_initialization()
    per tick k:  do_step(t_{k-1}, h)     advance over [t_{k-1}, t_k] (a device blocks here until
                                         its next telemetry: the device is the clock)
                 read_outputs(t_k)       values at t_k into the signal vector
                 write_inputs(t_k)       the master's t_k values to the component
    close()                              free / close; safe to call twice and after a failure

and may declare the optional members of :data:`OPTIONAL` (:class:`ComponentBase` has them all,
with their defaults; a class need not inherit it, the master reads them through
:func:`optional`)::

    clock = "host" | "device"            "device": the component's own device clocks the run (a
                                         HIL bench: do_step waits for it), so no two runs repeat
                                         and the CLI shows progress from the first tick
    flush_seconds: float | None          how often (simulated s) the trace is appended, when the
                                         default 1 s would pause a real-time loop too long
    events() -> list[dict]               a decision log, into events.json
    run_warnings() -> list[str]          what the component learned only once it closed, added
                                         to the run's warnings (e.g. a stand-in device whose own
                                         clock ran late: the machine stalled)
    write_artifacts(out_dir, plots) -> list[Path]
                                         the component's own files in the run folder (e.g. a
                                         bench's timing.csv), called after the run ends
    native = False                       True: the native core calls this component's C functions
                                         itself, through the three native hooks below (FMI 2.0
                                         and 3.0 Co-Simulation FMUs); False: its Python methods
    native_unit() -> dict                (native only) the C functions and buffers, after bind
    native_failed(status, function, t)   (native only) raise the error the Python path raises
    native_advanced(t)                   (native only) the core stepped it from t (its clock for
                                         error messages)

``direct_feedthrough`` says whether an output depends on an input at the same instant.
``False`` (a device: its outputs are telemetry): outputs at t_k depend on the state only.
``True``: ``write_inputs(t)`` then ``read_outputs(t)`` gives outputs from the inputs at the same
t, every output from every input unless an optional ``feedthrough = {"output": ("input", ...)}``
says which; the master then orders the tick by it (:mod:`pysim.cosim.feedthrough`, where an FMU's
ModelStructure and a block's ``feedthrough`` attribute say the same).  Every stepped component
is stepped together over [t_{k-1}, t_k] (Jacobi) whatever it declares.

There is no ``reset()``: a run creates fresh instances, since fmi2Reset would save 1.5 ms of a
run's set-up and carry an FMU's state hygiene into every run (docs/performance.md,
benchmarks/bench_api.py).

Signals are float64 slots of one vector.  Integer and Boolean values travel as exact float64
numbers (every int32 is exact in a double; FMI 3.0's Int64/UInt64 are exact up to 2**53);
String and Binary values never enter the vector and can only be set, not connected or recorded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

TYPES = ("Real", "Integer", "Boolean", "String", "Binary")
NUMERIC_TYPES = ("Real", "Integer", "Boolean")
CAUSALITIES = ("parameter", "calculatedParameter", "structuralParameter", "input", "output", "local", "independent")
# The range of each FMI 3.0 integer type (FMI 2.0's Integer is Int32).
INTEGER_RANGES = {"Int8": (-2**7, 2**7), "UInt8": (0, 2**8), "Int16": (-2**15, 2**15), "UInt16": (0, 2**16),
                  "Int32": (-2**31, 2**31), "UInt32": (0, 2**32), "Int64": (-2**63, 2**63), "UInt64": (0, 2**64),
                  "Enumeration": (-2**63, 2**63), None: (-2**31, 2**31)}
SETTABLE_INITIAL = ("exact", "approx")


@dataclass(frozen=True)
class Variable:
    """One variable of a component's interface (the FMI attributes that matter to a master).

    ``type`` is the engine's kind (an FMI Enumeration and every FMI 3.0 integer type is an
    Integer, Float32 and Float64 are Real); ``fmi_type`` keeps the FMI 3.0 type (``"UInt8"``,
    ``"Float32"``...) where it differs from FMI 2.0's, for range checks and typed calls."""

    name: str
    type: str  # one of TYPES
    causality: str  # one of CAUSALITIES
    variability: str = "continuous"
    initial: str | None = None
    unit: str | None = None
    start: Any = None
    description: str = ""
    fmi_type: str | None = None

    @property
    def is_parameter(self) -> bool:
        return self.causality == "parameter" and self.variability in ("fixed", "tunable")

    @property
    def takes_start(self) -> bool:
        """Can a value be set before initialization (FMI 2.0 rules: inputs and exact/approx)."""
        return self.is_parameter or self.causality == "input" or self.initial in SETTABLE_INITIAL


def coerce(variable: Variable, value: Any) -> tuple[Any, str | None]:
    """``(value converted to the variable's type, None)`` or ``(None, problem)``.

    Why strict: a Boolean flag set to 1.5, or an Integer mode set to 2.7, is a mistake in the
    scenario, and silently rounding it would run something the user did not write.
    """
    kind = variable.type
    if kind == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None, f"must be a number (Real), got {value!r}"
        return float(value), None
    if kind == "Integer":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None, f"must be an integer (Integer), got {value!r}"
        if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
            return None, f"must be an integer (Integer), got {value!r}"
        low, high = INTEGER_RANGES.get(variable.fmi_type, INTEGER_RANGES[None])
        if not low <= int(value) < high:
            t = variable.fmi_type
            what = (f"an {t}" if t[0] in "EI" else f"a {t}") if t else "a 32-bit Integer"  # an Int8, a UInt8
            return None, f"must fit {what} ({low} .. {high - 1}), got {value!r}"
        return int(value), None
    if kind == "Boolean":
        if not isinstance(value, bool):
            return None, f"must be true or false (Boolean), got {value!r}"
        return value, None
    if kind == "String":
        if not isinstance(value, str):
            return None, f"must be a string (String), got {value!r}"
        return value, None
    if kind == "Binary":  # written as hex digits, as FMI 3.0's start attribute (and fmpy) write it
        try:
            return bytes.fromhex(value), None
        except (TypeError, ValueError):
            return None, f"must be a string of hex digits (Binary, e.g. \"0a0b0c\"), got {value!r}"
    return None, f"has unsupported type {kind}"


@runtime_checkable
class Component(Protocol):
    """Structural type of a co-simulated component (see module docstring)."""

    name: str
    variables: Mapping[str, Variable]
    direct_feedthrough: bool

    def instantiate(self) -> None: ...

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None: ...

    def get(self, names: Sequence[str]) -> list[Any]: ...

    def set(self, values: Mapping[str, Any]) -> None: ...

    def bind(self, signals: np.ndarray, outputs: Sequence[str], out_start: int,
             inputs: Sequence[str], in_slots: Sequence[int]) -> None: ...

    def exit_initialization(self) -> None: ...

    def do_step(self, t: float, h: float) -> None: ...

    def read_outputs(self, t: float) -> None: ...

    def write_inputs(self, t: float) -> None: ...

    def close(self) -> None: ...


PROTOCOL_METHODS = ("instantiate", "setup", "get", "set", "bind", "exit_initialization", "do_step",
                    "read_outputs", "write_inputs", "close")
CLOCKS = ("host", "device")


class ComponentBase:
    """The optional members of the protocol with their defaults (see module docstring): inherit
    it to see them all in one place, or declare only those you need."""

    clock = "host"
    flush_seconds: float | None = None
    native = False

    def events(self) -> list[dict]:
        return []

    def run_warnings(self) -> list[str]:
        return []

    def write_artifacts(self, out_dir: Path, plots: bool) -> list[Path]:
        return []


#: every optional member and its default (a bound method of ComponentBase for the hooks)
OPTIONAL = ("clock", "flush_seconds", "native", "events", "run_warnings", "write_artifacts")
_DEFAULTS = ComponentBase()


def optional(comp: Any, member: str) -> Any:
    """``comp``'s optional protocol member (an instance or a class), or its default."""
    if member not in OPTIONAL:
        raise AttributeError(f"'{member}' is not an optional member of the component protocol; they are: "
                             f"{', '.join(OPTIONAL)}")
    value = getattr(comp, member, None)
    return getattr(_DEFAULTS, member) if value is None else value


def protocol_problems(obj: Any) -> list[str]:
    """What ``obj`` lacks to be a Component, each named (a runtime Protocol check only says no)."""
    problems = [f"method '{m}' is missing" for m in PROTOCOL_METHODS if not callable(getattr(obj, m, None))]
    variables = getattr(obj, "variables", None)
    if not isinstance(variables, Mapping) or not all(isinstance(v, Variable) for v in variables.values()):
        problems.append("'variables' must be a mapping name -> pysim.cosim.component.Variable")
    if not isinstance(getattr(obj, "direct_feedthrough", None), bool):
        problems.append("'direct_feedthrough' must be True or False")
    clock = getattr(obj, "clock", "host")
    if clock not in CLOCKS:
        problems.append(f"'clock' must be one of {', '.join(repr(c) for c in CLOCKS)}, got {clock!r}")
    native = getattr(obj, "native", False)
    if native is not False:
        problems.append("'native' must be False for a Python component: the native core calls FMUs only")
    return problems


def order_by_type(variables: Mapping[str, Variable], names: Sequence[str]) -> list[str]:
    """Real first, then Integer, then Boolean: a component can then fetch its Real outputs with one
    call straight into the signal vector and convert only the rest (the master lays out slots so)."""
    rank = {t: i for i, t in enumerate(TYPES)}
    return sorted(names, key=lambda n: rank[variables[n].type])
