"""One FMI 3.0 Co-Simulation FMU as a :mod:`pysim.cosim.component`, through fmpy's ``fmi3``.

What FMI 3.0 changes for a master, and what this class does with it:

* thirteen types instead of four.  Float32/Float64 are the engine's Real, Int8 ... UInt64 and
  Enumeration its Integer (each keeps its FMI type in ``Variable.fmi_type``, so a value set
  from a file is range-checked against it and every call uses the FMU's own C type);
  String and Binary are set, never connected (a Binary value is written as hex digits, as
  FMI 3.0's ``start`` attribute writes it);
* arrays.  A variable with ``<Dimension>`` elements (fixed, or sized by a structural
  parameter's start value) becomes one engine variable per element, named ``name[i]`` or
  ``name[i,j]`` (1-based, row-major, as FMI 3.0 serializes arrays), so each element is
  recorded, connected and overridden on its own.  The FMU is always called with the whole
  array: a set sends the elements not named with their current values (the start values
  before initialization, the FMU's own values after);
* ``fmi3DoStep`` reports whether the FMU needs Event Mode.  With ``event_mode = true`` in
  the component's table (only for an FMU with ``hasEventMode``) the instance is created with
  ``eventModeUsed`` and every such step is followed by Event Mode, ``fmi3UpdateDiscreteStates``
  until the FMU needs no more, and Step Mode again, as ``fmpy.simulate_fmu(use_event_mode=True)``
  does; without it (fmpy's default too) the FMU handles its events inside ``fmi3DoStep``;
* intermediate update: the FMU gets a callback that accepts every intermediate update and
  never asks for an early return (``earlyReturnAllowed`` is false); an FMU returning early
  anyway is an error;
* the resources folder is passed as a path (FMI 3.0), the ``instantiationToken`` as fmpy does.

The native stepping core runs FMI 3.0 units too (``core.c``: ``fmi3DoStep``, Event Mode after
it, and each typed group of :meth:`FMU3Component.bind` with its C type), on the same buffers as
the Python methods here, which stay the reference and the fallback (``native=False``).
"""

from __future__ import annotations

import ctypes
import itertools
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.fmi3 import (
    FMU3Slave,
    fmi3Binary,
    fmi3Boolean,
    fmi3Float32,
    fmi3Float64,
    fmi3Int8,
    fmi3Int16,
    fmi3Int32,
    fmi3Int64,
    fmi3String,
    fmi3UInt8,
    fmi3UInt16,
    fmi3UInt32,
    fmi3UInt64,
    fmi3ValueReference,
)
from fmpy.model_description import ModelDescription, ModelVariable, read_model_description

from pysim.cosim.component import ComponentBase, Variable
from pysim.cosim.errors import STATUS_NAMES, ComponentError
from pysim.cosim.fmu_component import LOG_LINES_KEPT, _untyped, close_instance, load_library, variable_unit

FMI3_WARNING, FMI3_ERROR, FMI3_FATAL = 1, 3, 4
NUMERIC_C_TYPES = {"Float32": fmi3Float32, "Float64": fmi3Float64, "Int8": fmi3Int8, "UInt8": fmi3UInt8,
                   "Int16": fmi3Int16, "UInt16": fmi3UInt16, "Int32": fmi3Int32, "UInt32": fmi3UInt32,
                   "Int64": fmi3Int64, "UInt64": fmi3UInt64, "Boolean": fmi3Boolean}
KIND_OF = {"Float32": "Real", "Float64": "Real", "Boolean": "Boolean", "String": "String", "Binary": "Binary",
           **{t: "Integer" for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                                     "Enumeration")}}


def _call_type(v: ModelVariable) -> str:
    """The type in the name of the fmi3Get/Set function of ``v`` (an Enumeration is an Int64)."""
    return "Int64" if v.type == "Enumeration" else v.type


def _parse(fmi_type: str, text: str) -> Any:
    if fmi_type in ("Float32", "Float64"):
        return float(text)
    if fmi_type == "Boolean":
        return text in ("true", "1")
    if fmi_type == "Binary":
        return bytes.fromhex(text)
    if fmi_type == "String":
        return text
    return int(text)


def element_starts(v: ModelVariable) -> list[Any]:
    """The start value of every element of ``v`` (one for a scalar; None where it has none)."""
    n = int(np.prod(v.shape)) if v.shape else 1
    if v.start is None:
        return [None] * n
    if v.type in ("String", "Binary") or not v.shape:
        try:
            return [_parse(v.type if v.type != "Enumeration" else "Int64", str(v.start))] * n
        except ValueError:
            return [None] * n
    parts = str(v.start).split()
    try:
        values = [_parse(_call_type(v), p) for p in parts]
    except ValueError:
        return [None] * n
    return values if len(values) == n else (values * n if len(values) == 1 else [None] * n)


def element_names(v: ModelVariable) -> list[str]:
    """``name`` for a scalar; ``name[i]`` / ``name[i,j]`` (1-based, row-major) for an array."""
    if not v.shape:
        return [v.name]
    return [f"{v.name}[{','.join(map(str, idx))}]" for idx in itertools.product(*(range(1, d + 1) for d in v.shape))]


def interface_of3(md: ModelDescription) -> dict[str, Variable]:
    """The component-protocol view of an FMI 3.0 modelDescription: one Variable per element.

    A structural parameter is listed (it can be read and recorded) but takes no value: it sizes
    the arrays, and the engine fixes that layout at load time."""
    out: dict[str, Variable] = {}
    for v in md.modelVariables:
        if v.type == "Clock":
            continue
        structural = v.causality == "structuralParameter"
        for name, start in zip(element_names(v), element_starts(v), strict=True):
            out[name] = Variable(name, KIND_OF[v.type], v.causality, v.variability or "continuous",
                                 None if structural else v.initial, variable_unit(v), start, v.description or "",
                                 fmi_type=v.type)
    return out


def _address(fn: Any) -> int:
    return ctypes.cast(fn, ctypes.c_void_p).value


class _Element:
    """Where one engine variable lives: its FMI variable and its index among that variable's values."""

    __slots__ = ("variable", "index")

    def __init__(self, variable: ModelVariable, index: int) -> None:
        self.variable, self.index = variable, index


class _Group:
    """The buffers of one typed get/set of whole FMI variables: the value references, a C value
    buffer holding every element of them, and each engine variable's position in it."""

    def __init__(self, call_type: str, variables: list[ModelVariable]) -> None:
        self.call_type = call_type
        self.variables = variables
        self.vr = (fmi3ValueReference * len(variables))(*[v.valueReference for v in variables])
        self.offset: dict[int, int] = {}
        n = 0
        for v in variables:
            self.offset[v.valueReference] = n
            n += int(np.prod(v.shape)) if v.shape else 1
        self.n = n
        # A numpy array handed to C by its address: the typed calls of the Python path and the
        # native core's groups exchange values through the same memory.
        self.view = np.zeros(n, dtype=np.dtype(NUMERIC_C_TYPES[call_type]))
        self.buf = ctypes.c_void_p(self.view.ctypes.data)


class FMU3Component(ComponentBase):
    """A named FMI 3.0 Co-Simulation instance (see module docstring)."""

    direct_feedthrough = False
    native = True  # the native core calls its FMI functions (native_unit)
    fmi_version = "3.0"
    #: the modelDescription element this class runs, and fmpy's class that loads its library
    md_element = "coSimulation"
    fmpy_class = FMU3Slave

    def __init__(self, name: str, fmu_path: Path, model_description: ModelDescription | None = None,
                 logging_on: bool = False, event_mode: bool = False) -> None:
        self.name = name
        self.path = Path(fmu_path)
        self.md = model_description or read_model_description(str(self.path))
        if getattr(self.md, self.md_element) is None:
            raise ValueError(f"component '{name}': {self.path.name} has no {self.md_element} interface")
        self.variables: dict[str, Variable] = interface_of3(self.md)
        self._elements: dict[str, _Element] = {}
        for v in self.md.modelVariables:
            if v.type != "Clock":
                for i, element in enumerate(element_names(v)):
                    self._elements[element] = _Element(v, i)
        self.logging_on = logging_on
        self.event_mode = bool(event_mode)
        self.log: deque[str] = deque(maxlen=LOG_LINES_KEPT)
        self._time: float | None = None
        self._failed_status = 0
        self._slave: FMU3Slave | None = None
        self._c: Any = None
        self._initialized = False
        self._shadow: dict[int, list[Any]] = {}

    # ------------------------------------------------------------ set-up
    def _logger(self, env, status, category, message) -> None:
        # Runs inside the FMU's C call: must never raise.
        try:
            label = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
            cat = category.decode("utf-8", "replace") if category else ""
            msg = message.decode("utf-8", "replace") if message else ""
            self.log.append(f"[{label}] {cat}: {msg}" if cat else f"[{label}] {msg}")
        except Exception:  # pragma: no cover - defensive
            pass

    @staticmethod
    def _intermediate_update(env, time, set_requested, get_allowed, step_finished, can_return_early,
                             early_return_requested, early_return_time) -> None:
        """Every intermediate update is accepted and nothing is asked back: no early return."""
        try:
            if early_return_requested:
                early_return_requested[0] = False
        except Exception:  # pragma: no cover - defensive: runs inside the FMU's C call
            pass

    def instantiate(self) -> None:
        """Load the binary and create the instance (resources/ as a path, the instantiationToken)."""
        load_library(self, FMI3_FATAL)
        self._fns = self._slave._functions
        try:
            self._create_instance()
        except Exception:
            raise ComponentError(self.name, None, f"fmi3Instantiate{self.md_element[0].upper()}{self.md_element[1:]}",
                                 FMI3_ERROR, self.log, "the FMU returned no instance") from None
        self._c = self._slave.component
        # fmi3DoStep's out-parameters, allocated once (the loop passes the same pointers every tick)
        self._flags = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64())
        self._flag_refs = tuple(ctypes.byref(f) for f in self._flags)
        self._shadow = {}
        self._failed_status = 0
        self._initialized = False

    def _create_instance(self) -> None:
        self._slave.instantiate(loggingOn=self.logging_on, eventModeUsed=self.event_mode, earlyReturnAllowed=False,
                                logMessage=self._logger, intermediateUpdate=self._intermediate_update)

    def _check(self, status: int, function: str, time: float | None) -> None:
        """Raise on Discard/Error/Fatal; a Warning only stays in the log."""
        if status > FMI3_WARNING:
            self._failed_status = max(self._failed_status, status)
            raise ComponentError(self.name, time, function, status, self.log)

    def _element(self, name: str) -> _Element:
        try:
            return self._elements[name]
        except KeyError:
            raise KeyError(f"component '{self.name}' has no variable '{name}'") from None

    def _whole(self, names: Sequence[str]) -> dict[str, list[ModelVariable]]:
        """The FMI variables holding ``names``, by the type of their get/set call, each once."""
        groups: dict[str, list[ModelVariable]] = {}
        for n in names:
            v = self._element(n).variable
            group = groups.setdefault(_call_type(v), [])
            if all(v is not w for w in group):
                group.append(v)
        return groups

    def _get_whole(self, call_type: str, variables: list[ModelVariable]) -> dict[int, list[Any]]:
        """Every element of ``variables`` (value reference -> values), one typed call."""
        fn = f"fmi3Get{call_type}"
        vr = (fmi3ValueReference * len(variables))(*[v.valueReference for v in variables])
        if call_type in ("String", "Binary"):
            n = len(variables)
            if call_type == "String":
                buf = (fmi3String * n)()
                self._check(self._fns[fn](self._c, vr, n, buf, n), fn, self._time)
                flat = [b.decode("utf-8", "replace") if b is not None else "" for b in buf]
            else:
                buf, sizes = (fmi3Binary * n)(), (ctypes.c_size_t * n)()
                self._check(self._fns[fn](self._c, vr, n, sizes, buf, n), fn, self._time)
                flat = [ctypes.string_at(p, s) if p else b"" for p, s in zip(buf, sizes, strict=True)]
            return {v.valueReference: [x] for v, x in zip(variables, flat, strict=True)}
        group = _Group(call_type, variables)
        status = _untyped(self._fns[fn])(ctypes.c_void_p(self._c), group.vr, ctypes.c_size_t(len(variables)), group.buf,
                                         ctypes.c_size_t(group.n))
        self._check(status, fn, self._time)
        values = group.view.tolist()
        return {v.valueReference: values[group.offset[v.valueReference]:][:int(np.prod(v.shape)) if v.shape else 1]
                for v in variables}

    def get(self, names: Sequence[str]) -> list[Any]:
        """Read values of any type by name (set-up path: allocates, fine outside the loop)."""
        current: dict[int, list[Any]] = {}
        for call_type, variables in self._whole(names).items():
            current.update(self._get_whole(call_type, variables))
        out = []
        for n in names:
            e = self._element(n)
            out.append(current[e.variable.valueReference][e.index])
        return out

    def _current(self, v: ModelVariable) -> list[Any]:
        """All elements of ``v`` as last set, or as the FMU has them (its start values before initialization)."""
        values = self._shadow.get(v.valueReference)
        if values is None:
            if self._initialized:
                values = self._get_whole(_call_type(v), [v])[v.valueReference]
            else:
                values = element_starts(v)
            self._shadow[v.valueReference] = values
        return values

    def set(self, values: Mapping[str, Any]) -> None:
        """Write values of any type by name (set-up path); an array is sent whole."""
        touched: dict[int, ModelVariable] = {}
        for name, value in values.items():
            e = self._element(name)
            v = e.variable
            if v.shape:
                current = list(self._current(v))
                current[e.index] = value
                self._shadow[v.valueReference] = current
            else:
                self._shadow[v.valueReference] = [value]
            touched[v.valueReference] = v
        groups: dict[str, list[ModelVariable]] = {}
        for v in touched.values():
            groups.setdefault(_call_type(v), []).append(v)
        for call_type, variables in groups.items():
            fn = f"fmi3Set{call_type}"
            nvr = len(variables)
            vr = (fmi3ValueReference * nvr)(*[v.valueReference for v in variables])
            flat = [x for v in variables for x in self._shadow[v.valueReference]]
            if any(x is None for x in flat):
                missing = [v.name for v in variables if any(x is None for x in self._shadow[v.valueReference])]
                raise ValueError(f"component '{self.name}': array {missing} has elements without a start value; "
                                 "set every element")
            if call_type == "String":
                buf = (fmi3String * nvr)(*[str(x).encode("utf-8") for x in flat])
                status = self._fns[fn](self._c, vr, nvr, buf, nvr)
            elif call_type == "Binary":
                data = [bytes(x) for x in flat]
                keep = [ctypes.create_string_buffer(d, max(1, len(d))) for d in data]
                ptrs = (fmi3Binary * nvr)(*[ctypes.cast(k, fmi3Binary) for k in keep])
                sizes = (ctypes.c_size_t * nvr)(*[len(d) for d in data])
                status = self._fns[fn](self._c, vr, nvr, sizes, ptrs, nvr)
            else:
                conv = float if call_type.startswith("Float") else (bool if call_type == "Boolean" else int)
                buf = (NUMERIC_C_TYPES[call_type] * len(flat))(*[conv(x) for x in flat])
                status = self._fns[fn](self._c, vr, nvr, buf, len(flat))
            self._check(status, fn, self._time)

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        """Parameters and start values (settable in the Instantiated state), then Initialization Mode."""
        assert self._slave is not None, "instantiate() first"
        self.set(values)
        self._time = start_time
        # toleranceDefined = false, stopTimeDefined = true (as the FMI 2.0 components and fmpy)
        self._check(self._fns["fmi3EnterInitializationMode"](self._c, False, 0.0, start_time, True, stop_time),
                    "fmi3EnterInitializationMode", start_time)

    def _update_discrete_states(self) -> None:
        """Event Mode: fmi3UpdateDiscreteStates until the FMU needs no more iterations."""
        need, terminate = fmi3Boolean(True), fmi3Boolean(False)
        nominals, states, defined, next_time = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        fn = self._fns["fmi3UpdateDiscreteStates"]
        while need.value:
            self._check(fn(self._c, ctypes.byref(need), ctypes.byref(terminate), ctypes.byref(nominals),
                           ctypes.byref(states), ctypes.byref(defined), ctypes.byref(next_time)),
                        "fmi3UpdateDiscreteStates", self._time)
            if terminate.value:
                self._failed_status = max(self._failed_status, FMI3_ERROR)
                raise ComponentError(self.name, self._time, "fmi3UpdateDiscreteStates", FMI3_ERROR, self.log,
                                     "the FMU asked to terminate the simulation")
        self._check(self._fns["fmi3EnterStepMode"](self._c), "fmi3EnterStepMode", self._time)

    def exit_initialization(self) -> None:
        self._check(self._fns["fmi3ExitInitializationMode"](self._c), "fmi3ExitInitializationMode", self._time)
        self._initialized = True
        self._shadow = {}  # from now on the FMU's own values
        if self.event_mode:
            self._update_discrete_states()

    def bind(self, signals: np.ndarray, outputs: Sequence[str], out_start: int,
             inputs: Sequence[str], in_slots: Sequence[int]) -> None:
        """Preallocate the per-tick exchange: one typed call per FMI type in each direction.

        ``outputs[j]`` lands in ``signals[out_start + j]``; ``inputs[j]`` is read from
        ``signals[in_slots[j]]``.  Each group's C buffer holds whole arrays; numpy copies the
        bound elements between it and the signal vector (converting to and from float64).
        """
        if signals.dtype != np.float64 or not signals.flags.c_contiguous:
            raise ValueError("signals must be a contiguous float64 vector")
        c = ctypes.c_void_p(self._c if isinstance(self._c, int) else self._c.value)
        self._readers: list[tuple[Any, tuple, np.ndarray, np.ndarray, np.ndarray, str]] = []
        self._writers: list[tuple[Any, tuple, np.ndarray, np.ndarray, np.ndarray, str]] = []
        self._groups: list[_Group] = []  # keeps the buffers alive: the native core holds their addresses
        self._native_groups: list[tuple] = []  # what native_unit hands to the C core, group by group
        self.native_group_names: list[str] = []
        for names, slots, readers in ((list(outputs), list(range(out_start, out_start + len(outputs))), self._readers),
                                      (list(inputs), list(in_slots), self._writers)):
            for call_type, variables in self._whole(names).items():
                group = _Group(call_type, variables)
                self._groups.append(group)
                pairs = [(slot, group.offset[self._element(n).variable.valueReference] + self._element(n).index)
                         for n, slot in zip(names, slots, strict=True) if _call_type(self._element(n).variable) == call_type]
                signal_idx = np.array([p[0] for p in pairs], dtype=np.intp)
                buf_idx = np.array([p[1] for p in pairs], dtype=np.intp)
                verb = "Get" if readers is self._readers else "Set"
                fn = _untyped(self._fns[f"fmi3{verb}{call_type}"])
                args = (c, group.vr, ctypes.c_size_t(len(variables)), group.buf, ctypes.c_size_t(group.n))
                if verb == "Set":  # start from the FMU's current values: an unbound element changes nothing
                    current = self._get_whole(call_type, variables)
                    for v in variables:
                        o = group.offset[v.valueReference]
                        group.view[o:o + len(current[v.valueReference])] = current[v.valueReference]
                readers.append((fn, args, group.view, buf_idx, signal_idx, f"fmi3{verb}{call_type}"))
                self._native_groups.append((verb == "Set", call_type, _address(self._fns[f"fmi3{verb}{call_type}"]),
                                            group.vr, len(variables), group.buf.value, group.n, buf_idx, signal_idx))
                self.native_group_names.append(f"fmi3{verb}{call_type}")
        # Outputs of a narrow type are copied element by element from a list: numpy's cast of a
        # small int8/uint16/bool array to float64 costs 10-20 us a call here, the loop 1-5 (measured).
        self._narrow = [(fn, args, view.tolist, list(zip(signal_idx.tolist(), buf_idx.tolist(), strict=True)), label)
                        for fn, args, view, buf_idx, signal_idx, label in self._readers if view.dtype != np.float64]
        self._readers = [r for r in self._readers if r[2].dtype == np.float64]
        self._signals = signals

    # ------------------------------------------------------------ per tick
    def read_outputs(self, t: float) -> None:
        """The bound outputs at ``t`` into the signal vector."""
        s = self._signals
        for fn, args, view, buf_idx, signal_idx, label in self._readers:
            status = fn(*args)
            if status:
                self._check(status, label, t)
            s[signal_idx] = view[buf_idx]
        for fn, args, values, pairs, label in self._narrow:
            status = fn(*args)
            if status:
                self._check(status, label, t)
            x = values()
            for slot, k in pairs:
                s[slot] = x[k]

    def write_inputs(self, t: float) -> None:
        """The bound inputs from the signal vector to the FMU (float64 cast to each C type as numpy casts)."""
        s = self._signals
        for fn, args, view, buf_idx, signal_idx, label in self._writers:
            view[buf_idx] = s[signal_idx]
            status = fn(*args)
            if status:
                self._check(status, label, t)

    def do_step(self, t: float, h: float) -> None:
        """fmi3DoStep from ``t`` over ``h``; Event Mode after it when used and asked for."""
        self._time = t
        event, terminate, early, last = self._flags
        status = self._fns["fmi3DoStep"](self._c, t, h, True, *self._flag_refs)
        if status:
            self._check(status, "fmi3DoStep", t)
        if terminate.value:
            self._failed_status = max(self._failed_status, FMI3_ERROR)
            raise ComponentError(self.name, t, "fmi3DoStep", status, self.log,
                                 f"the FMU asked to terminate the simulation (last successful time {last.value:.6g} s)")
        if early.value:
            self._failed_status = max(self._failed_status, FMI3_ERROR)
            raise ComponentError(self.name, t, "fmi3DoStep", FMI3_ERROR, self.log,
                                 f"the FMU returned early at {last.value:.6g} s although earlyReturnAllowed is false")
        if event.value and self.event_mode:
            self._time = t + h
            self._check(self._fns["fmi3EnterEventMode"](self._c), "fmi3EnterEventMode", t + h)
            self._update_discrete_states()

    def native_unit(self) -> dict[str, Any]:
        """What :mod:`pysim.cosim.native` needs to do this FMU's per-tick calls in C (after bind):
        the life-cycle functions and the groups :meth:`bind` allocated (kept alive here), so the
        C core and the Python path exchange the same buffers."""
        return {"fmi": 3, "instance": self._c if isinstance(self._c, int) else self._c.value,
                "event_mode": self.event_mode, "do_step": _address(self._fns["fmi3DoStep"]),
                "enter_event_mode": _address(self._fns["fmi3EnterEventMode"]),
                "update_discrete_states": _address(self._fns["fmi3UpdateDiscreteStates"]),
                "enter_step_mode": _address(self._fns["fmi3EnterStepMode"]), "groups": self._native_groups}

    def native_advanced(self, t: float) -> None:
        """The native core stepped this FMU from ``t`` (its last step): the time its error
        messages name, as :meth:`do_step` keeps it."""
        self._time = t

    def native_failed(self, status: int, function: str, t: float) -> None:
        """Raise the error the Python path raises for ``function`` failing at ``t`` in the C core."""
        self._time = t
        self._failed_status = max(self._failed_status, FMI3_ERROR)
        if function == "fmi3DoStep (terminateSimulation)":
            raise ComponentError(self.name, t, "fmi3DoStep", status, self.log,
                                 f"the FMU asked to terminate the simulation (last successful time {t:.6g} s)")
        if function == "fmi3DoStep (earlyReturn)":
            raise ComponentError(self.name, t, "fmi3DoStep", FMI3_ERROR, self.log,
                                 f"the FMU returned early at {t:.6g} s although earlyReturnAllowed is false")
        self._check(status, function, t)
        raise ComponentError(self.name, t, function, FMI3_ERROR, self.log, "the FMU asked to terminate the simulation")

    def events(self) -> list[dict]:
        return []

    # ------------------------------------------------------------ reuse / tear-down
    def reset(self) -> None:
        """fmi3Reset: back to the instantiated state, for another run with the same instance."""
        self._check(self._fns["fmi3Reset"](self._c), "fmi3Reset", self._time)
        self._time = None
        self._shadow = {}
        self._initialized = False

    def close(self) -> None:
        """Terminate (if the FMU is still in a state that allows it) and free the instance."""
        close_instance(self, self._fns, "fmi3Terminate", "fmi3FreeInstance", FMI3_ERROR, FMI3_FATAL)
