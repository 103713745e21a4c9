"""Model Exchange FMUs as :mod:`pysim.cosim.component` s: the engine integrates them.

The integration is :class:`ModelExchangeMixin`, for every FMI version; :class:`ModelExchangeFMU`
is its FMI 2.0 layer (FMI 3.0's is :mod:`pysim.cosim.fmu3_me`, FMI 1.0's
:mod:`pysim.cosim.fmu1_me`), each a handful of calls whose out-parameters differ between
versions.  The rest of this docstring is written in FMI 2.0's names; the others are listed there.

Why a mixin over each version's Co-Simulation component class (``FMUComponent``,
``FMU3Component``, ``FMU1Component``): everything but the step is the same as for a
Co-Simulation FMU (loading, logging, typed get/set, the exchange buffers, status
checks, errors carrying the FMU's log), so recording, checks, run folders and batches need no
second path.  Only ``do_step`` differs: instead of ``fmi2DoStep``, CVode (the SUNDIALS build
fmpy ships, :mod:`fmpy.sundials`) integrates the FMU's states over the communication step.

Why CVode with a dense Newton solver: it is the solver fmpy, OMSimulator and PyFMI use for
Model Exchange, error-controlled, with a root finder that locates state events to
``100 * uround * (|t| + |h|)`` (8e-11 s an hour into a run).  BDF by default, which does
not stall on the stiff models tools export (servos, friction); ``method = "Adams"`` for smooth
non-stiff plants (see docs/model-exchange.md for the measurements).  Tolerances: ``rtol``
(default 1e-8, per component), and ``atol_i = rtol * nominal_i`` from
``fmi2GetNominalsOfContinuousStates``, as fmpy does.

The step, as the FMI 2.0 standard prescribes (section 3.1):

* the master holds the inputs over ``[t_k, t_k+1]``, so the right-hand side jumps at ``t_k``
  when an input changed: CVode is restarted there (``CVodeReInit``), never carried across;
  with unchanged inputs it continues with its step size and order;
* CVode stops exactly at the next time event and at the communication point
  (``CVodeSetStopTime``), never integrates past them and interpolates back;
* after each integrator step ``fmi2CompletedIntegratorStep`` when the FMU needs it
  (``completedIntegratorStepNotNeeded`` false; CVode then runs one step per call), and a step
  event when it asks for event mode;
* state events from the event indicators (``CVodeRootInit``), time events from
  ``nextEventTime``, step events and changed discrete inputs each enter event mode, where
  ``fmi2NewDiscreteStates`` is repeated while ``newDiscreteStatesNeeded``; then the states
  are read back (``valuesOfContinuousStatesChanged``), the nominals too when they changed,
  and CVode restarts from them;
* ``terminateSimulation`` ends the run as a failure naming it, with the trace so far.

The per-evaluation calls (``fmi2SetTime``, ``fmi2SetContinuousStates``, ``fmi2GetDerivatives``,
``fmi2GetEventIndicators``) are made from C when the native core is built
(``native/model_exchange.c``: CVode calls it directly), else from Python callbacks on the raw C
functions; both give the same numbers.  The master's native loop steps this component through
its Python methods (one CVode call per communication step, or per internal step when the FMU
needs ``fmi2CompletedIntegratorStep``).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.fmi2 import FMU2Model, fmi2Boolean, fmi2EventInfo, fmi2True
from fmpy.model_description import ModelDescription

from pysim.cosim import native as native_core
from pysim.cosim.errors import ComponentError
from pysim.cosim.fmu_component import FMI2_ERROR, FMI2_WARNING, FMUComponent

DEFAULT_RTOL = 1e-8
SOLVER = "CVode"
#: CVode's linear multistep families: BDF (orders 1-5, for stiff models; the default, as in fmpy,
#: PyFMI and OMSimulator: an importer cannot know an FMU is not stiff) and Adams-Moulton (orders
#: 1-12: for smooth non-stiff models such as rigid-body plants, fewer steps at tight tolerances).
METHODS = {"BDF": 2, "Adams": 1}
DEFAULT_METHOD = "BDF"
#: A stop this close to a communication point or a time event (relative to max(1, |t|)) is at
#: it: CVode refuses an interval below ~2 uround |t|, and the states move by ~1e-12 |dx| at most.
SAME_TIME = 1e-12
#: Event iterations at one instant before the FMU is called broken (a newDiscreteStatesNeeded
#: that never clears would hang the run).
MAX_EVENT_ITERATIONS = 1000
#: Events kept in the component's decision log (events.json); counted beyond.
EVENTS_KEPT = 10000
#: Internal CVode steps per CVode call before it gives up (CV_TOO_MUCH_WORK names it).
MAX_NUM_STEPS = 100000
FMI2_DISCARD = 2
CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN = 0, 1, 2
CV_NORMAL, CV_ONE_STEP = 1, 2

_dbl, _vp, _sz, _int = ctypes.c_double, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int
_SET_TIME = ctypes.CFUNCTYPE(_int, _vp, _dbl)
_ARRAY = ctypes.CFUNCTYPE(_int, _vp, _vp, _sz)  # fmi2SetContinuousStates, GetDerivatives, GetEventIndicators
_STATUS = ctypes.CFUNCTYPE(_int, _vp)  # fmi2EnterEventMode, fmi2EnterContinuousTimeMode
_NEW_STATES = ctypes.CFUNCTYPE(_int, _vp, ctypes.POINTER(fmi2EventInfo))
_COMPLETED = ctypes.CFUNCTYPE(_int, _vp, fmi2Boolean, ctypes.POINTER(fmi2Boolean), ctypes.POINTER(fmi2Boolean))


_SUNDIALS: Any = None


def _sundials() -> Any:
    """fmpy's SUNDIALS binding and the few functions it leaves unbound (stop time, array access,
    freeing), loaded on first use: a run without Model Exchange never loads the libraries."""
    global _SUNDIALS
    if _SUNDIALS is None:
        from types import SimpleNamespace

        from fmpy import sundials
        from fmpy.sundials import libraries

        extra = {}
        for lib, name, args, res in [(libraries.sundials_cvode, "CVodeSetStopTime", [_vp, _dbl], _int),
                                     (libraries.sundials_cvode, "CVodeSetUserData", [_vp, _vp], _int),
                                     (libraries.sundials_nvecserial, "N_VGetArrayPointer_Serial", [_vp], _vp),
                                     (libraries.sundials_core, "SUNLinSolFree", [_vp], _int),
                                     (libraries.sundials_core, "SUNMatDestroy", [_vp], None),
                                     (libraries.sundials_core, "SUNContext_Free", None, _int)]:
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, res
            extra[name] = fn
        _SUNDIALS = SimpleNamespace(**{k: getattr(sundials, k) for k in dir(sundials) if not k.startswith("_")}, **extra)
    return _SUNDIALS


class _MEUnit(ctypes.Structure):
    """native/model_exchange.c's MEUnit: the FMU functions its right-hand side calls, and a failure."""

    _fields_ = [("instance", _vp), ("set_time", _vp), ("set_states", _vp), ("get_derivatives", _vp),
                ("get_event_indicators", _vp), ("data", _vp), ("nx", ctypes.c_int64), ("nz", ctypes.c_int64),
                ("n", ctypes.c_int64), ("fail_function", ctypes.c_int32), ("fail_status", ctypes.c_int32),
                ("fail_time", _dbl)]


def _address(fn: Any) -> int:
    return ctypes.cast(fn, _vp).value


def _typed(proto: Any, fn: Any) -> Any:
    return proto(ctypes.cast(fn, _vp).value)


def _no_mode(c: Any) -> int:
    return 0


#: The roles the solver calls, by FMI function (FMI 2.0's names; each version layer has its own).
FMI2_FUNCTIONS = {"set_time": "fmi2SetTime", "set_states": "fmi2SetContinuousStates",
                  "get_states": "fmi2GetContinuousStates", "get_derivatives": "fmi2GetDerivatives",
                  "get_event_indicators": "fmi2GetEventIndicators", "get_nominals": "fmi2GetNominalsOfContinuousStates",
                  "enter_event_mode": "fmi2EnterEventMode", "enter_continuous_time_mode": "fmi2EnterContinuousTimeMode",
                  "exit_initialization_mode": "fmi2ExitInitializationMode", "new_discrete_states": "fmi2NewDiscreteStates",
                  "completed_integrator_step": "fmi2CompletedIntegratorStep"}
#: native/model_exchange.c's failure codes, by role
_ME_ROLES = {1: "set_time", 2: "set_states", 3: "get_derivatives", 4: "get_event_indicators"}


class ModelExchangeMixin:
    """The engine's Model Exchange integration, for any FMI version (see module docstring).

    Mixed in before a component class of one FMI version (the loading, typed get/set and
    exchange buffers); the version layer gives ``FN`` (the FMI function of each role, all of
    them with FMI 2.0's C signatures, which FMI 3.0's share), ``setup`` and the two calls whose
    out-parameters differ between versions: :meth:`_new_discrete_states` and
    :meth:`_completed_step`."""

    md_element = "modelExchange"
    native = False  # stepped through its Python methods (CVode's right-hand side is C, model_exchange.c)
    FN: Mapping[str, str]  # the version layer's FMI function of each role

    def __init__(self, name: str, fmu_path: Path, model_description: ModelDescription | None = None,
                 logging_on: bool = False, rtol: float | None = None, method: str | None = None) -> None:
        super().__init__(name, fmu_path, model_description, logging_on)
        self.rtol = DEFAULT_RTOL if rtol is None else float(rtol)
        if not (math.isfinite(self.rtol) and 0 < self.rtol < 1):
            raise ValueError(f"component '{name}': rtol must be a number in (0, 1), got {rtol!r}")
        self.method = DEFAULT_METHOD if method is None else method
        if self.method not in METHODS:
            raise ValueError(f"component '{name}': method must be one of {', '.join(METHODS)}, got {method!r}")
        me = self.md.modelExchange
        self.nx = int(self.md.numberOfContinuousStates or 0)
        self.nz = int(self.md.numberOfEventIndicators or 0)
        self.needs_completed_step = bool(me.needsCompletedIntegratorStep)
        self._cvode: _CVode | None = None
        self._events: list[dict] = []
        self.events_counted = 0

    # ------------------------------------------------------------ version layer
    def _new_discrete_states(self, t: float) -> tuple[bool, bool, bool, bool, float]:
        """One event iteration: (more needed, states changed, nominals changed, terminate, next time event or inf)."""
        raise NotImplementedError

    def _completed_step(self, t: float) -> tuple[bool, bool]:
        """The completed integrator step: (enter event mode, terminate)."""
        raise NotImplementedError

    # ------------------------------------------------------------ set-up
    def instantiate(self) -> None:
        super().instantiate()
        fns, fn = self._fns, self.FN
        self._set_time = _typed(_SET_TIME, fns[fn["set_time"]])
        self._set_x = _typed(_ARRAY, fns[fn["set_states"]])
        self._get_x = _typed(_ARRAY, fns[fn["get_states"]])
        self._get_dx = _typed(_ARRAY, fns[fn["get_derivatives"]])
        self._get_z = _typed(_ARRAY, fns[fn["get_event_indicators"]])
        self._get_nominals = _typed(_ARRAY, fns[fn["get_nominals"]])
        # FMI 1.0 has no modes (no function for these roles)
        self._enter_event = _typed(_STATUS, fns[fn["enter_event_mode"]]) if fn.get("enter_event_mode") else _no_mode
        self._enter_ct = (_typed(_STATUS, fns[fn["enter_continuous_time_mode"]]) if fn.get("enter_continuous_time_mode")
                          else _no_mode)
        self._events, self.events_counted = [], 0

    def _exit_initialization_mode(self) -> None:
        fn = self.FN
        self._check(self._fns[fn["exit_initialization_mode"]](self._c), fn["exit_initialization_mode"], self._time)

    def exit_initialization(self) -> None:
        """Exit initialization into event mode, iterate the initial event, start the solver."""
        fn = self.FN
        self._exit_initialization_mode()
        self._initialized = True
        self._event_iteration(self._time)
        self._check(self._enter_ct(self._c), fn.get("enter_continuous_time_mode"), self._time)
        self._x = np.zeros(self.nx)
        self._x_addr = self._x.ctypes.data  # numpy's .ctypes costs microseconds per access: taken once
        self._check(self._get_x(self._c, self._x_addr, self.nx), fn["get_states"], self._time)
        self._cvode = _CVode(self)
        self._restart = True

    def bind(self, signals: np.ndarray, outputs: Sequence[str], out_start: int,
             inputs: Sequence[str], in_slots: Sequence[int]) -> None:
        """As for CS, plus what an input change means for the solver: a continuous input that
        changed restarts CVode at the communication point; a discrete one is an input event."""
        super().bind(signals, outputs, out_start, inputs, in_slots)
        slot_of = dict(zip(inputs, in_slots, strict=True))
        discrete = [n for n in inputs if self.variables[n].variability != "continuous" or self.variables[n].type != "Real"]
        self._in_slots = np.array(list(in_slots), dtype=np.intp)
        self._discrete_slots = np.array([slot_of[n] for n in discrete], dtype=np.intp)
        self._held = self._held_discrete = b""  # nothing set yet
        self._write_held = self.write_inputs
        if len(self._in_slots):
            self.write_inputs = self._write_inputs

    def _write_inputs(self, t: float) -> None:
        """Set the inputs; note a change (restart) and handle a discrete change as an event."""
        values = self._signals.take(self._in_slots).tobytes()  # bytes: the cheapest exact comparison (NaN too)
        if values == self._held:
            return
        self._held = values
        discrete = self._signals.take(self._discrete_slots).tobytes()
        if not self._initialized or self._cvode is None:  # initialization mode: any input may be set
            self._held_discrete = discrete
            self._write_held(t)
            return
        if discrete != self._held_discrete:  # discrete inputs are set in event mode (FMI 2.0, 3.2.1)
            self._held_discrete = discrete
            self._handle_event(t, "input", set_inputs=self._write_held)
        else:
            self._write_held(t)
        self._restart = True

    # ------------------------------------------------------------ events
    def _event_iteration(self, t: float) -> None:
        """The event iteration until the FMU needs no more (FMI 2.0, 3.1; FMI 3.0, 3.2.2: event mode)."""
        name = self.FN["new_discrete_states"]
        self._values_changed = self._nominals_changed = False
        for _ in range(MAX_EVENT_ITERATIONS):
            more, values_changed, nominals_changed, terminate, next_event = self._new_discrete_states(t)
            self._values_changed |= values_changed
            self._nominals_changed |= nominals_changed
            if terminate:
                self._terminate(t, name)
            if not more:
                break
        else:
            raise ComponentError(self.name, t, name, FMI2_ERROR, self.log,
                                 f"the FMU still needs discrete-state updates after {MAX_EVENT_ITERATIONS} event iterations "
                                 "at one instant (its event iteration does not converge)")
        self._next_event = next_event
        if self._next_event <= t:
            raise ComponentError(self.name, t, name, FMI2_ERROR, self.log,
                                 f"nextEventTime = {self._next_event!r} is not after the event at t = {t!r} (the standard "
                                 "asks for a later time; this would repeat the event forever)")

    def _terminate(self, t: float, function: str) -> None:
        raise ComponentError(self.name, t, function, FMI2_DISCARD, self.log,
                             "the FMU asked to end the simulation (terminateSimulation = true); the trace ends here")

    def _log_event(self, t: float, kind: str, roots: Sequence[int] = ()) -> None:
        self.events_counted += 1
        if len(self._events) < EVENTS_KEPT:
            entry: dict[str, Any] = {"t": t, "event": f"{kind} event"}
            if len(roots):
                entry["indicators"] = [int(i) for i, r in enumerate(roots) if r]
            self._events.append(entry)

    def events(self) -> list[dict]:
        """The FMU's events (state, time, step, input), as events.json records them; past
        EVENTS_KEPT (a chattering model) only how many more there were."""
        more = self.events_counted - len(self._events)
        tail = [{"t": self._time, "event": f"{more} more events not kept (the first {EVENTS_KEPT} are)"}] if more else []
        return list(self._events) + tail

    def _handle_event(self, t: float, kind: str, roots: Sequence[int] = (), set_inputs: Any = None) -> None:
        """Event mode at ``t`` (the inputs set there for an input event), the event iteration,
        back to continuous time; restart from the states."""
        self._log_event(t, kind, roots)
        fn = self.FN
        self._check(self._enter_event(self._c), fn.get("enter_event_mode"), t)
        if set_inputs is not None:
            set_inputs(t)
        self._event_iteration(t)
        self._check(self._enter_ct(self._c), fn.get("enter_continuous_time_mode"), t)
        if self._values_changed:
            self._check(self._get_x(self._c, self._x_addr, self.nx), fn["get_states"], t)
        if self._nominals_changed:
            self._cvode.update_tolerances()
        self._restart = True

    # ------------------------------------------------------------ the step
    def do_step(self, t: float, h: float) -> None:
        """Integrate the FMU over ``[t, t + h]`` with its events (see module docstring)."""
        self._time = t
        t_end = t + h
        cvode = self._cvode
        x = self._x
        t_cur = t
        while True:
            span = SAME_TIME * max(1.0, abs(t_end))
            if self._next_event <= t_cur + span:  # a time event now (also one left at a communication point)
                t_cur = self._time_event(t_cur)
                continue
            if t_end - t_cur <= span:
                break
            if self._restart:
                cvode.restart(t_cur, x)
                self._restart = False
            t_stop = min(t_end, self._next_event)
            flag, t_cur, roots = cvode.advance(t_stop)
            self._at(t_cur)
            self._time = t_cur
            step_event = False
            if self.needs_completed_step:
                step_event, terminate = self._completed_step(t_cur)
                if terminate:
                    self._terminate(t_cur, self.FN["completed_integrator_step"])
            if flag == CV_ROOT_RETURN:
                self._handle_event(t_cur, "state", roots)
            elif self._next_event <= t_cur + SAME_TIME * max(1.0, abs(t_cur)):
                t_cur = self._time_event(t_cur)
            elif step_event:
                self._handle_event(t_cur, "step")
        if t_cur != t_end:
            self._at(t_end)
        self._time = t_end

    def _time_event(self, t: float) -> float:
        """The time event due at ``t`` (or within SAME_TIME after it): the FMU is put at exactly its
        nextEventTime, so that its own ``time >= t_event`` test holds; returns that time."""
        t = max(t, self._next_event)
        self._at(t)
        self._time = t
        self._handle_event(t, "time")
        return t

    def _at(self, t: float) -> None:
        """The FMU at time ``t`` with the solver's states (CVode evaluates it elsewhere in between)."""
        status = self._set_time(self._c, t)
        if status > FMI2_WARNING:
            self._check(status, self.FN["set_time"], t)
        status = self._set_x(self._c, self._x_addr, self.nx) if self.nx else 0
        if status > FMI2_WARNING:
            self._check(status, self.FN["set_states"], t)

    # ------------------------------------------------------------ reuse / tear-down
    def reset(self) -> None:
        self._free_solver()
        super().reset()

    def close(self) -> None:
        self._free_solver()
        super().close()

    def _free_solver(self) -> None:
        cvode, self._cvode = self._cvode, None
        if cvode is not None:
            cvode.free()


class ModelExchangeFMU(ModelExchangeMixin, FMUComponent):
    """An FMI 2.0 Model Exchange FMU integrated by CVode between communication points (see module docstring)."""

    fmpy_class = FMU2Model
    FN = FMI2_FUNCTIONS

    def instantiate(self) -> None:
        super().instantiate()
        self._new_states = _typed(_NEW_STATES, self._fns["fmi2NewDiscreteStates"])
        self._completed = _typed(_COMPLETED, self._fns["fmi2CompletedIntegratorStep"])
        self._info = fmi2EventInfo()
        self._enter_flag, self._terminate_flag = fmi2Boolean(), fmi2Boolean()

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        """As for CS, with the tolerance defined: an FMU may use it for its own iterations."""
        assert self._slave is not None, "instantiate() first"
        self._time = start_time
        self._check(self._fns["fmi2SetupExperiment"](self._c, 1, self.rtol, start_time, 1, stop_time),
                    "fmi2SetupExperiment", start_time)
        self.set(values)
        self._check(self._fns["fmi2EnterInitializationMode"](self._c), "fmi2EnterInitializationMode", start_time)

    def _new_discrete_states(self, t: float) -> tuple[bool, bool, bool, bool, float]:
        info = self._info
        self._check(self._new_states(self._c, ctypes.byref(info)), "fmi2NewDiscreteStates", t)
        return (bool(info.newDiscreteStatesNeeded), bool(info.valuesOfContinuousStatesChanged),
                bool(info.nominalsOfContinuousStatesChanged), bool(info.terminateSimulation),
                info.nextEventTime if info.nextEventTimeDefined else math.inf)

    def _completed_step(self, t: float) -> tuple[bool, bool]:
        self._check(self._completed(self._c, fmi2True, ctypes.byref(self._enter_flag), ctypes.byref(self._terminate_flag)),
                    "fmi2CompletedIntegratorStep", t)
        return bool(self._enter_flag.value), bool(self._terminate_flag.value)


class _CVode:
    """CVode over one ME instance: BDF or Adams, dense Newton, root functions = the event indicators.

    The right-hand side and the root function call the FMU from CVode; a failed FMU call is
    kept (function, status, time) and turned into the ComponentError after CVode returns, since
    an exception cannot cross the C frames.  ``fmi2Discard`` in the right-hand side is a
    recoverable failure for CVode (it retries with a smaller step), as the standard intends."""

    def __init__(self, fmu: ModelExchangeMixin) -> None:
        sd = self.sd = _sundials()
        self.fmu = fmu
        self.n = max(1, fmu.nx)  # a model without states gets one dummy state (as fmpy does)
        self.failure: tuple[str, int, float] | None = None
        self.error_text = ""
        self.ctx = sd.SUNContext()
        self._ok(sd.SUNContext_Create(sd.SUN_COMM_NULL, ctypes.byref(self.ctx)), "SUNContext_Create")
        self.y = sd.N_VNew_Serial(self.n, self.ctx)
        self.abstol = sd.N_VNew_Serial(self.n, self.ctx)
        self.y_np = np.ctypeslib.as_array(ctypes.cast(sd.N_VGetArrayPointer_Serial(self.y), ctypes.POINTER(_dbl)), (self.n,))
        self.atol_np = np.ctypeslib.as_array(ctypes.cast(sd.N_VGetArrayPointer_Serial(self.abstol),
                                                         ctypes.POINTER(_dbl)), (self.n,))
        self.y_np[:] = fmu._x if fmu.nx else 0.0
        self.mem = sd.CVodeCreate(METHODS[fmu.method], self.ctx)
        self._c = ctypes.c_void_p(fmu._c if isinstance(fmu._c, int) else fmu._c.value)
        self._get_data = sd.N_VGetArrayPointer_Serial
        lib = native_core.library() if native_core.wanted(None) else None
        self.unit: _MEUnit | None = None
        if lib is not None:  # CVode calls C, which calls the FMU (native/model_exchange.c)
            fns, fn = fmu._fns, fmu.FN
            self.unit = _MEUnit(self._c.value, _address(fns[fn["set_time"]]), _address(fns[fn["set_states"]]),
                                _address(fns[fn["get_derivatives"]]), _address(fns[fn["get_event_indicators"]]),
                                _address(self._get_data), fmu.nx, fmu.nz, self.n, 0, 0, 0.0)
            self._rhs = sd.CVRhsFn(_address(lib.pysim_me_rhs))
            self._roots = sd.CVRootFn(_address(lib.pysim_me_roots))
        else:  # the same through Python callbacks (the native core not built, or PYSIM_NATIVE=0)
            self._rhs = sd.CVRhsFn(self._rhs_fn)
            self._roots = sd.CVRootFn(self._root_fn)
        self._err = sd.SUNErrHandlerFn(self._error_fn)
        self._ok(sd.CVodeInit(self.mem, self._rhs, fmu._time, self.y), "CVodeInit")
        if self.unit is not None:
            self._ok(sd.CVodeSetUserData(self.mem, ctypes.addressof(self.unit)), "CVodeSetUserData")
        self.update_tolerances()
        if fmu.nz:
            self._ok(sd.CVodeRootInit(self.mem, fmu.nz, self._roots), "CVodeRootInit")
        self.A = sd.SUNDenseMatrix(self.n, self.n, self.ctx)
        self.LS = sd.SUNLinSol_Dense(self.y, self.A, self.ctx)
        self._ok(sd.CVodeSetLinearSolver(self.mem, self.LS, self.A), "CVodeSetLinearSolver")
        self._ok(sd.CVodeSetMaxNumSteps(self.mem, MAX_NUM_STEPS), "CVodeSetMaxNumSteps")
        self._ok(sd.CVodeSetNoInactiveRootWarn(self.mem), "CVodeSetNoInactiveRootWarn")
        self._ok(sd.SUNContext_PushErrHandler(self.ctx, self._err, None), "SUNContext_PushErrHandler")
        self.mode = CV_ONE_STEP if fmu.needs_completed_step else CV_NORMAL
        self.tret = _dbl(0.0)
        self._tret_ref = ctypes.byref(self.tret)
        self.root_info = np.zeros(max(1, fmu.nz), dtype=np.int32)
        self._root_info_ptr = self.root_info.ctypes.data_as(ctypes.POINTER(ctypes.c_int))

    def _ok(self, flag: int, what: str) -> None:
        if flag != CV_SUCCESS:
            raise ComponentError(self.fmu.name, self.fmu._time, what, FMI2_ERROR, self.fmu.log,
                                 f"SUNDIALS returned {flag}")

    def update_tolerances(self) -> None:
        """atol_i = rtol * nominal_i (fmpy's choice): a state of scale 1e3 is not held to 1e-8 absolute."""
        fmu = self.fmu
        if fmu.nx:
            fmu._check(fmu._get_nominals(fmu._c, self.atol_np.ctypes.data, fmu.nx), fmu.FN["get_nominals"], fmu._time)
            self.atol_np[:] = np.abs(self.atol_np) * fmu.rtol
        else:
            self.atol_np[:] = 1.0
        self._ok(self.sd.CVodeSVtolerances(self.mem, fmu.rtol, self.abstol), "CVodeSVtolerances")

    def restart(self, t: float, x: np.ndarray) -> None:
        if self.fmu.nx:
            self.y_np[:] = x
        self._ok(self.sd.CVodeReInit(self.mem, t, self.y), "CVodeReInit")

    def advance(self, t_stop: float) -> tuple[int, float, np.ndarray | None]:
        """One CVode call towards ``t_stop`` (never past it): (flag, time reached, roots or None);
        the solver's states are copied to the FMU's ``_x``."""
        sd, fmu = self.sd, self.fmu
        self._ok(sd.CVodeSetStopTime(self.mem, t_stop), "CVodeSetStopTime")
        self.failure = None
        unit = self.unit
        if unit is not None:
            unit.fail_function = 0
        flag = sd.CVode(self.mem, t_stop, self.y, self._tret_ref, self.mode)
        if unit is not None and unit.fail_function:
            self.failure = (fmu.FN[_ME_ROLES[unit.fail_function]], unit.fail_status, unit.fail_time)
            if unit.fail_status > FMI2_DISCARD:
                fmu._failed_status = max(fmu._failed_status, unit.fail_status)
        if flag < 0:
            if self.failure is not None:
                function, status, t = self.failure
                raise ComponentError(fmu.name, t, function, status, fmu.log, f"during CVode's integration (CVode flag {flag})")
            raise ComponentError(fmu.name, self.tret.value, "CVode", FMI2_ERROR, fmu.log,
                                 f"flag {flag}: {self.error_text or 'no message'} (rtol {fmu.rtol:g}; a stiffer or "
                                 "discontinuous model may need a larger rtol)")
        if fmu.nx:
            fmu._x[:] = self.y_np
        roots = None
        if flag == CV_ROOT_RETURN:
            self._ok(sd.CVodeGetRootInfo(self.mem, self._root_info_ptr), "CVodeGetRootInfo")
            roots = self.root_info[:fmu.nz].copy()
        return flag, self.tret.value, roots

    # ---- called from C by CVode: must never raise
    def _rhs_fn(self, t: float, y: int, ydot: int, _: Any) -> int:
        fmu, c = self.fmu, self._c
        try:
            status = fmu._set_time(c, t)
            if status <= FMI2_WARNING and fmu.nx:
                status = fmu._set_x(c, self._get_data(y), fmu.nx)
                if status <= FMI2_WARNING:
                    status = fmu._get_dx(c, self._get_data(ydot), fmu.nx)
                    if status > FMI2_WARNING:
                        return self._failed(fmu.FN["get_derivatives"], status, t)
                    return 0
                return self._failed(fmu.FN["set_states"], status, t)
            if status > FMI2_WARNING:
                return self._failed(fmu.FN["set_time"], status, t)
            ctypes.memset(self._get_data(ydot), 0, 8 * self.n)
            return 0
        except Exception as exc:  # pragma: no cover - defensive
            self.error_text = f"{type(exc).__name__}: {exc}"
            return -1

    def _root_fn(self, t: float, y: int, gout: Any, _: Any) -> int:
        fmu, c = self.fmu, self._c
        try:
            status = fmu._set_time(c, t)
            if status <= FMI2_WARNING and fmu.nx:
                status = fmu._set_x(c, self._get_data(y), fmu.nx)
            if status > FMI2_WARNING:
                return self._failed(fmu.FN["set_states"], status, t)
            status = fmu._get_z(c, ctypes.cast(gout, _vp), fmu.nz)
            if status > FMI2_WARNING:
                return self._failed(fmu.FN["get_event_indicators"], status, t)
            return 0
        except Exception as exc:  # pragma: no cover - defensive
            self.error_text = f"{type(exc).__name__}: {exc}"
            return -1

    def _failed(self, function: str, status: int, t: float) -> int:
        self.failure = (function, status, t)
        if status == FMI2_DISCARD:
            return 1  # recoverable: CVode retries with a smaller step
        self.fmu._failed_status = max(self.fmu._failed_status, status)
        return -1

    def _error_fn(self, line: int, func: bytes, file: bytes, msg: bytes, code: int, user: Any, ctx: Any) -> None:
        try:
            self.error_text = f"{func.decode('utf-8', 'replace')}: {msg.decode('utf-8', 'replace')}"
        except Exception:  # pragma: no cover - defensive
            pass

    def free(self) -> None:
        sd = self.sd
        if self.mem:
            sd.CVodeFree(ctypes.byref(ctypes.c_void_p(self.mem)))
            self.mem = None
            sd.SUNLinSolFree(self.LS)
            sd.SUNMatDestroy(self.A)
            sd.N_VDestroy_Serial(self.y)
            sd.N_VDestroy_Serial(self.abstol)
            sd.SUNContext_Free(ctypes.byref(self.ctx))

