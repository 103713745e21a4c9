"""One FMI 3.0 Model Exchange FMU as a component, integrated by the engine (through fmpy's ``fmi3``).

Why so small: the integration (CVode, events, restarts, the C right-hand side) is
:class:`~pysim.cosim.fmu_me.ModelExchangeMixin`'s, shared with FMI 2.0, and the loading,
typed get/set, arrays and exchange buffers are :class:`~pysim.cosim.fmu3_component.FMU3Component`'s.
What is left is where FMI 3.0 Model Exchange differs from FMI 2.0 (FMI 3.0, section 3):

* the instance comes from ``fmi3InstantiateModelExchange`` (fmpy's ``FMU3Model``);
* there is no ``fmi2SetupExperiment``: the tolerance and stop time go to
  ``fmi3EnterInitializationMode`` (tolerance defined: the FMU may use it for its own iterations);
* the event iteration calls ``fmi3UpdateDiscreteStates``, whose out-parameters replace FMI 2.0's
  ``fmi2EventInfo`` (``discreteStatesNeedUpdate`` is ``newDiscreteStatesNeeded``);
* the derivatives come from ``fmi3GetContinuousStateDerivatives``.

Every other call has FMI 2.0's C signature (``fmi3Float64`` is a double, ``fmi3Status`` the same
enumeration), so the native right-hand side (``native/model_exchange.c``) calls them unchanged.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Mapping
from typing import Any

from fmpy.fmi3 import FMU3Model, fmi3Boolean, fmi3Float64

from pysim.cosim.fmu3_component import FMU3Component
from pysim.cosim.fmu_me import ModelExchangeMixin

FMI3_FUNCTIONS = {"set_time": "fmi3SetTime", "set_states": "fmi3SetContinuousStates",
                  "get_states": "fmi3GetContinuousStates", "get_derivatives": "fmi3GetContinuousStateDerivatives",
                  "get_event_indicators": "fmi3GetEventIndicators", "get_nominals": "fmi3GetNominalsOfContinuousStates",
                  "enter_event_mode": "fmi3EnterEventMode", "enter_continuous_time_mode": "fmi3EnterContinuousTimeMode",
                  "exit_initialization_mode": "fmi3ExitInitializationMode",
                  "new_discrete_states": "fmi3UpdateDiscreteStates", "completed_integrator_step": "fmi3CompletedIntegratorStep"}


class ModelExchangeFMU3(ModelExchangeMixin, FMU3Component):
    """An FMI 3.0 Model Exchange FMU integrated by CVode between communication points (see module docstring)."""

    fmpy_class = FMU3Model
    FN = FMI3_FUNCTIONS

    def _create_instance(self) -> None:
        self._slave.instantiate(loggingOn=self.logging_on, logMessage=self._logger)

    def instantiate(self) -> None:
        super().instantiate()
        self._flags3 = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64())
        self._flag3_refs = tuple(ctypes.byref(f) for f in self._flags3)
        self._step_flags = (fmi3Boolean(), fmi3Boolean())
        self._step_flag_refs = tuple(ctypes.byref(f) for f in self._step_flags)

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        """Parameters and start values, then Initialization Mode with the tolerance and stop time."""
        assert self._slave is not None, "instantiate() first"
        self.set(values)
        self._time = start_time
        self._check(self._fns["fmi3EnterInitializationMode"](self._c, True, self.rtol, start_time, True, stop_time),
                    "fmi3EnterInitializationMode", start_time)

    def _exit_initialization_mode(self) -> None:
        super()._exit_initialization_mode()
        self._shadow = {}  # from now on the FMU's own values, as FMU3Component.exit_initialization does

    def _new_discrete_states(self, t: float) -> tuple[bool, bool, bool, bool, float]:
        need, terminate, nominals, values, defined, next_time = self._flags3
        self._check(self._fns["fmi3UpdateDiscreteStates"](self._c, *self._flag3_refs), "fmi3UpdateDiscreteStates", t)
        return (bool(need.value), bool(values.value), bool(nominals.value), bool(terminate.value),
                next_time.value if defined.value else math.inf)

    def _completed_step(self, t: float) -> tuple[bool, bool]:
        self._check(self._fns["fmi3CompletedIntegratorStep"](self._c, True, *self._step_flag_refs),
                    "fmi3CompletedIntegratorStep", t)
        return bool(self._step_flags[0].value), bool(self._step_flags[1].value)
