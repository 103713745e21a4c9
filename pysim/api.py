"""The Python API: ``pysim.load`` a system, ``pysim.simulate`` it, get a :class:`Result`.

Why an API beside the CLI: batch studies, notebooks and HIL sessions all need "load a system,
change a few values, run, get numbers" without files and without re-parsing strings.  Overrides
are typed values; ``out=None`` writes nothing; a :class:`Result` (and every error) pickles, so
it can come back from a worker process.

    import pysim
    system = pysim.load("scenarios/fig5_injection.toml", overrides={"initial.q_u": 0.2, "plant.b_u": 1e-4})
    result = pysim.simulate(system)
    result.status, result.summary["rotation_onset_s"], result.signal("plant.q_u")
"""

from __future__ import annotations

import errno
import os
import platform
import signal
import sys
import threading
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pysim.cosim import plausibility, processors
from pysim.cosim.component import optional
from pysim.cosim.errors import RunFolderError, RunInterrupted
from pysim.cosim.master import Master, RunTrace
from pysim.cosim.run_folder import (
    EVENTS_FILE,
    RUN_FILE,
    SUMMARY_FILE,
    RunFolder,
    write_json_atomic,
)
from pysim.cosim.spec import ClassSpec, SystemDescription
from pysim.cosim.system import build_system, load_system
from pysim.cosim.trace import FILE_NAMES, TraceWriteError, open_writer
from pysim.cosim.trace_buffer import TraceBuffer

System = SystemDescription


def load(source: str | Path | Mapping[str, Any] | SystemDescription, overrides: Mapping[str, Any] | None = None, *,
         step: float | None = None, stop_time: float | None = None, base_dir: str | Path | None = None,
         fmu_dir: str | Path | None = None) -> SystemDescription:
    """A checked system from a TOML path, a parsed dict, or an already loaded system (re-checked
    with the new overrides: the cheap way to make the many variants of a batch)."""
    overrides = plausibility.checked_overrides(overrides)
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else None
    if isinstance(source, SystemDescription):
        base = Path(source.source).parent if source.source.endswith(".toml") else Path(".")
        plausibility.check_initial_settings(source.source, source.resolved, overrides)
        system = build_system(source.resolved, base, source.source, overrides, step, stop_time, fmu_dir)
    elif isinstance(source, Mapping):
        plausibility.check_initial_settings("<dict>", source, overrides)
        system = build_system(source, Path(base_dir or "."), "<dict>", overrides, step, stop_time, fmu_dir)
    elif isinstance(source, (str, Path)):
        plausibility.check_initial_settings(str(source), _toml_or_none(Path(source)), overrides)
        system = load_system(source, overrides, step, stop_time, fmu_dir)
    else:
        raise TypeError(f"load() takes a system file path, a parsed dict or a loaded system, not "
                        f"{type(source).__name__} {source!r:.60}; e.g. pysim.load(\"scenarios/fig5_injection.toml\")")
    plausibility.check_starts(system)
    warning = plausibility.size_warning(system)
    if warning is not None:
        system.warnings.append(warning)
    return system


def _toml_or_none(path: Path) -> dict[str, Any] | None:
    """The file's TOML for the checks in front of the builder; None lets the builder name the problem."""
    try:
        return tomllib.loads(path.read_text())
    except (OSError, ValueError):
        return None


def package_versions() -> dict[str, str]:
    """Versions that matter to reproduce a run.  scipy is named only when the run imported it
    (a plant family's analysis may): importing it just to read its version cost 12 ms of a CLI
    run that never used it (measured)."""
    import fmpy

    versions = {"python": sys.version.split()[0], "fmpy": fmpy.__version__, "numpy": np.__version__}
    scipy = sys.modules.get("scipy")
    versions["scipy"] = scipy.__version__ if scipy is not None else "not imported by this run"
    return versions


@dataclass
class Result(RunTrace):
    """One run: what the loop produced (status, ticks, rows, columns, data, wall time, model
    parameters, events, error, exception, failed component) plus the summary and where the files went."""

    ticks_planned: int = 0
    summary: dict[str, Any] | None = None
    out_dir: Path | None = None
    warnings: list[str] = field(default_factory=list)
    trace_file: str | None = None  # what holds the trace in out_dir: trace.csv, trace.parquet(.parts) or None
    trace_rows: int = 0  # rows of the trace there (all rows in memory when nothing is written)
    files: list[str] = field(default_factory=list)  # the run folder's files, as run.json lists them

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]

    def signal(self, label: str) -> np.ndarray:
        """Column of a recorded signal, e.g. ``result.signal("plant.q_u")``."""
        try:
            return self.data[:, self.columns.index(label)]
        except ValueError:
            raise KeyError(f"'{label}' was not recorded; recorded: {', '.join(self.columns[1:])}") from None

    def to_pandas(self) -> Any:
        """The trace as a DataFrame (columns as in trace.csv)."""
        import pandas as pd

        return pd.DataFrame(self.data, columns=self.columns)

    def raise_for_status(self) -> None:
        if self.exception is not None:
            raise self.exception


def _on_signal(signum: int, frame: Any) -> None:
    """SIGTERM or SIGHUP while pysim holds them: inside an advance, the end of the run; between
    the advances of a stepwise run, what the handler pysim replaced would have done."""
    if _Signals.advancing:
        raise RunInterrupted(signal.Signals(signum).name)
    previous = _Signals.saved.get(signum, signal.SIG_DFL)
    if callable(previous):
        previous(signum, frame)
    elif previous != signal.SIG_IGN:  # SIG_DFL, or None (set outside Python): the default action
        signal.signal(signum, signal.SIG_DFL)
        signal.raise_signal(signum)


class _Signals:
    """SIGTERM and SIGHUP handled like Ctrl-C while a run advances (main thread only: Python allows
    signal handlers nowhere else), the previous handlers restored when no run holds them.

    A whole run holds them for its length. A stepwise run (pysim.Simulation, the Gymnasium
    environment) holds them from its start to its end, and between its advances hands a signal to
    the handler it replaced, as if that one had stayed installed: swapping them at every advance
    cost 14 µs of a 76 µs ``step(25)`` (measured 2026-12-18)."""

    NAMES = ("SIGTERM", "SIGHUP")
    saved: dict[int, Any] = {}
    holders = 0  # runs holding the handlers
    advancing = 0  # advances under way in the main thread

    @classmethod
    def hold(cls) -> bool:
        """Install the handlers unless a run holds them already; False outside the main thread."""
        if threading.current_thread() is not threading.main_thread():
            return False
        if cls.holders == 0:
            for name in cls.NAMES:
                num = getattr(signal, name, None)
                if num is not None:
                    cls.saved[num] = signal.signal(num, _on_signal)
        cls.holders += 1
        return True

    @classmethod
    def release(cls) -> None:
        """The last holder puts the previous handlers back (not over one the user set since)."""
        cls.holders -= 1
        if cls.holders == 0:
            for num, handler in cls.saved.items():
                if signal.getsignal(num) is _on_signal:
                    signal.signal(num, handler)
            cls.saved.clear()

    def __enter__(self) -> _Signals:
        self.held = self.hold()
        if self.held:
            type(self).advancing += 1
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.held:
            type(self).advancing -= 1
            self.release()


class _TraceSink:
    """The trace written as the run goes; a write failure stops the run once and is remembered."""

    def __init__(self, folder: Path, columns: list[str], fmt: str) -> None:
        self.path = folder / FILE_NAMES[fmt]
        self.error: TraceWriteError | None = None
        self.writer: Any = None
        try:  # the header goes out at once: a folder with a run in it always has its trace file
            self.writer = open_writer(folder, columns, fmt)
        except TraceWriteError as exc:
            self.error = exc
        except OSError as exc:
            self.error = TraceWriteError(exc.errno, f"cannot write {self.path}: {exc.strerror}")

    def __call__(self, data: TraceBuffer, rows: int, columns: list[str]) -> None:
        if self.error is not None:
            return
        try:
            self.writer.flush(data, rows)
        except TraceWriteError as exc:
            self.error = exc
            raise
        except OSError as exc:
            self.error = TraceWriteError(exc.errno, f"cannot write {self.path}: {exc.strerror}")
            raise self.error from None

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()

    @property
    def rows_on_disk(self) -> int:
        return self.writer.rows_on_disk if self.writer is not None else 0

    def on_disk(self) -> str | None:
        """What holds the trace after close(): its file, a Parquet parts folder, or None."""
        return self.writer.on_disk() if self.writer is not None else None

    @property
    def join_error(self) -> str | None:
        return getattr(self.writer, "join_error", None)


def _run_info(system: SystemDescription, result: Result) -> dict[str, Any]:
    return {
        "status": result.status,
        "error": result.error,
        "system": system.source,
        "step": system.step,
        "stop_time": system.stop_time,
        "ticks_planned": system.n_ticks,
        "ticks_done": result.ticks,
        "t_stopped": result.ticks * system.step,
        "trace_file": result.trace_file,
        "rows_recorded": result.trace_rows,
        "t_last_recorded": float(result.data[result.trace_rows - 1, 0]) if result.trace_rows else None,
        "wall_time_s": round(result.wall_time, 6),
        "real_time_factor": (result.ticks * system.step / result.wall_time) if result.wall_time > 0 else None,
        "versions": package_versions(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "model_parameters": result.model_parameters,
        "failed_component": result.failed_component,
        "warnings": list(result.warnings),
    }


def simulate(system: SystemDescription, out: str | Path | None = None, *, overwrite: bool = False,
             plots: bool = False, title: str | None = None,
             progress: Callable[[int, int], None] | None = None, progress_every: int | None = None,
             trace: str = "csv", native: bool | None = None) -> Result:
    """Run ``system``; with ``out`` write the run folder (trace.csv, run.json, system.toml,
    events.json, summary.json, plots when asked).  Failures give ``status="failed"``; an
    interrupt (Ctrl-C, SIGTERM, SIGHUP) is re-raised after everything is written, with the
    partial :class:`Result` attached as ``exc.result``.

    ``trace``: "csv" (trace.csv), "parquet" (trace.parquet) or "none" (no trace file; the
    result still holds the data).  ``native``: the C stepping core (None: when built, unless
    ``PYSIM_NATIVE=0``); False runs the pure-Python loop, which gives the same numbers."""
    if not isinstance(system, SystemDescription):
        raise TypeError(f"simulate() takes a loaded system, not {type(system).__name__} {system!r:.80}; "
                        "load it first: pysim.simulate(pysim.load(\"path/to/system.toml\"))")
    from pysim.simulation import run_whole  # the stepwise API is built on this module's helpers

    return run_whole(system, out, overwrite=overwrite, plots=plots, title=title, progress=progress,
                     progress_every=progress_every, trace=trace, native=native)


def _record_folder_failure(system: SystemDescription, folder: RunFolder, error: RunFolderError) -> None:
    """A run stopped by its folder (a full disk before the first row, ...) still ends with a
    run.json that says so, not a 'running' one that status would call crashed; best effort."""
    try:
        folder.files = [n for n in folder.files if (folder.path / n).exists()]
        folder.write_run_json({"status": "failed", "error": error.problem, "system": system.source,
                               "ticks_planned": system.n_ticks, "ticks_done": 0, "trace_file": None,
                               "rows_recorded": 0, "t_last_recorded": None})
    except (OSError, RunFolderError):
        pass


def _note_trace_on_disk(result: Result, folder: RunFolder, sink: _TraceSink, step: float) -> None:
    """Make the result say what the trace on disk holds (which file, how many rows), and a
    write failure the run's failure: these are the numbers run.json and the messages give."""
    result.trace_file, result.trace_rows = sink.on_disk(), sink.rows_on_disk
    folder.files = [n for n in folder.files if n != sink.path.name] + ([result.trace_file] if result.trace_file else [])
    if sink.join_error:
        result.warnings.append(sink.join_error)
    if sink.error is None:
        return
    rows, t_kept = result.trace_rows, (f", t = 0 to {result.time[result.trace_rows - 1]:.6g} s" if result.trace_rows else "")
    kept = f"{result.trace_file} keeps its {rows} complete rows{t_kept}" if result.trace_file else "no trace file is left"
    code = sink.error.errno
    head = "disk full" if code in (errno.ENOSPC, errno.EDQUOT) else \
        f"the trace could not be written ({os.strerror(code) if code else sink.error.strerror})"
    lost = " (the rows after them were simulated but not written)" if result.rows > result.trace_rows else ""
    result.status = "failed"
    result.error = f"{head}: {kept}; the run stopped at t={result.ticks * step:.6g} s{lost}"
    result.exception = sink.error


def _component_warnings(master: Master) -> list[str]:
    """The components' ``run_warnings()``, each prefixed with its name; a component that fails
    to say is itself a warning, never the run's failure."""
    out = []
    for name, comp in master.components.items():
        try:
            out += [f"component '{name}': {w}" for w in optional(comp, "run_warnings")()]
        except Exception as exc:
            out.append(f"component '{name}' could not give its warnings: {type(exc).__name__}: {exc}")
    return out


def _flush_seconds(system: SystemDescription) -> float:
    """How often trace.csv is appended: every second, or as often as a component class asks
    (``flush_seconds``): a device-clocked bench needs each flush to fit the idle time between two
    ticks (500 rows of 23 columns took 15 ms, 10 rows 0.12 ms, measured), not one long pause a second."""
    asked = [optional(spec.cls, "flush_seconds") for spec in system.stepped.values() if isinstance(spec, ClassSpec)]
    return min([1.0] + [float(x) for x in asked if isinstance(x, (int, float)) and x > 0])


def _result(system: SystemDescription, trace: RunTrace, folder: RunFolder | None) -> Result:
    fields = dict(vars(trace))
    if isinstance(trace.exception, (KeyboardInterrupt, RunInterrupted)):
        fields["exception"] = None  # re-raised by simulate, not kept as the run's failure
    return Result(**fields, ticks_planned=system.n_ticks, out_dir=folder.path if folder else None,
                  warnings=list(system.warnings), trace_rows=trace.rows)


def _summary(system: SystemDescription, trace: RunTrace, result: Result) -> dict[str, Any] | None:
    try:
        return processors.summarize(system, trace)
    except Exception as exc:  # the physics code choking on a failed run's data must not lose the run
        result.warnings.append(f"summary not computed: {type(exc).__name__}: {exc}")
        return None


def _write_outputs(system: SystemDescription, trace: RunTrace, result: Result, folder: RunFolder, plots: bool,
                   title: str, master: Master) -> None:
    """events.json, summary.json, figures, the components' own files (e.g. a bench's timing.csv),
    and the final run.json (last, so 'running' means unfinished).

    On a full disk the final run.json goes first (with the reserve if need be), saying that
    nothing else was written; events.json and summary.json are then tried in the space left,
    and run.json rewritten to list them; if that rewrite fails they are removed again, so that
    run.json and the files always agree.  Figures and component files are not tried then."""
    disk_full = isinstance(result.exception, TraceWriteError)
    if disk_full:
        final_error, advice = result.error, ". Free some space, or choose another --out, and run it again"
        result.error = f"{final_error}; events.json and summary.json were not written either (no space left){advice}"
        _write_run_json(system, result, folder)
    written: list[str] = []
    try:
        _write_json(folder.path / EVENTS_FILE, processors.jsonable(result.events), written)
        if result.summary is not None:
            _write_json(folder.path / SUMMARY_FILE, result.summary, written)
        if not disk_full:
            if plots and result.rows > 1:
                written += [p.name for p in _figures(system, trace, folder.path, title, result)]
            for name, comp in master.components.items():
                try:
                    written += [Path(p).name for p in optional(comp, "write_artifacts")(folder.path, plots) or []]
                except OSError:
                    raise  # a disk problem is the run's, reported below, not the component's
                except Exception as exc:
                    result.warnings.append(f"component '{name}' could not write its files: {type(exc).__name__}: {exc}")
    except OSError as exc:
        if not disk_full:
            result.status, result.error = "failed", f"cannot write the run's files in {folder.path}: {exc.strerror}"
    first_error = result.error
    if disk_full:
        if not written:
            return
        missing = [n for n in (EVENTS_FILE, SUMMARY_FILE) if n not in written and (n == EVENTS_FILE or result.summary)]
        result.error = (f"{final_error}; {' and '.join(written)} {'was' if len(written) == 1 else 'were'} written in the "
                        f"space left{'; ' + ' and '.join(missing) + ' not' if missing else ''}{advice}")
    folder.add_files(written)
    try:
        _write_run_json(system, result, folder)
    except RunFolderError:
        if not disk_full:
            raise
        for name in written:  # the first run.json, which does not list them, stands
            (folder.path / name).unlink(missing_ok=True)
        folder.files = [n for n in folder.files if n not in written]
        result.error, result.files = first_error, sorted(set(folder.files) | {RUN_FILE})


def _write_json(path: Path, payload: Any, written: list[str]) -> None:
    write_json_atomic(path, payload)
    written.append(path.name)


def _write_run_json(system: SystemDescription, result: Result, folder: RunFolder) -> None:
    folder.write_run_json(_run_info(system, result))
    result.files = sorted(set(folder.files) | {RUN_FILE})


def _figures(system: SystemDescription, trace: RunTrace, out_dir: Path, title: str, result: Result) -> list[Path]:
    """The processor's figures and the generic time plots; a plotting failure is a warning."""
    written: list[Path] = []
    try:
        written += processors.plot(system, trace, out_dir, title)
    except Exception as exc:
        result.warnings.append(f"analysis plots not written: {type(exc).__name__}: {exc}")
    try:
        from pysim.signals.time_plots import time_plots

        labels = [ep.label for ep in system.analysis.signals.values()] if system.analysis else []
        labels += [ep.label for ep in system.recording
                   if ep.component in system.blocks and ep.name in system.blocks[ep.component].outputs
                   and ep.label not in labels]
        if not labels:
            labels = [ep.label for ep in system.recording]
        # A block output wired straight into the plant, or equal to a plant output, would only repeat a panel.
        signals: dict[str, np.ndarray] = {}
        for lab in labels:
            y = result.signal(lab)
            if not any(y.shape == other.shape and (y == other).all() for other in signals.values()):
                signals[lab] = y
        path = out_dir / "time_plots.png"
        time_plots(path, result.time, dict(list(signals.items())[:8]), title=title)
        written.append(path)
    except Exception as exc:
        result.warnings.append(f"time plots not written: {type(exc).__name__}: {exc}")
    return written
