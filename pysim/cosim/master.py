"""Fixed-step co-simulation master.  It talks to components only through
:mod:`pysim.cosim.component`.

Semantics (the shared contract):

* Time is ``t_k = k * h`` with an integer tick ``k``; stepped components are advanced with
  ``do_step(t_{k-1}, t_k - t_{k-1})`` so their internal clock lands exactly on the tick grid
  (no accumulated ``t += h`` drift; 15000 steps of 2 ms end at exactly 30.0).  This is also
  what ``fmpy.simulate_fmu`` does, so a lone FMU gives bit-identical results in both.
* Each tick k (the plan: :mod:`pysim.cosim.feedthrough`): (1) step every stepped component
  over [t_{k-1}, t_k] (Jacobi: each with the inputs set at t_{k-1}); (2) read their outputs
  (values at t_k); (3) in topological order, evaluate each block and, for each stepped
  component with an output that depends directly on an input (FMU ModelStructure), set its
  inputs and read its outputs again, so that every output is y(x_k, u_k); a block's inputs come
  from stepped outputs at t_k, from earlier nodes of the order, from constants, or - for a
  ``delay = 1`` connection - from the source's value at t_{k-1}; (4) record row k; (5) set the
  stepped components' inputs for the next step.  A cycle of such dependencies is an algebraic
  loop, refused at load; ``delay = 1`` cuts it.
* Initialization: all stepped components enter initialization with their parameters and start
  values set; outputs are propagated between them (one pass per component, so e.g. a washout
  filter initialises its state from the plant's initial angle instead of 0); tick 0's step (3)
  runs on these values (the blocks reset and evaluated at t_0); the outputs are written to the
  stepped inputs and propagated again; then initialization ends.  The blocks' evaluation at t_0
  *is* tick 0's: they are not evaluated twice at t_0.
* A delayed input reads, at tick 0, the source's initial value for a stepped output and 0.0
  for a block output (no block has run before t_0).
* Recording row k holds every recorded signal at t_k (rows 0..N for N steps).  A recorded
  input of a stepped component shows the value the master set for [t_k, t_{k+1}].  The rows
  live in the chunks of a :class:`~pysim.cosim.trace_buffer.TraceBuffer`, allocated as the run
  reaches them.

Why the data layout: all signals live in one float64 vector ``s``.  Stepped components write
their outputs straight into slices of ``s``; block outputs are slices of ``s``; inputs are
gathered with ``s.take(index, None, buffer, "clip")``; recording is one more gather into the
current preallocated trace chunk.  So the per-tick cost is a fixed number of calls and numpy gathers,
with no per-tick allocation.

Two schedules, one order of work (:mod:`pysim.cosim.schedule`): the Python schedule is the
reference; when the native core is built and every stepped component declares ``native = True``,
:class:`pysim.cosim.native.NativeSchedule` makes the same calls in the same order with the per-tick
work in C (one foreign call per stretch of ticks), and both give the same trace bit for bit
(tests/test_native.py, tests/test_schedules.py).  ``PYSIM_NATIVE=0`` or ``Master(system,
native=False)`` selects the reference.  Both read the run's :class:`~pysim.cosim.layout.Layout`;
the master alone decides which ticks run (``advance``), which is what the stepwise API
(:mod:`pysim.simulation`) drives.

Failures do not raise out of :meth:`Master.run`: they give ``status="failed"`` with the error
(component, time, log) and the rows so far; an interrupt (Ctrl-C, SIGTERM, SIGHUP) gives
``status="interrupted"`` and is re-raised after the caller's ``on_end`` has written the files.
"""

from __future__ import annotations

import time as wallclock
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pysim.cosim import feedthrough
from pysim.cosim import native as native_core
from pysim.cosim.block_component import BlockComponent
from pysim.cosim.checkpoints import Checkpoints, Flush
from pysim.cosim.component import optional
from pysim.cosim.errors import BlockError, ComponentError, RunInterrupted
from pysim.cosim.layout import Layout, plan
from pysim.cosim.schedule import PythonSchedule
from pysim.cosim.spec import SystemDescription
from pysim.cosim.trace_buffer import TraceBuffer

PARAMETER_CAUSALITIES = ("parameter", "calculatedParameter")


@dataclass
class RunTrace:
    """What the loop produced; ``data`` holds rows 0..rows-1 (time first)."""

    status: str  # "completed" | "failed" | "interrupted" | "stopped" (a stepwise run closed early)
    ticks: int  # steps completed
    rows: int
    columns: list[str]
    data: np.ndarray
    wall_time: float
    model_parameters: dict[str, dict[str, float]]
    events: list[dict] = field(default_factory=list)
    error: str | None = None
    exception: BaseException | None = None
    failed_component: dict[str, Any] | None = None


ENGINE_DIR = str(Path(__file__).resolve().parent)


def _block_traceback(exc: BaseException) -> list[str]:
    """The last two frames of the block's own code and the exception: the engine's frames (the
    Python loop's adapter, or the native loop's call) say nothing about the user's bug, and
    differ between the loops."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if not f.filename.startswith(ENGINE_DIR)]
    return traceback.format_list(frames[-2:]) + traceback.format_exception_only(exc)


def _failure_info(exc: BaseException) -> dict[str, Any] | None:
    if isinstance(exc, ComponentError):
        return {"component": exc.component, "time": exc.time, "function": exc.function, "status": exc.status,
                "log": exc.log}
    if isinstance(exc, BlockError):
        return {"component": exc.component, "time": exc.time,
                "traceback": _block_traceback(exc.__cause__) if exc.__cause__ else [exc.cause_text]}
    return None


class Master:
    """Runs a validated :class:`SystemDescription` (see module docstring), whole (:meth:`run`) or
    in pieces: :meth:`start`, :meth:`advance` as often as wanted, :meth:`finish`.

    The master owns the run's time: ``ticks`` (steps completed, ``t = ticks * h``) and ``rows``
    (trace rows recorded) change only here, from what its schedule reports."""

    def __init__(self, system: SystemDescription, native: bool | None = None) -> None:
        """``native``: run the loop's FMU work in the C core (:mod:`pysim.cosim.native`); None
        means yes when it is built unless ``PYSIM_NATIVE=0``.  Both loops give the same trace."""
        self.system = system
        self.native = native_core.wanted(native)
        self.components: dict[str, Any] = {}  # stepped ones (FMUs, Python components), file order
        self.blocks: dict[str, BlockComponent] = {}  # in evaluation order
        self.model_parameters: dict[str, dict[str, float]] = {}
        self.columns = ["time"] + [ep.label for ep in system.recording]
        self.layout: Layout | None = None
        self.plan: feedthrough.TickPlan | None = None
        self.buffer: TraceBuffer | None = None
        self.schedule: Any = None
        self.ticks = 0
        self.rows = 0
        self.status = "running"  # until finish(): "completed" | "failed" | "interrupted"
        self.error: str | None = None
        self.exception: BaseException | None = None
        self.failed_component: dict[str, Any] | None = None
        self.events: list[dict] = []  # the master's own (e.g. the stepwise API's sets), beside the components'
        self._points: Checkpoints | None = None
        self._flush: Flush | None = None
        self._wall = 0.0
        self._closed = False

    @property
    def time(self) -> float:
        return self.ticks * self.system.step

    @property
    def running(self) -> bool:
        return self.status == "running"

    # ------------------------------------------------------------ set-up
    def _instantiate(self) -> None:
        sysd = self.system
        for name, spec in sysd.stepped.items():
            comp = spec.create()
            self.components[name] = comp  # registered first so close() frees a half-built system
            comp.instantiate()
            comp.setup(0.0, sysd.stop_time, spec.initial_values)
        for name, spec in sysd.stepped.items():
            # Read in initialization mode: parameters are final, calculated ones are available.
            names = [v.name for v in spec.variables.values()
                     if v.causality in PARAMETER_CAUSALITIES and v.type == "Real"]
            values = self.components[name].get(names) if names else []
            self.model_parameters[name] = {spec.role_of(n): float(x) for n, x in zip(names, values, strict=True)}
        for name in sysd.order:
            spec = sysd.blocks[name]
            model = None
            if spec.model_parameters:
                plant = sysd.components[spec.model_from]
                values = self.components[spec.model_from].get([plant.resolve(r) for r in spec.model_parameters])
                model = {r: float(v) for r, v in zip(spec.model_parameters, values, strict=True)}
            block = BlockComponent(name, lambda spec=spec, model=model: spec.create(model), spec.inputs,
                                   spec.outputs, {})
            self.blocks[name] = block
            block.instantiate()
            block.setup(0.0, sysd.stop_time, {})

    def _bind(self) -> None:
        """Lay out the signals and bind every component to its slots."""
        layout = self.layout = plan(self.system)
        self.plan = feedthrough.plan(self.system)
        for name, comp in list(self.components.items()) + list(self.blocks.items()):
            comp.bind(layout.s, layout.reads[name], layout.out_start[name], layout.inputs[name], layout.in_slots[name])

    def _update_delays(self) -> None:
        layout = self.layout
        if len(layout.delay_src):
            layout.s[layout.delay_start:layout.delay_start + len(layout.delay_src)] = layout.s[layout.delay_src]

    def _initialize(self) -> None:
        """See module docstring: propagation, blocks at t_0, propagation, end of initialization."""
        t0 = 0.0
        comps = list(self.components.values())
        passes = max(1, len(comps))
        for c in comps:
            c.read_outputs(t0)
        self._update_delays()
        for _ in range(passes):
            for c in comps:
                c.write_inputs(t0)
            for c in comps:
                c.read_outputs(t0)
        for kind, name in self.plan.late:  # a tick's topological part, at t0
            comp = self.blocks[name] if kind == "block" else self.components[name]
            comp.write_inputs(t0)
            comp.read_outputs(t0)  # a block's first evaluation resets it at t0
        for _ in range(passes):
            for c in comps:
                c.write_inputs(t0)
            for c in comps:
                c.read_outputs(t0)
        for c in comps:
            c.exit_initialization()
        for c in comps:
            c.read_outputs(t0)
        for c in comps:
            c.write_inputs(t0)

    def _new_schedule(self) -> Any:
        sysd = self.system
        native = self.native and all(optional(c, "native") for c in self.components.values())
        kind = native_core.NativeSchedule if native else PythonSchedule
        return kind(self.layout, self.plan, self.components, self.blocks, sysd.step, sysd.n_ticks)

    # ------------------------------------------------------------ run
    def run(self, flush: Flush | None = None, progress: Callable[[int, int], None] | None = None,
            progress_every: int = 500, flush_seconds: float = 1.0) -> RunTrace:
        """Simulate.  ``flush(buffer, rows, columns)`` is called every ~``flush_seconds`` of simulated
        time and at the end (also after a failure), so a caller can keep the trace on disk:
        ``buffer[a:b]`` are rows a..b-1 (:class:`TraceBuffer`)."""
        self.start(flush, progress, progress_every, flush_seconds)
        self.advance(self.system.n_ticks)
        return self.finish()

    def start(self, flush: Flush | None = None, progress: Callable[[int, int], None] | None = None,
              progress_every: int = 500, flush_seconds: float = 1.0) -> None:
        """Instantiate, lay out, initialize and record row 0 (t_0).  A failure here is the run's:
        ``status`` says so and :meth:`advance` does nothing."""
        sysd = self.system
        h = sysd.step
        wall_start = wallclock.perf_counter()
        self._flush = flush
        try:
            self._instantiate()
            self._bind()
            self.buffer = TraceBuffer(self.columns, sysd.n_ticks + 1, h)
            self._initialize()
            self.layout.s.take(self.layout.rec_idx, None, self.buffer.current[0, 1:], "clip")
            self.rows = 1
            self._points = Checkpoints(sysd.n_ticks, self.buffer, flush, max(1, round(flush_seconds / h)),
                                       progress, progress_every)
            self.schedule = self._new_schedule()
        except BaseException as exc:
            self._stopped(exc)
        finally:
            self._wall += wallclock.perf_counter() - wall_start

    def advance(self, k_end: int) -> None:
        """Run ticks up to ``k_end`` (at most ``n_ticks``), stopping at each flush, progress and
        trace-chunk point.  A failure or an interrupt ends the run (``status``), and the
        components are freed; the master then only reports."""
        if not self.running:
            return
        k_end = min(k_end, self.system.n_ticks)
        points, schedule, buffer = self._points, self.schedule, self.buffer
        wall_start = wallclock.perf_counter()
        try:
            k = self.ticks + 1
            while k <= k_end:
                stop = min(k_end, points.next)
                schedule.advance(k, stop, buffer)
                self.ticks, self.rows = schedule.ticks, schedule.rows
                if stop >= points.next:
                    points.reach(stop)
                k = stop + 1
            if self.ticks >= self.system.n_ticks:
                points.finish()
        except BaseException as exc:
            self.ticks, self.rows = schedule.ticks, schedule.rows
            self._stopped(exc)
        finally:
            self._wall += wallclock.perf_counter() - wall_start

    def _stopped(self, exc: BaseException) -> None:
        """The run ends with ``exc``: a failure, an interrupt, or (re-raised) anything else."""
        if isinstance(exc, (ComponentError, BlockError)):
            self.status, self.error, self.exception, self.failed_component = "failed", str(exc), exc, _failure_info(exc)
        elif isinstance(exc, (KeyboardInterrupt, RunInterrupted)):
            name = exc.signal_name if isinstance(exc, RunInterrupted) else "SIGINT"
            self.status, self.error, self.exception = "interrupted", f"interrupted by {name} (Ctrl-C or a stop request)", exc
        elif isinstance(exc, Exception):  # set-up problems (e.g. a block changing its ports)
            self.status, self.error, self.exception = "failed", f"{type(exc).__name__}: {exc}", exc
        else:  # pragma: no cover - SystemExit and the like are not the run's to keep
            self.close()
            raise exc
        self.close()

    def finish(self) -> RunTrace:
        """End the run where it is (completed if every tick ran), free the components, flush the
        trace a last time and report."""
        if self.running:
            self.status = "completed" if self.ticks >= self.system.n_ticks else "stopped"
            if self.status == "stopped":
                self.error = (f"stopped by the caller at t={self.time:.6g} s, before the stop time "
                              f"{self.system.stop_time:.6g} s")
        self.close()
        rows = self.rows if self.buffer is not None else 0
        if self._flush is not None and rows:
            self._flush(self.buffer, rows, self.columns)
        data = self.buffer.rows(0, rows) if self.buffer is not None else np.zeros((0, len(self.columns)))
        return RunTrace(self.status, self.ticks, rows, self.columns, data, self._wall, self.model_parameters,
                        self._events(), self.error, self.exception, self.failed_component)

    def close(self) -> None:
        """Free every component (once; safe after a failure)."""
        if self._closed:
            return
        self._closed = True
        for comp in list(self.components.values()) + list(self.blocks.values()):
            try:
                comp.close()
            except Exception:  # pragma: no cover - freeing must not hide the real error
                pass

    # ------------------------------------------------------------ outputs
    def _events(self) -> list[dict]:
        events: list[dict] = list(self.events)
        for name, comp in list(self.blocks.items()) + list(self.components.items()):
            try:
                for e in optional(comp, "events")() or []:
                    events.append({"block": name, **e})
            except Exception:  # a broken event log must not lose the run
                events.append({"block": name, "error": traceback.format_exc(limit=1)})
        events.sort(key=lambda e: e.get("t", float("inf")))
        return events
