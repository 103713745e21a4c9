"""One FMI 2.0 Co-Simulation FMU instance, driven through fmpy's raw C functions.

Why not fmpy's convenience methods in the loop: ``FMU2Slave.getReal`` builds
two fresh ctypes arrays and a Python list on every call, and ``_call`` adds
logging and exception plumbing; at 500 Hz times several FMUs that is most of
the run time.  Here the value references and value buffers are allocated once
in :meth:`FMUComponent.bind`, and each tick costs exactly one ``fmi2GetReal``,
one ``fmi2SetReal`` and one ``fmi2DoStep`` foreign call per FMU.

The value buffers are exposed as numpy views (``y`` for what is read, ``u``
for what is written) so the master moves data with ``np.take(..., out=...)``
and never allocates per tick.  The master may also hand its own float64 array
slice for the outputs, so ``fmi2GetReal`` writes straight into the master's
signal vector.

Every ``fmi2Status`` is checked.  ``fmi2Warning`` is tolerated (the message
stays in :attr:`FMUComponent.log`); ``fmi2Discard``, ``fmi2Error`` and
``fmi2Fatal`` raise :class:`ComponentError`, which names the component, the
simulation time and carries the FMU's own log messages (collected by a logger
callback installed at instantiation), because "fmi2DoStep failed" alone tells
a user nothing.

Extraction: each FMU file is unzipped once per process (cached by path, size
and mtime) into a temporary folder removed at exit.
"""

from __future__ import annotations

import atexit
import ctypes
import shutil
from collections import deque
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from fmpy import extract
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2True,
    fmi2ValueReference,
)
from fmpy import calloc, free
from fmpy.model_description import ModelDescription, ModelVariable, read_model_description

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
FMI2_WARNING = 1
FMI2_FATAL = 4
LOG_LINES_KEPT = 200

_extract_cache: dict[tuple[str, int, int], Path] = {}


class ComponentError(RuntimeError):
    """An FMU call failed; says which component, when, and what the FMU logged."""

    def __init__(self, component: str, time: float | None, function: str, status: int, log: Sequence[str]) -> None:
        self.component = component
        self.time = time
        self.function = function
        self.status = status
        self.log = list(log)
        status_name = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
        when = f" at t={time:.6g} s" if time is not None else ""
        text = f"component '{component}': {function} returned fmi2{status_name}{when}"
        if self.log:
            text += "\n  FMU log (last messages):\n    " + "\n    ".join(self.log[-20:])
        else:
            text += " (the FMU logged nothing)"
        super().__init__(text)


def _cleanup_extracted() -> None:
    for folder in _extract_cache.values():
        shutil.rmtree(folder, ignore_errors=True)


atexit.register(_cleanup_extracted)


def extracted_dir(fmu_path: Path) -> Path:
    """Unzip ``fmu_path`` once per process; re-extract only if the file changed."""
    fmu_path = Path(fmu_path).resolve()
    stat = fmu_path.stat()
    key = (str(fmu_path), stat.st_size, stat.st_mtime_ns)
    folder = _extract_cache.get(key)
    if folder is None or not folder.exists():
        folder = Path(extract(str(fmu_path)))
        _extract_cache[key] = folder
    return folder


def variable_unit(variable: ModelVariable) -> str | None:
    """The unit of a variable, following its declaredType when it has none itself."""
    if variable.unit:
        return variable.unit
    declared = getattr(variable, "declaredType", None)
    if declared is not None and getattr(declared, "unit", None):
        return declared.unit
    return None


def _untyped(fn: ctypes._CFuncPtr) -> ctypes._CFuncPtr:
    """A second handle on the C function ``fn`` with no argtypes (arguments must be ctypes objects)."""
    proto = ctypes.CFUNCTYPE(ctypes.c_int)
    return proto(ctypes.cast(fn, ctypes.c_void_p).value)


class FMUComponent:
    """A named FMU instance with preallocated exchange buffers (see module docstring).

    Life cycle: ``instantiate`` -> ``enter_initialization(t0, stop, values)``
    -> ``bind`` (any time before the loop) -> ``exit_initialization`` ->
    ``read_outputs`` / ``write_inputs`` / ``do_step`` per tick -> ``close``.
    """

    def __init__(
        self,
        name: str,
        fmu_path: Path,
        model_description: ModelDescription | None = None,
        logging_on: bool = False,
    ) -> None:
        self.name = name
        self.path = Path(fmu_path)
        self.md = model_description or read_model_description(str(self.path))
        if self.md.coSimulation is None:
            raise ValueError(f"component '{name}': {self.path.name} is not a co-simulation FMU")
        self.variables: dict[str, ModelVariable] = {v.name: v for v in self.md.modelVariables}
        self.logging_on = logging_on
        self.log: deque[str] = deque(maxlen=LOG_LINES_KEPT)
        self._time: float | None = None
        self._failed_status = 0
        self._slave: FMU2Slave | None = None
        self._c: ctypes.c_void_p | None = None
        self.y = np.zeros(0)
        self.u = np.zeros(0)
        self.output_names: tuple[str, ...] = ()
        self.input_names: tuple[str, ...] = ()

    # ------------------------------------------------------------ set-up
    def _logger(self, env, instance_name, status, category, message) -> None:  # noqa: ANN001 (ctypes callback)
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
        unzipdir = extracted_dir(self.path)
        self._slave = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(unzipdir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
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
        fns = self._slave._functions
        self._get_real = fns["fmi2GetReal"]
        self._set_real = fns["fmi2SetReal"]
        self._do_step = fns["fmi2DoStep"]
        try:
            self._slave.instantiate(callbacks=callbacks, loggingOn=self.logging_on)
        except Exception as exc:
            raise ComponentError(self.name, None, "fmi2Instantiate", 3, self.log) from exc
        self._c = self._slave.component

    def _check(self, status: int, function: str, time: float | None) -> None:
        """Raise on Discard/Error/Fatal; a Warning only stays in the log."""
        if status > FMI2_WARNING:
            self._failed_status = max(self._failed_status, status)
            raise ComponentError(self.name, time, function, status, self.log)

    def _vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise KeyError(f"component '{self.name}' has no variable '{name}'") from None

    def get(self, names: Sequence[str]) -> np.ndarray:
        """Read values by name (set-up path: allocates, fine outside the loop)."""
        n = len(names)
        vr = (fmi2ValueReference * n)(*[self._vr(x) for x in names])
        out = (fmi2Real * n)()
        self._check(self._get_real(self._c, vr, n, out), "fmi2GetReal", self._time)
        return np.array(out[:], dtype=float)

    def set(self, values: dict[str, float]) -> None:
        """Write values by name (set-up path)."""
        if not values:
            return
        n = len(values)
        vr = (fmi2ValueReference * n)(*[self._vr(x) for x in values])
        val = (fmi2Real * n)(*[float(v) for v in values.values()])
        self._check(self._set_real(self._c, vr, n, val), "fmi2SetReal", self._time)

    def enter_initialization(self, t0: float, stop_time: float, values: dict[str, float]) -> None:
        """setupExperiment, apply parameters/start values, enter initialization mode."""
        assert self._slave is not None, "instantiate() first"
        self._time = t0
        fns = self._slave._functions
        # toleranceDefined = false, stopTimeDefined = true
        self._check(fns["fmi2SetupExperiment"](self._c, 0, 0.0, t0, 1, stop_time), "fmi2SetupExperiment", t0)
        self.set(values)
        self._check(fns["fmi2EnterInitializationMode"](self._c), "fmi2EnterInitializationMode", t0)

    def exit_initialization(self) -> None:
        self._check(self._slave._functions["fmi2ExitInitializationMode"](self._c), "fmi2ExitInitializationMode", self._time)

    def bind(self, outputs: Sequence[str], inputs: Sequence[str], out_buffer: np.ndarray | None = None) -> None:
        """Preallocate the per-tick exchange: ``outputs`` are read into ``y``, ``u`` is written to ``inputs``.

        ``out_buffer``, if given, must be a contiguous float64 array of
        ``len(outputs)``; it becomes ``y`` and the FMU writes straight into it.
        """
        self.output_names = tuple(outputs)
        self.input_names = tuple(inputs)
        n_out, n_in = len(outputs), len(inputs)
        self._n_out, self._n_in = n_out, n_in
        self._out_vr = (fmi2ValueReference * max(n_out, 1))(*[self._vr(x) for x in outputs])
        self._in_vr = (fmi2ValueReference * max(n_in, 1))(*[self._vr(x) for x in inputs])
        if out_buffer is not None:
            if out_buffer.dtype != np.float64 or not out_buffer.flags.c_contiguous or out_buffer.size != n_out:
                raise ValueError("out_buffer must be a contiguous float64 array with one slot per output")
            self.y = out_buffer
            self._out_ptr = out_buffer.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        else:
            self._out_values = (fmi2Real * max(n_out, 1))()
            self.y = np.ctypeslib.as_array(self._out_values)[:n_out]
            self._out_ptr = self._out_values
        self._in_values = (fmi2Real * max(n_in, 1))()
        self.u = np.ctypeslib.as_array(self._in_values)[:n_in]
        if n_in:  # start from the FMU's current input values, so an unwritten slot changes nothing
            self.u[:] = self.get(self.input_names)
        # Hot-path calls: the same C functions through a prototype without
        # argtypes, called with argument objects built once here.  ctypes then
        # skips per-call argument conversion (~0.4 us per call saved, measured).
        out_addr = ctypes.cast(self._out_ptr, ctypes.c_void_p).value
        c = ctypes.c_void_p(self._c if isinstance(self._c, int) else self._c.value)
        self.raw_get = (
            _untyped(self._get_real),
            (c, ctypes.c_void_p(ctypes.addressof(self._out_vr)), ctypes.c_size_t(n_out), ctypes.c_void_p(out_addr)),
        )
        self.raw_set = (
            _untyped(self._set_real),
            (c, ctypes.c_void_p(ctypes.addressof(self._in_vr)), ctypes.c_size_t(n_in),
             ctypes.c_void_p(ctypes.addressof(self._in_values))),
        )

    # ------------------------------------------------------------ hot path
    def read_outputs(self, t: float) -> None:
        """fmi2GetReal of the bound outputs into ``y``."""
        if self._n_out:
            fn, args = self.raw_get
            status = fn(*args)
            if status:
                self._check(status, "fmi2GetReal", t)

    def write_inputs(self, t: float) -> None:
        """fmi2SetReal of ``u`` into the bound inputs."""
        if self._n_in:
            fn, args = self.raw_set
            status = fn(*args)
            if status:
                self._check(status, "fmi2SetReal", t)

    def fail(self, status: int, function: str, t: float) -> None:
        """For callers of ``raw_get``/``raw_set``: turn a non-OK status into the usual error."""
        self._check(status, function, t)

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep from ``t`` over ``h``."""
        self._time = t
        status = self._do_step(self._c, t, h, fmi2True)
        if status:
            self._check(status, "fmi2DoStep", t)

    # ------------------------------------------------------------ tear-down
    def close(self) -> None:
        """Terminate (if the FMU is still in a state that allows it) and free the instance."""
        if self._slave is None or self._c is None:
            return
        slave, self._slave = self._slave, None
        try:
            if self._failed_status < 3:
                slave._functions["fmi2Terminate"](self._c)
            if self._failed_status < FMI2_FATAL:
                slave._functions["fmi2FreeInstance"](self._c)
        finally:
            self._c = None
            try:
                slave.freeLibrary()
            except Exception:  # pragma: no cover
                pass
