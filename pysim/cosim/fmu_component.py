"""One FMI 2.0 Co-Simulation FMU as a :mod:`pysim.cosim.component`, driven through fmpy's raw C functions.

Why not fmpy's convenience methods in the loop: ``FMU2Slave.getReal`` builds two fresh ctypes
arrays and a Python list on every call, and ``_call`` adds logging and exception plumbing; at
500 Hz times several FMUs that is most of the run time.  Here the value references and value
buffers are allocated once in :meth:`FMUComponent.bind`, and each tick costs one
``fmi2GetReal``, one ``fmi2SetReal`` and one ``fmi2DoStep`` foreign call per FMU (plus one
``fmi2GetInteger``/``GetBoolean`` and their setters only for an FMU that has connected or
recorded variables of those types).  Real outputs are written by the FMU straight into the
master's signal vector; Integer and Boolean ones go through an int32 buffer and one numpy copy.

Every ``fmi2Status`` is checked.  ``fmi2Warning`` is tolerated (the message stays in
:attr:`FMUComponent.log`); ``fmi2Discard``, ``fmi2Error`` and ``fmi2Fatal`` raise
:class:`~pysim.cosim.errors.ComponentError`, which names the component, the simulation time
and carries the FMU's own log messages, because "fmi2DoStep failed" alone tells a user nothing.

Extraction: each FMU file is unzipped once per process (cached by path, size and mtime) into
a temporary folder named after this process; the folders are removed at exit, and folders
left behind by a process that died (SIGKILL) are removed by the next one.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import re
import shutil
import tempfile
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import calloc, extract, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Integer,
    fmi2Real,
    fmi2String,
    fmi2True,
    fmi2ValueReference,
)
from fmpy.model_description import ModelDescription, ModelVariable, read_model_description

from pysim.cosim.component import ComponentBase, Variable, order_by_type
from pysim.cosim.errors import STATUS_NAMES, ComponentError

FMI2_WARNING = 1
FMI2_ERROR = 3
FMI2_FATAL = 4
LOG_LINES_KEPT = 200
EXTRACT_PREFIX = "pysim-fmu-"

_extract_cache: dict[tuple[str, int, int], Path] = {}
_swept = False


def _cleanup_extracted() -> None:
    for folder in _extract_cache.values():
        shutil.rmtree(folder, ignore_errors=True)
    _extract_cache.clear()


atexit.register(_cleanup_extracted)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _sweep_orphans() -> None:
    """Remove extraction folders of processes that died without running atexit (SIGKILL)."""
    pattern = re.compile(re.escape(EXTRACT_PREFIX) + r"(\d+)-")
    for entry in Path(tempfile.gettempdir()).glob(EXTRACT_PREFIX + "*"):
        m = pattern.match(entry.name)
        if m and int(m.group(1)) != os.getpid() and not _pid_alive(int(m.group(1))):
            shutil.rmtree(entry, ignore_errors=True)


def extracted_dir(fmu_path: Path) -> Path:
    """Unzip ``fmu_path`` once per process; re-extract only if the file changed."""
    global _swept
    if not _swept:
        _swept = True
        _sweep_orphans()
    fmu_path = Path(fmu_path).resolve()
    stat = fmu_path.stat()
    key = (str(fmu_path), stat.st_size, stat.st_mtime_ns)
    folder = _extract_cache.get(key)
    if folder is None or not folder.exists():
        target = Path(tempfile.mkdtemp(prefix=f"{EXTRACT_PREFIX}{os.getpid()}-"))
        folder = Path(extract(str(fmu_path), unzipdir=str(target)))
        _extract_cache[key] = folder
    return folder


def release_extracted(fmu_path: Path) -> None:
    """Drop one FMU's extraction (e.g. after a failed load, so nothing is left in /tmp)."""
    fmu_path = Path(fmu_path).resolve()
    for key in [k for k in _extract_cache if k[0] == str(fmu_path)]:
        folder = _extract_cache.pop(key)
        for lib in [k for k in _released if k[1] == str(folder)]:
            for slave in _released.pop(lib):
                _free_library(slave)
        shutil.rmtree(folder, ignore_errors=True)


def variable_unit(variable: ModelVariable) -> str | None:
    """The unit of a variable, following its declaredType when it has none itself."""
    if variable.unit:
        return variable.unit
    declared = getattr(variable, "declaredType", None)
    if declared is not None and getattr(declared, "unit", None):
        return declared.unit
    return None


def _start_value(v: ModelVariable) -> Any:
    if v.start is None:
        return None
    try:
        if v.type == "Real":
            return float(v.start)
        if v.type in ("Integer", "Enumeration"):
            return int(v.start)
        if v.type == "Boolean":
            return v.start in (True, "true", "1", 1)
    except (TypeError, ValueError):
        return None
    return str(v.start)


def interface_of(md: ModelDescription) -> dict[str, Variable]:
    """The component-protocol view of a modelDescription (Enumeration counts as Integer)."""
    out: dict[str, Variable] = {}
    for v in md.modelVariables:
        kind = "Integer" if v.type == "Enumeration" else v.type
        out[v.name] = Variable(v.name, kind, v.causality, v.variability or "continuous", v.initial,
                               variable_unit(v), _start_value(v), v.description or "")
    return out


def _untyped(fn: Any) -> Any:
    """A second handle on the C function ``fn`` with no argtypes (arguments must be ctypes objects)."""
    proto = ctypes.CFUNCTYPE(ctypes.c_int)
    return proto(ctypes.cast(fn, ctypes.c_void_p).value)


_C_TYPES = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean}


class FMUComponent(ComponentBase):
    """A named FMU instance with preallocated exchange buffers (see module docstring)."""

    direct_feedthrough = False
    native = True  # the native core calls its FMI functions (native_unit)
    fmi_version = "2.0"
    _c_types = _C_TYPES  # the C type of each kind's values (FMI 1.0's Boolean is a char)
    #: the modelDescription element this class runs, and fmpy's class that loads its library
    md_element = "coSimulation"
    fmpy_class = FMU2Slave

    def __init__(self, name: str, fmu_path: Path, model_description: ModelDescription | None = None,
                 logging_on: bool = False) -> None:
        self.name = name
        self.path = Path(fmu_path)
        self.md = model_description or read_model_description(str(self.path))
        if getattr(self.md, self.md_element) is None:
            raise ValueError(f"component '{name}': {self.path.name} has no {self.md_element} interface")
        self.variables: dict[str, Variable] = interface_of(self.md)
        self._vrs = {v.name: v.valueReference for v in self.md.modelVariables}
        self.logging_on = logging_on
        self.log: deque[str] = deque(maxlen=LOG_LINES_KEPT)
        self._time: float | None = None
        self._failed_status = 0
        self._slave: FMU2Slave | None = None
        self._c: Any = None
        self._initialized = False

    # ------------------------------------------------------------ set-up
    def _logger(self, env, instance_name, status, category, message) -> None:
        # Runs inside the FMU's C call: must never raise.
        try:
            label = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
            cat = category.decode("utf-8", "replace") if category else ""
            msg = message.decode("utf-8", "replace") if message else ""
            self.log.append(f"[{label}] {cat}: {msg}" if cat else f"[{label}] {msg}")
        except Exception:  # pragma: no cover - defensive
            pass

    def instantiate(self) -> None:
        """Load the binary and create the instance with our logger callback."""
        load_library(self, FMI2_FATAL)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # formats the variadic message in C, as fmpy itself does
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
        except Exception:  # pragma: no cover - platform without the proxy library
            pass
        self._callbacks = callbacks  # keep the ctypes objects alive as long as the instance
        self._fns = self._slave._functions
        self._do_step_fn = self._fns.get("fmi2DoStep")  # None in Model Exchange
        try:  # fmpy passes resources/ of the extracted FMU as fmuResourceLocation (a file: URI)
            self._slave.instantiate(callbacks=callbacks, loggingOn=self.logging_on)
        except Exception:
            raise ComponentError(self.name, None, "fmi2Instantiate", FMI2_ERROR, self.log,
                                 "the FMU returned no instance") from None
        self._c = self._slave.component
        self._failed_status = 0
        self._initialized = False

    def _check(self, status: int, function: str, time: float | None) -> None:
        """Raise on Discard/Error/Fatal; a Warning only stays in the log."""
        if status > FMI2_WARNING:
            self._failed_status = max(self._failed_status, status)
            raise ComponentError(self.name, time, function, status, self.log)

    def _vr(self, name: str) -> int:
        try:
            return self._vrs[name]
        except KeyError:
            raise KeyError(f"component '{self.name}' has no variable '{name}'") from None

    def get(self, names: Sequence[str]) -> list[Any]:
        """Read values of any type by name (set-up path: allocates, fine outside the loop)."""
        out: dict[str, Any] = {}
        for kind in ("Real", "Integer", "Boolean", "String"):
            group = [n for n in names if self.variables[n].type == kind] if names else []
            if not group:
                continue
            n = len(group)
            vr = (fmi2ValueReference * n)(*[self._vr(x) for x in group])
            buf = ((fmi2String if kind == "String" else self._c_types[kind]) * n)()
            self._check(self._fns[f"fmi2Get{kind}"](self._c, vr, n, buf), f"fmi2Get{kind}", self._time)
            for x, v in zip(group, buf, strict=True):
                out[x] = (v.decode("utf-8", "replace") if v is not None else "") if kind == "String" else (
                    bool(v) if kind == "Boolean" else v)
        return [out[n] for n in names]

    def set(self, values: Mapping[str, Any]) -> None:
        """Write values of any type by name (set-up path)."""
        for kind in ("Real", "Integer", "Boolean", "String"):
            group = {k: v for k, v in values.items() if self.variables[k].type == kind}
            if not group:
                continue
            n = len(group)
            vr = (fmi2ValueReference * n)(*[self._vr(x) for x in group])
            if kind == "String":
                buf = (fmi2String * n)(*[str(v).encode("utf-8") for v in group.values()])
            else:
                buf = (self._c_types[kind] * n)(*[(float if kind == "Real" else int)(v) for v in group.values()])
            self._check(self._fns[f"fmi2Set{kind}"](self._c, vr, n, buf), f"fmi2Set{kind}", self._time)

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        """setupExperiment, apply parameters/start values, enter initialization mode."""
        assert self._slave is not None, "instantiate() first"
        self._time = start_time
        # toleranceDefined = false, stopTimeDefined = true
        self._check(self._fns["fmi2SetupExperiment"](self._c, 0, 0.0, start_time, 1, stop_time),
                    "fmi2SetupExperiment", start_time)
        self.set(values)
        self._check(self._fns["fmi2EnterInitializationMode"](self._c), "fmi2EnterInitializationMode", start_time)

    def exit_initialization(self) -> None:
        self._check(self._fns["fmi2ExitInitializationMode"](self._c), "fmi2ExitInitializationMode", self._time)
        self._initialized = True

    def bind(self, signals: np.ndarray, outputs: Sequence[str], out_start: int,
             inputs: Sequence[str], in_slots: Sequence[int]) -> None:
        """Preallocate the per-tick exchange (see module docstring).

        ``outputs`` must come Real first, then Integer, then Boolean (:func:`order_by_type`);
        they land in ``signals[out_start:out_start + len(outputs)]``.  ``inputs[j]`` is read
        from ``signals[in_slots[j]]``.
        """
        if signals.dtype != np.float64 or not signals.flags.c_contiguous:
            raise ValueError("signals must be a contiguous float64 vector")
        if list(outputs) != order_by_type(self.variables, outputs):
            raise ValueError(f"component '{self.name}': outputs must be ordered Real, Integer, Boolean")
        c = ctypes.c_void_p(self._c if isinstance(self._c, int) else self._c.value)
        self._readers: list[tuple[Any, tuple, Any]] = []  # (fn, args, (numpy dst, numpy src) or None)
        self._writers: list[tuple[np.ndarray, np.ndarray, Any, tuple, Any]] = []
        self._keep: list[Any] = []
        self._native_out: list[tuple[str, int, Any, Any]] = []  # (kind, n, vr array, int32 buffer or None)
        self._native_in: list[tuple[str, int, Any, np.ndarray, Any]] = []  # (kind, n, vr, slots, buffer)
        self._out_start = out_start
        base = signals.ctypes.data
        pos = out_start
        for kind in ("Real", "Integer", "Boolean"):
            group = [n for n in outputs if self.variables[n].type == kind]
            if not group:
                continue
            n = len(group)
            vr = (fmi2ValueReference * n)(*[self._vr(x) for x in group])
            self._keep.append(vr)
            if kind == "Real":  # the FMU writes straight into the signal vector
                dst_addr, copy = base + 8 * pos, None
            else:
                buf = (self._c_types[kind] * n)()
                self._keep.append(buf)
                dst_addr, copy = ctypes.addressof(buf), (signals[pos:pos + n], np.ctypeslib.as_array(buf))
            args = (c, ctypes.c_void_p(ctypes.addressof(vr)), ctypes.c_size_t(n), ctypes.c_void_p(dst_addr))
            self._native_out.append((kind, n, vr, None if kind == "Real" else buf))
            self._readers.append((_untyped(self._fns[f"fmi2Get{kind}"]), args, copy, f"fmi2Get{kind}"))
            pos += n
        slot_of = dict(zip(inputs, in_slots, strict=True))
        for kind in ("Real", "Integer", "Boolean"):
            group = [n for n in inputs if self.variables[n].type == kind]
            if not group:
                continue
            n = len(group)
            vr = (fmi2ValueReference * n)(*[self._vr(x) for x in group])
            buf = (self._c_types[kind] * n)()
            self._keep += [vr, buf]
            gather = np.array([slot_of[x] for x in group], dtype=np.intp)
            view = np.ctypeslib.as_array(buf)
            staging = view if kind == "Real" else np.zeros(n)
            view[:] = self.get(group)  # start from the FMU's current values: an unwritten slot changes nothing
            args = (c, ctypes.c_void_p(ctypes.addressof(vr)), ctypes.c_size_t(n), ctypes.c_void_p(ctypes.addressof(buf)))
            convert = None if kind == "Real" else view
            self._native_in.append((kind, n, vr, gather, buf))
            self._writers.append((staging, gather, _untyped(self._fns[f"fmi2Set{kind}"]), args, convert, f"fmi2Set{kind}"))
        self._signals = signals
        self._take = signals.take
        self._bind_hot_path()

    def _bind_hot_path(self) -> None:
        """Pick the cheapest per-tick functions for what was bound (one Real group: no loop)."""
        readers, writers, take = self._readers, self._writers, self._take
        check = self._check
        if not readers:
            self.read_outputs = _nothing
        elif len(readers) == 1 and readers[0][2] is None:
            get_fn, get_args, _, _ = readers[0]

            def read_outputs(t: float) -> None:
                status = get_fn(*get_args)
                if status:
                    check(status, "fmi2GetReal", t)

            self.read_outputs = read_outputs
        else:
            def read_outputs(t: float) -> None:
                for fn, args, copy, label in readers:
                    status = fn(*args)
                    if status:
                        check(status, label, t)
                    if copy is not None:
                        copy[0][:] = copy[1]

            self.read_outputs = read_outputs
        if not writers:
            self.write_inputs = _nothing
        elif len(writers) == 1 and writers[0][4] is None:
            staging, gather, set_fn, set_args, _, _ = writers[0]

            def write_inputs(t: float) -> None:
                take(gather, None, staging, "clip")  # take with mode "clip": ~5x cheaper than np.take(out=) (measured)
                status = set_fn(*set_args)
                if status:
                    check(status, "fmi2SetReal", t)

            self.write_inputs = write_inputs
        else:
            def write_inputs(t: float) -> None:
                for staging, gather, fn, args, convert, label in writers:
                    take(gather, None, staging, "clip")
                    if convert is not None:
                        convert[:] = staging
                    status = fn(*args)
                    if status:
                        check(status, label, t)

            self.write_inputs = write_inputs

    def native_unit(self) -> dict[str, Any]:
        """What :mod:`pysim.cosim.native` needs to do this FMU's per-tick calls in C (after bind).

        Why a hook here and not in the component protocol: only an FMU has C functions to hand
        over; every other component keeps being called through its Python methods.  The arrays
        are the ones :meth:`bind` allocated (kept alive by this object), so the C core and the
        Python path exchange exactly the same values.
        """
        def addr(fn: Any) -> int:
            return ctypes.cast(fn, ctypes.c_void_p).value

        return {"instance": self._c if isinstance(self._c, int) else self._c.value,
                "do_step": addr(self._do_step_fn),
                "get": {k: addr(self._fns[f"fmi2Get{k}"]) for k in ("Real", "Integer", "Boolean")},
                "set": {k: addr(self._fns[f"fmi2Set{k}"]) for k in ("Real", "Integer", "Boolean")},
                "out_start": self._out_start, "outputs": self._native_out, "inputs": self._native_in}

    def native_advanced(self, t: float) -> None:
        """The native core stepped this FMU from ``t`` (its last step): the time its error
        messages name, as :meth:`do_step` keeps it."""
        self._time = t

    def native_failed(self, status: int, function: str, t: float) -> None:
        """Raise the error the Python path raises for ``function`` failing at ``t`` in the C core."""
        if function == "fmi2DoStep":
            self._time = t
        self._check(status, function, t)

    # ------------------------------------------------------------ hot path (rebound by bind)
    def read_outputs(self, t: float) -> None:
        """The bound outputs at ``t`` into the signal vector (replaced in :meth:`bind`)."""

    def write_inputs(self, t: float) -> None:
        """The bound inputs from the signal vector to the FMU (replaced in :meth:`bind`)."""

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep from ``t`` over ``h``."""
        self._time = t
        status = self._do_step_fn(self._c, t, h, fmi2True)
        if status:
            self._check(status, "fmi2DoStep", t)

    def events(self) -> list[dict]:
        return []

    # ------------------------------------------------------------ reuse / tear-down
    def reset(self) -> None:
        """fmi2Reset: back to the instantiated state, for another run with the same instance."""
        self._check(self._fns["fmi2Reset"](self._c), "fmi2Reset", self._time)
        self._time = None
        self._initialized = False

    def close(self) -> None:
        """Terminate (if the FMU is still in a state that allows it) and free the instance."""
        close_instance(self, self._fns, "fmi2Terminate", "fmi2FreeInstance", FMI2_ERROR, FMI2_FATAL)


#: fmpy's objects of loaded libraries whose instance was freed, by (class, folder, GUID, model
#: identifier), for the next instance of the same FMU in this process: a batch worker runs one FMU
#: hundreds of times, and fmpy's loading (dlopen, ~35 functions bound through inspect.signature)
#: cost ~3 ms of each Fig. 6 run (measured).  Not for an FMU that can be instantiated only once per
#: process, nor after an instance that ended fatal.
_released: dict[tuple[Any, ...], list[Any]] = {}


def load_library(comp: Any, fatal: int) -> None:
    """Load ``comp``'s shared library through fmpy's class for its version and interface
    (``comp.fmpy_class``, ``comp.md_element``), or take one this process loaded before and whose
    instance is freed; a library that will not load is the component's error at status ``fatal``,
    with what the FMU logged."""
    unzipdir = extracted_dir(comp.path)
    identifier = getattr(comp.md, comp.md_element).modelIdentifier
    key = (comp.fmpy_class, str(unzipdir), comp.md.guid, identifier)
    comp._library_key = key
    pool = _released.get(key)
    if pool:
        comp._slave = pool.pop()
        comp._slave.instanceName = comp.name
        return
    try:
        comp._slave = comp.fmpy_class(guid=comp.md.guid, unzipDirectory=str(unzipdir), instanceName=comp.name,
                                      modelIdentifier=identifier)
    except Exception as exc:
        raise ComponentError(comp.name, None, "loading the shared library", fatal, comp.log,
                             f"{type(exc).__name__}: {exc}") from None


def close_instance(comp: Any, fns: Mapping[str, Any], terminate: str, free: str, error: int, fatal: int) -> None:
    """End ``comp``'s instance, of any FMI version: ``fns[terminate]`` unless it failed with
    ``error`` or worse or never initialized, ``fns[free]`` unless it failed ``fatal`` (the
    standard forbids both calls then), and its library in any case; once only."""
    if comp._slave is None or comp._c is None:
        return
    slave, comp._slave = comp._slave, None
    reusable = False
    try:
        if comp._failed_status < error and comp._initialized:
            fns[terminate](comp._c)
        if comp._failed_status < fatal:
            fns[free](comp._c)
            reusable = not getattr(getattr(comp.md, comp.md_element), "canBeInstantiatedOnlyOncePerProcess", True)
    finally:
        comp._c = None
        key = getattr(comp, "_library_key", None)
        if reusable and key is not None and Path(key[1]).is_dir():
            _released.setdefault(key, []).append(slave)
        else:
            _free_library(slave)


def _free_library(slave: Any) -> None:
    try:
        slave.freeLibrary()
    except Exception:  # pragma: no cover
        pass


def _nothing(t: float) -> None:
    """A component with nothing bound in that direction."""
