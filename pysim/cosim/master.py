"""Fixed-step co-simulation master.

Semantics (the shared contract):

* Time is ``t_k = k * h`` with an integer tick ``k``; the FMUs are stepped with
  ``doStep(t_{k-1}, t_k - t_{k-1})`` so their internal clock lands exactly on
  the tick grid (no accumulated ``t += h`` drift; 15000 steps of 2 ms end at
  exactly 30.0).  This is also what ``fmpy.simulate_fmu`` does, so a lone FMU
  gives bit-identical results in both.
* Each tick k: (1) read every FMU's outputs (values at t_k); (2) evaluate the
  Python blocks in the declared order at t_k; a block's inputs come from FMU
  outputs at t_k, from blocks earlier in the order, from constants, or - for a
  ``delay = 1`` connection - from the source's value at t_{k-1}; (3) set every
  FMU's inputs from these t_k values, then ``doStep`` all FMUs over
  [t_k, t_{k+1}].  FMU-to-FMU coupling is therefore Jacobi: every FMU sees
  the others' outputs at t_k, whatever the FMU order.
* Initialization: all FMUs enter initialization mode with their parameters
  and start values set; outputs are propagated FMU-to-FMU (one pass per FMU,
  so e.g. a washout filter initialises its state from the plant's initial
  angle instead of 0); the blocks are reset and evaluated at t_0 on these
  values; their outputs are set on the FMU inputs and propagated again; then
  the FMUs exit initialization mode.  The blocks' evaluation at t_0 *is* tick
  0's step (2): they are not evaluated twice at t_0.
* A delayed input reads, at tick 0, the source's initial value for an FMU
  output and 0.0 for a block output (no block has run before t_0).
* Recording row k holds every recorded signal at t_k (rows 0..N for N steps).
  A recorded FMU input shows the value the master set for [t_k, t_{k+1}].

Why the data layout: all signals live in one float64 vector ``s``.  FMU
outputs are written straight into slices of ``s`` by ``fmi2GetReal``; block
outputs ``y`` are slices of ``s``; block and FMU inputs are gathered with
``s.take(index, None, buffer, "clip")``; recording is one more gather into the
preallocated trace array.  So the per-tick cost is a fixed number of foreign
calls and numpy gathers, with no per-tick buffer allocation.

Robustness: the trace is appended to ``trace.csv`` every ~1 s of simulated
time, so when an FMU fails mid-run or the user presses Ctrl-C, the rows so far
are on disk, and ``run.json`` records status "failed"/"interrupted" with the
error (component, time, FMU log).
"""

from __future__ import annotations

import json
import platform
import sys
import time as wallclock
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pysim.cosim.fmu_component import ComponentError, FMUComponent
from pysim.cosim.spec import Endpoint, SystemDescription

TRACE_FILE = "trace.csv"
RUN_FILE = "run.json"
SYSTEM_FILE = "system.toml"
PARAMETER_CAUSALITIES = ("parameter", "calculatedParameter")


class BlockError(RuntimeError):
    """A Python block raised; names the block and the time."""

    def __init__(self, component: str, time: float, exc: BaseException) -> None:
        self.component = component
        self.time = time
        super().__init__(f"block '{component}' raised at t={time:.6g} s: {type(exc).__name__}: {exc}")


@dataclass
class RunResult:
    """What a run produced; ``data`` holds rows 0..rows-1 (time first)."""

    status: str  # "completed" | "failed" | "interrupted"
    ticks: int  # doSteps completed
    rows: int
    columns: list[str]
    data: np.ndarray
    wall_time: float
    model_parameters: dict[str, dict[str, float]]
    events: list[dict] = field(default_factory=list)
    error: str | None = None
    exception: BaseException | None = None
    out_dir: Path | None = None

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]

    def signal(self, label: str) -> np.ndarray:
        """Column of a recorded signal, e.g. ``result.signal("plant.q_u")``."""
        try:
            return self.data[:, self.columns.index(label)]
        except ValueError:
            raise KeyError(f"'{label}' was not recorded; recorded: {', '.join(self.columns[1:])}") from None

    def raise_for_status(self) -> None:
        if self.exception is not None:
            raise self.exception


def package_versions() -> dict[str, str]:
    """Versions that matter to reproduce a run."""
    versions = {"python": sys.version.split()[0]}
    for name in ("fmpy", "numpy", "scipy"):
        try:
            versions[name] = __import__(name).__version__
        except Exception:  # pragma: no cover
            versions[name] = "not installed"
    return versions


class _TraceWriter:
    """Appends rows to trace.csv; every flush is complete lines, so the file is always readable."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = path
        self.written = 0
        with path.open("w") as f:
            f.write(",".join(columns) + "\n")

    def flush(self, data: np.ndarray, upto: int) -> None:
        if upto <= self.written:
            return
        # repr is the shortest string that round-trips, so the CSV is exact.
        chunk = data[self.written:upto].tolist()
        text = "".join(",".join(map(repr, row)) + "\n" for row in chunk)
        with self.path.open("a") as f:
            f.write(text)
        self.written = upto


class Master:
    """Runs a validated :class:`SystemDescription` (see module docstring)."""

    def __init__(self, system: SystemDescription) -> None:
        self.system = system
        self.fmus: dict[str, FMUComponent] = {}
        self.blocks: dict[str, Any] = {}
        self.model_parameters: dict[str, dict[str, float]] = {}

    # ------------------------------------------------------------ set-up
    def _instantiate(self) -> None:
        sysd = self.system
        for name, spec in sysd.fmus.items():
            comp = FMUComponent(name, spec.path, spec.md)
            self.fmus[name] = comp  # registered first so close() frees a half-built system
            comp.instantiate()
            comp.enter_initialization(0.0, sysd.stop_time, spec.initial_values)
        for name, spec in sysd.fmus.items():
            # Read in initialization mode: parameters are final, calculated ones are available.
            inverse = {v: k for k, v in spec.roles.items()}
            names = [v.name for v in spec.md.modelVariables if v.causality in PARAMETER_CAUSALITIES and v.type == "Real"]
            values = self.fmus[name].get(names) if names else []
            self.model_parameters[name] = {inverse.get(n, n): float(x) for n, x in zip(names, values)}
        for name in sysd.order:
            spec = sysd.blocks[name]
            model = None
            if spec.model_parameters:
                plant = sysd.fmus[spec.model_from]
                values = self.fmus[spec.model_from].get([plant.resolve(r) for r in spec.model_parameters])
                model = {r: float(v) for r, v in zip(spec.model_parameters, values)}
            block = spec.create(model)
            if tuple(block.inputs) != spec.inputs or tuple(block.outputs) != spec.outputs:
                raise RuntimeError(
                    f"block '{name}' changed its ports between load and run "
                    f"({spec.inputs}->{spec.outputs} vs {tuple(block.inputs)}->{tuple(block.outputs)}); "
                    "ports may depend on parameters, not on the plant's parameter values"
                )
            self.blocks[name] = block

    def _layout(self) -> None:
        """Assign every signal a slot in ``s`` and compile connections to index arrays."""
        sysd = self.system
        driven: dict[tuple[str, str], tuple[Endpoint, int]] = {(c.dst.component, c.dst.var): (c.src, c.delay) for c in sysd.connections}
        reads: dict[str, list[str]] = {name: [] for name in sysd.fmus}

        def want_read(comp: str, var: str) -> None:
            if var not in reads[comp]:
                reads[comp].append(var)

        for c in sysd.connections:
            if c.src.component in sysd.fmus:
                want_read(c.src.component, c.src.var)
        for ep in sysd.recording:
            if ep.component in sysd.fmus and (ep.component, ep.var) not in driven:
                want_read(ep.component, ep.var)

        slot: dict[tuple[str, str], int] = {}
        n = 0
        for name, names in reads.items():
            for var in names:
                slot[(name, var)] = n
                n += 1
        self._fmu_slices = {}
        start = 0
        for name, names in reads.items():
            self._fmu_slices[name] = (start, start + len(names))
            start += len(names)
        self._block_slices = {}
        for name in sysd.order:
            spec = sysd.blocks[name]
            self._block_slices[name] = (n, n + len(spec.outputs))
            for port in spec.outputs:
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

        for name, comp in self.fmus.items():
            inputs = [v for (c, v) in driven if c == name]
            a, b = self._fmu_slices[name]
            comp.bind(reads[name], inputs, out_buffer=self.s[a:b])
            comp._gather = np.array([source_slot(name, v) for v in inputs], dtype=np.intp)
        self._block_ops = []
        for name in sysd.order:
            spec = sysd.blocks[name]
            a, b = self._block_slices[name]
            idx = np.array([source_slot(name, p) for p in spec.inputs], dtype=np.intp)
            self._block_ops.append((name, self.blocks[name], idx, np.zeros(len(idx)), self.s[a:b]))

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

    def _write_fmu_inputs(self, t: float) -> None:
        for comp in self.fmus.values():
            if comp._n_in:
                np.take(self.s, comp._gather, out=comp.u)
                comp.write_inputs(t)

    def _read_fmu_outputs(self, t: float) -> None:
        for comp in self.fmus.values():
            comp.read_outputs(t)

    def _initialize(self) -> None:
        """See module docstring: FMU-to-FMU propagation, blocks at t_0, propagation, exit init."""
        t0 = 0.0
        passes = max(1, len(self.fmus))
        self._read_fmu_outputs(t0)
        self._update_delays()
        for _ in range(passes):
            self._write_fmu_inputs(t0)
            self._read_fmu_outputs(t0)
        for name, block, idx, u, y in self._block_ops:
            try:
                np.take(self.s, idx, out=u)
                block.reset(t0, u)
                block.step(t0, u, y)
            except Exception as exc:
                raise BlockError(name, t0, exc) from exc
        for _ in range(passes):
            self._write_fmu_inputs(t0)
            self._read_fmu_outputs(t0)
        for comp in self.fmus.values():
            comp.exit_initialization()
        self._read_fmu_outputs(t0)
        self._write_fmu_inputs(t0)

    # ------------------------------------------------------------ run
    def run(
        self,
        out_dir: Path | None = None,
        progress: Callable[[int, int], None] | None = None,
        progress_every: int = 500,
        flush_seconds: float = 1.0,
    ) -> RunResult:
        """Simulate; with ``out_dir`` write system.toml, trace.csv (incrementally) and run.json.

        FMU and block failures do not raise: they give ``status="failed"``
        (see ``RunResult.raise_for_status``).  KeyboardInterrupt is re-raised
        after the partial results and run.json are written.
        """
        sysd = self.system
        h, n_ticks = sysd.step, sysd.n_ticks
        wall_start = wallclock.perf_counter()
        writer: _TraceWriter | None = None
        if out_dir is not None:
            out_dir = Path(out_dir)
            out_dir.mkdir(parents=True, exist_ok=True)
            (out_dir / SYSTEM_FILE).write_text(sysd.to_toml())
        status, error, exc_kept = "completed", None, None
        rows = 0
        ticks = 0
        data = np.zeros((0, 1))
        interrupted: KeyboardInterrupt | None = None
        try:
            self._instantiate()
            self._layout()
            data = np.empty((n_ticks + 1, len(self.columns)))
            data[:, 0] = np.arange(n_ticks + 1) * h
            if out_dir is not None:
                writer = _TraceWriter(out_dir / TRACE_FILE, self.columns)
            self._initialize()
            np.take(self.s, self._rec_idx, out=data[0, 1:])
            rows = 1
            ticks, rows = self._loop(data, writer, progress, progress_every, max(1, round(flush_seconds / h)))
        except (ComponentError, BlockError) as exc:
            status, error, exc_kept = "failed", str(exc), exc
            rows, ticks = self._rows_done, self._ticks_done
        except KeyboardInterrupt as exc:
            status, error, interrupted = "interrupted", "interrupted by the user (KeyboardInterrupt)", exc
            rows, ticks = self._rows_done, self._ticks_done
        except Exception as exc:  # set-up problems (e.g. a block changing its ports)
            status, error, exc_kept = "failed", f"{type(exc).__name__}: {exc}", exc
            rows, ticks = self._rows_done, self._ticks_done
        finally:
            for comp in self.fmus.values():
                try:
                    comp.close()
                except Exception:  # pragma: no cover - freeing must not hide the real error
                    pass
        wall = wallclock.perf_counter() - wall_start
        if writer is not None:
            writer.flush(data, rows)
        events = self._events()
        result = RunResult(status, ticks, rows, getattr(self, "columns", ["time"]), data[:rows], wall,
                           self.model_parameters, events, error, exc_kept, out_dir)
        if out_dir is not None:
            self._write_run_json(out_dir, result)
        if interrupted is not None:
            raise interrupted
        return result

    _rows_done = 0
    _ticks_done = 0

    def _loop(self, data: np.ndarray, writer: _TraceWriter | None, progress: Callable[[int, int], None] | None,
              progress_every: int, flush_every: int) -> tuple[int, int]:
        """The hot loop; locals are bound up front because attribute lookups dominate at this scale."""
        sysd = self.system
        h, n_ticks = sysd.step, sysd.n_ticks
        take = self.s.take  # bound method with mode "clip": ~5x cheaper than np.take(..., out=) (measured)
        steppers = [c.do_step for c in self.fmus.values()]
        readers = [(*c.raw_get, c) for c in self.fmus.values() if c._n_out]
        writers = [(c.u, c._gather, *c.raw_set, c) for c in self.fmus.values() if c._n_in]
        blocks = [(name, b.step, idx, u, y) for name, b, idx, u, y in self._block_ops]
        rec_idx = self._rec_idx
        rec = data[:, 1:]
        has_delays = len(self._delay_src) > 0
        update_delays = self._update_delays
        self._rows_done, self._ticks_done = 1, 0
        next_flush = flush_every
        next_progress = progress_every
        t_prev = 0.0
        for k in range(1, n_ticks + 1):
            t = k * h
            dt = t - t_prev
            for do_step in steppers:
                do_step(t_prev, dt)
            self._ticks_done = k
            if has_delays:
                update_delays()
            for fn, args, comp in readers:
                status = fn(*args)
                if status:
                    comp.fail(status, "fmi2GetReal", t)
            for name, step, idx, u, y in blocks:
                take(idx, None, u, "clip")
                try:
                    step(t, u, y)
                except Exception as exc:
                    raise BlockError(name, t, exc) from exc
            take(rec_idx, None, rec[k], "clip")
            self._rows_done = k + 1
            if k < n_ticks:
                for u, idx, fn, args, comp in writers:
                    take(idx, None, u, "clip")
                    status = fn(*args)
                    if status:
                        comp.fail(status, "fmi2SetReal", t)
            if k >= next_flush:
                if writer is not None:
                    writer.flush(data, k + 1)
                next_flush += flush_every
            if progress is not None and k >= next_progress:
                progress(k, n_ticks)
                next_progress += progress_every
            t_prev = t
        if progress is not None:
            progress(n_ticks, n_ticks)
        return n_ticks, n_ticks + 1

    # ------------------------------------------------------------ outputs
    def _events(self) -> list[dict]:
        events: list[dict] = []
        for name, block in self.blocks.items():
            fn = getattr(block, "events", None)
            if callable(fn):
                try:
                    for e in fn() or []:
                        events.append({"block": name, **e})
                except Exception:  # a broken event log must not lose the run
                    events.append({"block": name, "error": traceback.format_exc(limit=1)})
        events.sort(key=lambda e: e.get("t", float("inf")))
        return events

    def _write_run_json(self, out_dir: Path, result: RunResult) -> None:
        sysd = self.system
        exc = result.exception
        info: dict[str, Any] = {
            "status": result.status,
            "error": result.error,
            "system": sysd.source,
            "step": sysd.step,
            "stop_time": sysd.stop_time,
            "ticks_planned": sysd.n_ticks,
            "ticks_done": result.ticks,
            "rows_recorded": result.rows,
            "t_last_recorded": float(result.data[-1, 0]) if result.rows else None,
            "wall_time_s": round(result.wall_time, 6),
            "real_time_factor": (result.ticks * sysd.step / result.wall_time) if result.wall_time > 0 else None,
            "versions": package_versions(),
            "platform": platform.platform(),
            "machine": platform.machine(),
            "model_parameters": result.model_parameters,
            "files": [TRACE_FILE, SYSTEM_FILE, RUN_FILE],
        }
        if isinstance(exc, ComponentError):
            info["failed_component"] = {"component": exc.component, "time": exc.time, "function": exc.function,
                                        "status": exc.status, "log": exc.log}
        elif isinstance(exc, BlockError):
            info["failed_component"] = {"component": exc.component, "time": exc.time,
                                        "traceback": traceback.format_exception(exc.__cause__)[-3:]}
        (out_dir / RUN_FILE).write_text(json.dumps(info, indent=2, default=str) + "\n")


def run_system(system: SystemDescription, out_dir: Path | None = None, **kwargs: Any) -> RunResult:
    """Convenience: ``Master(system).run(out_dir, ...)``."""
    return Master(system).run(out_dir, **kwargs)
