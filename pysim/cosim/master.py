"""Fixed-step co-simulation master.  It talks to components only through
:mod:`pysim.cosim.component`.

Semantics (the shared contract):

* Time is ``t_k = k * h`` with an integer tick ``k``; stepped components are advanced with
  ``do_step(t_{k-1}, t_k - t_{k-1})`` so their internal clock lands exactly on the tick grid
  (no accumulated ``t += h`` drift; 15000 steps of 2 ms end at exactly 30.0).  This is also
  what ``fmpy.simulate_fmu`` does, so a lone FMU gives bit-identical results in both.
* Each tick k: (1) read every stepped component's outputs (values at t_k); (2) evaluate the
  blocks (direct-feedthrough components) in the declared order at t_k; a block's inputs come
  from stepped outputs at t_k, from blocks earlier in the order, from constants, or - for a
  ``delay = 1`` connection - from the source's value at t_{k-1}; (3) write every stepped
  component's inputs from these t_k values, then step them all over [t_k, t_{k+1}].  Coupling
  between stepped components is therefore Jacobi: each sees the others' outputs at t_k,
  whatever the order.
* Initialization: all stepped components enter initialization with their parameters and start
  values set; outputs are propagated between them (one pass per component, so e.g. a washout
  filter initialises its state from the plant's initial angle instead of 0); the blocks are
  reset and evaluated at t_0 on these values; their outputs are written to the stepped inputs
  and propagated again; then initialization ends.  The blocks' evaluation at t_0 *is* tick 0's
  step (2): they are not evaluated twice at t_0.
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

Two loops, one schedule: :meth:`Master._loop` below is the reference; when the native core is
built, :class:`pysim.cosim.native.NativeLoop` makes the same calls in the same order with the
FMUs' per-tick work in C (one foreign call per tick, the whole loop in C without Python blocks),
and both give the same trace bit for bit (tests/test_native.py).  ``PYSIM_NATIVE=0`` or
``Master(system, native=False)`` selects the reference.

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

from pysim.cosim import native as native_core
from pysim.cosim.block_component import BlockComponent
from pysim.cosim.checkpoints import Checkpoints, Flush
from pysim.cosim.component import order_by_type
from pysim.cosim.errors import BlockError, ComponentError, RunInterrupted
from pysim.cosim.spec import Endpoint, SystemDescription
from pysim.cosim.trace_buffer import TraceBuffer

PARAMETER_CAUSALITIES = ("parameter", "calculatedParameter")


@dataclass
class RunTrace:
    """What the loop produced; ``data`` holds rows 0..rows-1 (time first)."""

    status: str  # "completed" | "failed" | "interrupted"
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
    """Runs a validated :class:`SystemDescription` (see module docstring)."""

    def __init__(self, system: SystemDescription, native: bool | None = None) -> None:
        """``native``: run the loop's FMU work in the C core (:mod:`pysim.cosim.native`); None
        means yes when it is built unless ``PYSIM_NATIVE=0``.  Both loops give the same trace."""
        self.system = system
        self.native = native_core.wanted(native)
        self.components: dict[str, Any] = {}  # stepped ones (FMUs, Python components), file order
        self.blocks: dict[str, BlockComponent] = {}  # in evaluation order
        self.model_parameters: dict[str, dict[str, float]] = {}
        self._rows_done = 0
        self._ticks_done = 0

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

    def _layout(self) -> None:
        """Assign every signal a slot in ``s`` and bind every component to its slots."""
        sysd = self.system
        driven: dict[tuple[str, str], tuple[Endpoint, int]] = {
            (c.dst.component, c.dst.var): (c.src, c.delay) for c in sysd.connections}
        reads: dict[str, list[str]] = {name: [] for name in sysd.stepped}

        def want_read(comp: str, var: str) -> None:
            if var not in reads[comp]:
                reads[comp].append(var)

        for c in sysd.connections:
            if c.src.component in reads:
                want_read(c.src.component, c.src.var)
        for ep in sysd.recording:
            if ep.component in reads and (ep.component, ep.var) not in driven:
                want_read(ep.component, ep.var)

        slot: dict[tuple[str, str], int] = {}
        n = 0
        out_start: dict[str, int] = {}
        for name, names in reads.items():
            names[:] = order_by_type(sysd.components[name].variables, names)
            out_start[name] = n
            for var in names:
                slot[(name, var)] = n
                n += 1
        for name in sysd.order:
            out_start[name] = n
            for port in sysd.blocks[name].outputs:
                slot[(name, port)] = n
                n += 1
        delayed: dict[tuple[str, str], int] = {}
        delay_src: list[int] = []
        for c in sysd.connections:
            key = (c.src.component, c.src.var)
            if c.delay and key not in delayed:
                delayed[key] = n
                delay_src.append(slot[key])
                n += 1
        self._delay_start = n - len(delay_src)
        constants: dict[tuple[str, str], int] = {}
        const_values: list[float] = []
        for name in sysd.order:
            for port, value in sysd.blocks[name].constants.items():
                constants[(name, port)] = n
                const_values.append(value)
                n += 1

        self.s = np.zeros(n)
        if const_values:
            self.s[n - len(const_values):] = const_values
        self._delay_src = np.array(delay_src, dtype=np.intp)
        self._delay_tmp = np.zeros(len(delay_src))

        def source_slot(comp: str, var: str) -> int:
            if (comp, var) in constants:
                return constants[(comp, var)]
            src, delay = driven[(comp, var)]
            key = (src.component, src.var)
            return delayed[key] if delay else slot[key]

        for name, comp in self.components.items():
            inputs = [v for (c, v) in driven if c == name]
            comp.bind(self.s, reads[name], out_start[name], inputs, [source_slot(name, v) for v in inputs])
        for name, block in self.blocks.items():
            spec = sysd.blocks[name]
            block.bind(self.s, spec.outputs, out_start[name], spec.inputs, [source_slot(name, p) for p in spec.inputs])

        rec: list[int] = []
        for ep in sysd.recording:
            key = (ep.component, ep.var)
            rec.append(slot[key] if key in slot else source_slot(*key))
        self._rec_idx = np.array(rec, dtype=np.intp)
        self.columns = ["time"] + [ep.label for ep in sysd.recording]

    def _update_delays(self) -> None:
        if len(self._delay_src):
            self.s.take(self._delay_src, None, self._delay_tmp, "clip")
            self.s[self._delay_start:self._delay_start + len(self._delay_tmp)] = self._delay_tmp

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
        for block in self.blocks.values():
            block.write_inputs(t0)
            block.read_outputs(t0)  # the first evaluation resets the block at t0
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

    # ------------------------------------------------------------ run
    def run(self, flush: Flush | None = None, progress: Callable[[int, int], None] | None = None,
            progress_every: int = 500, flush_seconds: float = 1.0) -> RunTrace:
        """Simulate.  ``flush(buffer, rows, columns)`` is called every ~``flush_seconds`` of simulated
        time and at the end (also after a failure), so a caller can keep the trace on disk:
        ``buffer[a:b]`` are rows a..b-1 (:class:`TraceBuffer`)."""
        sysd = self.system
        h, n_ticks = sysd.step, sysd.n_ticks
        wall_start = wallclock.perf_counter()
        status, error, exc_kept, failed = "completed", None, None, None
        buffer: TraceBuffer | None = None
        interrupted: BaseException | None = None
        self.columns = ["time"] + [ep.label for ep in sysd.recording]
        try:
            self._instantiate()
            self._layout()
            buffer = TraceBuffer(self.columns, n_ticks + 1, h)
            self._initialize()
            self.s.take(self._rec_idx, None, buffer.current[0, 1:], "clip")
            self._rows_done = 1
            self._loop(buffer, flush, progress, progress_every, max(1, round(flush_seconds / h)))
        except (ComponentError, BlockError) as exc:
            status, error, exc_kept, failed = "failed", str(exc), exc, _failure_info(exc)
        except (KeyboardInterrupt, RunInterrupted) as exc:
            name = exc.signal_name if isinstance(exc, RunInterrupted) else "SIGINT"
            status, error, interrupted = "interrupted", f"interrupted by {name} (Ctrl-C or a stop request)", exc
        except Exception as exc:  # set-up problems (e.g. a block changing its ports)
            status, error, exc_kept = "failed", f"{type(exc).__name__}: {exc}", exc
        finally:
            self._close()
        rows = self._rows_done if buffer is not None else 0
        wall = wallclock.perf_counter() - wall_start
        if flush is not None and rows:
            flush(buffer, rows, self.columns)
        data = buffer.rows(0, rows) if buffer is not None else np.zeros((0, len(self.columns)))
        trace = RunTrace(status, self._ticks_done, rows, self.columns, data, wall, self.model_parameters,
                         self._events(), error, exc_kept, failed)
        if interrupted is not None:
            trace.exception = interrupted
        return trace

    def _close(self) -> None:
        for comp in list(self.components.values()) + list(self.blocks.values()):
            try:
                comp.close()
            except Exception:  # pragma: no cover - freeing must not hide the real error
                pass

    def _loop(self, buffer: TraceBuffer, flush: Flush | None, progress: Callable[[int, int], None] | None,
              progress_every: int, flush_every: int) -> None:
        """The hot loop; locals are bound up front because attribute lookups dominate at this scale."""
        points = Checkpoints(self.system.n_ticks, buffer, flush, flush_every, progress, progress_every)
        if self.native:
            native_core.NativeLoop(self, buffer).run(points)
            return
        sysd = self.system
        h, n_ticks = sysd.step, sysd.n_ticks
        take = self.s.take  # bound method with mode "clip": ~5x cheaper than np.take(..., out=) (measured)
        comps = list(self.components.values())
        steppers = [c.do_step for c in comps]
        readers = [c.read_outputs for c in comps]
        writers = [c.write_inputs for c in comps]
        blocks = [(b.write_inputs, b.read_outputs) for b in self.blocks.values()]
        rec_idx = self._rec_idx
        rec, row0 = buffer.current[:, 1:], buffer.row0
        has_delays = len(self._delay_src) > 0
        update_delays = self._update_delays
        self._ticks_done = 0
        next_point = points.next
        t_prev = 0.0
        for k in range(1, n_ticks + 1):
            t = k * h
            dt = t - t_prev
            for do_step in steppers:
                do_step(t_prev, dt)
            self._ticks_done = k
            if has_delays:
                update_delays()
            for read in readers:
                read(t)
            for gather, evaluate in blocks:
                gather(t)
                evaluate(t)
            take(rec_idx, None, rec[k - row0], "clip")
            self._rows_done = k + 1
            if k < n_ticks:
                for write in writers:
                    write(t)
            if k >= next_point:
                next_point = points.reach(k)
                rec, row0 = buffer.current[:, 1:], buffer.row0
            t_prev = t
        points.finish()

    # ------------------------------------------------------------ outputs
    def _events(self) -> list[dict]:
        events: list[dict] = []
        for name, comp in list(self.blocks.items()) + list(self.components.items()):
            fn = getattr(comp, "events", None)
            if callable(fn):
                try:
                    for e in fn() or []:
                        events.append({"block": name, **e})
                except Exception:  # a broken event log must not lose the run
                    events.append({"block": name, "error": traceback.format_exc(limit=1)})
        events.sort(key=lambda e: e.get("t", float("inf")))
        return events
