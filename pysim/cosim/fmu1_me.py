"""One FMI 1.0 Model Exchange FMU as a component, integrated by the engine (through fmpy's ``fmi1``).

Why so small: the integration (CVode, events, restarts, the C right-hand side) is
:class:`~pysim.cosim.fmu_me.ModelExchangeMixin`'s, shared with FMI 2.0 and 3.0, and the loading
and typed get/set of the prefixed FMI 1.0 functions are
:class:`~pysim.cosim.fmu1_component.FMU1Component`'s.  What is left is where FMI 1.0 Model
Exchange differs (FMI 1.0 for Model Exchange, section 3):

* the instance comes from ``fmiInstantiateModel`` (fmpy's ``FMU1Model``); there is no reset,
  so a reset frees the instance and makes a new one;
* there are no modes: no event or continuous-time mode to enter (those roles are empty);
* ``fmiInitialize`` takes the tolerance and both enters and leaves initialization, with the
  first event iteration in its ``fmiEventInfo``; further iterations are ``fmiEventUpdate``
  until ``iterationConverged`` (``stateValuesChanged`` is FMI 2.0's
  ``valuesOfContinuousStatesChanged``, ``upcomingTimeEvent`` its ``nextEventTimeDefined``);
* ``fmiCompletedIntegratorStep`` is always called (FMI 1.0 has no flag to skip it), and its
  ``callEventUpdate`` is a step event;
* ``fmiGetNominalContinuousStates``, and no flag for changed nominals.

``fmiSetTime``, ``fmiSetContinuousStates``, ``fmiGetDerivatives`` and ``fmiGetEventIndicators``
have FMI 2.0's C signatures, so the native right-hand side calls them unchanged.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fmpy.fmi1 import FMU1Model, fmi1Boolean, fmi1EventInfo
from fmpy.model_description import ModelDescription

from pysim.cosim.fmu1_component import _FREE, _STATUS_OF, FMU1Component
from pysim.cosim.fmu_me import ModelExchangeMixin

FMI1_FUNCTIONS = {"set_time": "fmi1SetTime", "set_states": "fmi1SetContinuousStates",
                  "get_states": "fmi1GetContinuousStates", "get_derivatives": "fmi1GetDerivatives",
                  "get_event_indicators": "fmi1GetEventIndicators", "get_nominals": "fmi1GetNominalContinuousStates",
                  "exit_initialization_mode": "fmi1Initialize", "new_discrete_states": "fmi1EventUpdate",
                  "completed_integrator_step": "fmi1CompletedIntegratorStep"}
# Declared here from the standard, as FMU1Component does for fmiInitializeSlave.
_INITIALIZE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_char, ctypes.c_double, ctypes.POINTER(fmi1EventInfo))
_EVENT_UPDATE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_char, ctypes.POINTER(fmi1EventInfo))
_COMPLETED = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(fmi1Boolean))



def _true(flag: bytes) -> bool:
    """An fmiBoolean (a char: ctypes gives b"\\x00" for false, which is truthy as bytes)."""
    return flag != b"\x00"


class ModelExchangeFMU1(ModelExchangeMixin, FMU1Component):
    """An FMI 1.0 Model Exchange FMU integrated by CVode between communication points (see module docstring)."""

    md_element = "modelExchange"
    fmpy_class = FMU1Model
    instantiate_name = "fmi1InstantiateModel"
    LIFE = {"terminate": ("Terminate", _STATUS_OF), "free": ("FreeModelInstance", _FREE)}
    FN = FMI1_FUNCTIONS

    def __init__(self, name: str, fmu_path: Path, model_description: ModelDescription | None = None,
                 logging_on: bool = False, rtol: float | None = None, method: str | None = None) -> None:
        super().__init__(name, fmu_path, model_description, logging_on, rtol, method)
        self.needs_completed_step = True  # FMI 1.0: after every completed integrator step

    def instantiate(self) -> None:
        super().instantiate()
        raw = self._slave._functions
        address = {n: ctypes.cast(raw[n], ctypes.c_void_p).value
                   for n in ("fmi1Initialize", "fmi1EventUpdate", "fmi1CompletedIntegratorStep")}
        self._initialize = _INITIALIZE(address["fmi1Initialize"])
        self._event_update = _EVENT_UPDATE(address["fmi1EventUpdate"])
        self._completed = _COMPLETED(address["fmi1CompletedIntegratorStep"])
        self._info = fmi1EventInfo()
        self._info_pending = False
        self._call_event_update = fmi1Boolean()

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        """Start values and parameters (before fmiInitialize, the only time FMI 1.0 takes them)."""
        assert self._slave is not None, "instantiate() first"
        self._time = start_time
        self._check(self._fns["fmi1SetTime"](self._c, start_time), "fmi1SetTime", start_time)
        self.set(values)

    def _exit_initialization_mode(self) -> None:
        """fmiInitialize (tolerance controlled): its event info is the first event iteration."""
        self._check(self._initialize(self._c, b"\x01", self.rtol, ctypes.byref(self._info)), "fmi1Initialize", self._time)
        self._info_pending = True

    def _new_discrete_states(self, t: float) -> tuple[bool, bool, bool, bool, float]:
        info = self._info
        if self._info_pending:  # fmiInitialize's
            self._info_pending = False
        else:
            self._check(self._event_update(self._c, b"\x00", ctypes.byref(info)), "fmi1EventUpdate", t)
        return (not _true(info.iterationConverged), _true(info.stateValuesChanged), False, _true(info.terminateSimulation),
                info.nextEventTime if _true(info.upcomingTimeEvent) else math.inf)

    def _completed_step(self, t: float) -> tuple[bool, bool]:
        self._check(self._completed(self._c, ctypes.byref(self._call_event_update)), "fmi1CompletedIntegratorStep", t)
        return _true(self._call_event_update.value), False

    def reset(self) -> None:
        """FMI 1.0 Model Exchange has no reset: a new instance, from the same library."""
        self.close()
        self.instantiate()
        self._time = None
