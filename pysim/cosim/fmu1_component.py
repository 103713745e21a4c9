"""One FMI 1.0 Co-Simulation FMU (stand-alone) as a :mod:`pysim.cosim.component`, through fmpy's ``fmi1``.

Why a subclass of the FMI 2.0 component: FMI 1.0's getters, setters and ``fmiDoStep`` take the
same arguments as FMI 2.0's (value references, a count, a value array; time, step, a flag),
so the typed exchange of :class:`~pysim.cosim.fmu_component.FMUComponent` (set-up path, bound
per-tick buffers) is reused as is, over the FMI 1.0 functions.  What differs is handled here:

* the functions are named ``<modelIdentifier>_fmi...`` (fmpy's ``FMU1Slave`` binds them) and
  an ``fmiBoolean`` is a ``char``, so Boolean values go through a one-byte buffer;
* the life cycle: ``fmiInstantiateSlave`` with the FMU's location as a file URI (and
  ``resources/`` below it), start values set before ``fmiInitializeSlave``, which both enters
  and leaves initialization (there is no separate exit), then ``fmiDoStep``;
  ``fmiResetSlave``, ``fmiTerminateSlave``, ``fmiFreeSlaveInstance``.  A value set after
  initialization is therefore only accepted for inputs (the FMU's rule), e.g. not a state
  from an ``[initial]`` provider;
* the native stepping core calls FMI 2.0 and 3.0 function types (an ``fmi2Boolean`` is an int,
  and ``fmi2DoStep``'s flag too; FMI 1.0's are chars), so an FMI 1.0 FMU runs on the Python
  path for stepped components, beside the native units; ``pysim check`` says so.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping
from typing import Any

from fmpy import calloc, free
from fmpy.fmi1 import (
    FMU1Slave,
    fmi1CallbackAllocateMemoryTYPE,
    fmi1CallbackFreeMemoryTYPE,
    fmi1CallbackFunctions,
    fmi1CallbackLoggerTYPE,
    fmi1Integer,
    fmi1Real,
)

from pysim.cosim.errors import ComponentError
from pysim.cosim.fmu_component import FMI2_ERROR, FMI2_FATAL, FMUComponent, close_instance, load_library

_EXCHANGE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
_DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_char)
# Declared here from the standard (fmpy 0.3.32 types fmiInitializeSlave's result as a string).
_INITIALIZE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_char, ctypes.c_double)
_STATUS_OF = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p)
_FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
KINDS = ("Real", "Integer", "Boolean", "String")


class FMU1Component(FMUComponent):
    """A named FMI 1.0 Co-Simulation instance (see module docstring)."""

    fmi_version = "1.0"
    _c_types = {"Real": fmi1Real, "Integer": fmi1Integer, "Boolean": ctypes.c_int8}  # fmiBoolean: char
    native = False  # not in the native core: it calls FMI 2.0 function types (see module docstring)
    #: the modelDescription element this class runs, fmpy's class that loads its library, the
    #: instantiation function, and the life-cycle functions it calls (role -> FMI 1.0 name, type)
    md_element = "coSimulation"
    fmpy_class = FMU1Slave
    instantiate_name = "fmi1InstantiateSlave"
    LIFE = {"initialize": ("InitializeSlave", _INITIALIZE), "reset": ("ResetSlave", _STATUS_OF),
            "terminate": ("TerminateSlave", _STATUS_OF), "free": ("FreeSlaveInstance", _FREE)}

    def instantiate(self) -> None:
        """Load the binary and create the slave with our logger callback."""
        load_library(self, FMI2_FATAL)
        callbacks = fmi1CallbackFunctions()
        callbacks.logger = fmi1CallbackLoggerTYPE(self._logger)
        callbacks.allocateMemory = fmi1CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi1CallbackFreeMemoryTYPE(free)
        callbacks.stepFinished = None
        try:  # formats the variadic message in C, as fmpy itself does
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
        except Exception:  # pragma: no cover - platform without the proxy library
            pass
        self._callbacks = callbacks
        raw = self._slave._functions
        # The FMI 2.0 names FMUComponent calls, over the FMI 1.0 functions, with void* value
        # arrays (fmpy types fmiBoolean arrays as char*, the bound buffers are int8); beside
        # them every FMI 1.0 function by its own name (fmpy's "fmi1<name>").
        self._fns = {**raw, **{f"fmi2{verb}{kind}": _EXCHANGE(ctypes.cast(raw[f"fmi1{verb}{kind}"], ctypes.c_void_p).value)
                               for verb in ("Get", "Set") for kind in KINDS}}
        self._life = {role: proto(ctypes.cast(raw[f"fmi1{name}"], ctypes.c_void_p).value)
                      for role, (name, proto) in self.LIFE.items()}
        do_step = raw.get("fmi1DoStep")  # Co-Simulation only
        self._do_step_fn = _DO_STEP(ctypes.cast(do_step, ctypes.c_void_p).value) if do_step else None
        try:  # fmpy passes the extracted FMU's folder as fmuLocation (a file: URI)
            self._slave.instantiate(functions=callbacks, loggingOn=self.logging_on)
        except Exception:
            self._slave.component = None
        if not self._slave.component:
            raise ComponentError(self.name, None, self.instantiate_name, FMI2_ERROR, self.log,
                                 "the FMU returned no instance")
        self._c = self._slave.component
        self._failed_status = 0
        self._initialized = False

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        """Start values, then fmiInitializeSlave (stop time defined, as fmpy)."""
        assert self._slave is not None, "instantiate() first"
        self._time = start_time
        self.set(values)
        self._check(self._life["initialize"](self._c, start_time, b"\x01", stop_time),
                    "fmi1InitializeSlave", start_time)
        self._initialized = True

    def exit_initialization(self) -> None:
        """Nothing to do: fmiInitializeSlave (in :meth:`setup`) already left initialization."""

    def do_step(self, t: float, h: float) -> None:
        """fmiDoStep from ``t`` over ``h`` (newStep = true)."""
        self._time = t
        status = self._do_step_fn(self._c, t, h, b"\x01")
        if status:
            self._check(status, "fmi1DoStep", t)

    def native_failed(self, status: int, function: str, t: float) -> None:  # pragma: no cover - never native
        raise AssertionError("an FMI 1.0 component never runs in the native core")

    def reset(self) -> None:
        """fmiResetSlave: back to the instantiated state, for another run with the same instance."""
        self._check(self._life["reset"](self._c), "fmi1ResetSlave", self._time)
        self._time = None
        self._initialized = False

    def close(self) -> None:
        """Terminate (if the FMU is still in a state that allows it) and free the instance."""
        close_instance(self, self._life, "terminate", "free", FMI2_ERROR, FMI2_FATAL)
