"""``python -m pysim batch``: check the study, run the missing runs, write the results.

Order of events, and why:

1. Everything that can be checked is checked before the first run: the study
   file, the base system with the study's overrides, the region, every run's
   sample (a region that rejects everything), run 0's overrides, and - in the
   first worker, before any case is handed out - the summary keys the metrics
   name.  A bad study exits with code 2 and nothing on disk but the folder.
2. Each finished run is appended to ``journal.jsonl`` at once (and its trace
   written), so Ctrl-C, SIGTERM or SIGKILL of this process loses at most the
   runs in flight; ``--resume`` skips the journaled runs.
3. At the end ``results.parquet`` is written whole from the journal, then
   ``study.json`` and the report figures.

Exit codes, as ``python -m pysim run``'s: 0 every run completed, 1 the batch finished but some
runs failed, crashed or timed out (their rows say why), or the output folder cannot take the
study (a file, a run's folder, a batch already there without --resume, a journal that is not
this study's), 2 invalid study or command line, 128 + the signal when interrupted (130 Ctrl-C,
143 SIGTERM, 129 SIGHUP).
"""

from __future__ import annotations

import datetime as dt
import errno
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pysim.batch import engine
from pysim.batch.case import make_payload
from pysim.batch.checks import BatchSetupError, check_dask_address, check_out_folder, check_workers
from pysim.batch.journal import Journal, JournalError
from pysim.batch.progress import Progress
from pysim.batch.results import write_results, write_trace
from pysim.batch.sampling import Case, make_cases
from pysim.batch.study import Study, StudyError, import_callable, parse_study
from pysim.batch.worker import WorkerProcess, WorkerStartError
from pysim.cosim.folder_kind import STUDY_JSON, lock_directory, unlock_directory

EXIT_OK, EXIT_SOME_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_FOLDER = 1  # the output folder cannot take the study (pysim run's code for a refused folder)


@dataclass
class Prepared:
    """A study that passed every check that needs no worker."""

    study: Study
    system: Any
    region: Any
    cases: list[Case]


@dataclass
class Outcome:
    """What a batch did (also the content of study.json's totals)."""

    exit_code: int
    counts: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    ran: int = 0
    out_dir: Path | None = None
    message: str = ""


def build_region(study: Study, system: Any) -> Any:
    """The region object of a rejection-sampled study (``None`` without one); raises StudyError."""
    reg = study.region
    if reg is None:
        return None
    factory = import_callable(reg.target)
    kwargs: dict[str, Any] = dict(reg.settings)
    try:
        if reg.model_from is not None:
            roles = tuple(getattr(factory, "model_parameters", ()))
            kwargs["model"] = engine.model_values(system, reg.model_from, roles)
        region = factory(**kwargs)
    except Exception as exc:
        raise StudyError(study.source, [f"[sampling.region] {reg.target}({', '.join(kwargs)}) failed: "
                                        f"{type(exc).__name__}: {exc}"]) from None
    if not callable(getattr(region, "contains", None)):
        raise StudyError(study.source, [f"[sampling.region] {reg.target} gave {type(region).__name__}, "
                                        "which has no contains(**values) -> bool method"])
    return region


def prepare(study_path: Path, runs: int | None = None) -> Prepared:
    """Steps of check 1 in the module docstring that run in this process (raises StudyError)."""
    study = parse_study(study_path, runs)
    try:
        system = engine.load(study.system, overrides=study.overrides, step=study.step, stop_time=study.stop_time)
    except engine.SystemFileError as exc:
        raise StudyError(study.source, [f"the base system does not load with the study's [overrides]: {exc}"]) from None
    region = build_region(study, system)
    cases = make_cases(study, region)
    checked: set[tuple[str, ...]] = set()
    for case in cases:  # one load per distinct set of keys: catches unknown override keys
        keys = tuple(sorted(case.overrides))
        if keys in checked:
            continue
        checked.add(keys)
        try:
            engine.load(study.system, overrides=case.overrides, step=study.step, stop_time=study.stop_time)
        except engine.SystemFileError as exc:
            raise StudyError(study.source, [f"run {case.run}'s overrides {case.overrides} do not apply: {exc}"]) from None
    return Prepared(study, system, region, cases)


def check_probe(study: Study, info: dict[str, Any]) -> None:
    """The metrics must be keys of the run summary (known from the worker's probe run)."""
    if not study.metrics:
        return
    if not info["has_summary"]:
        raise StudyError(study.source, [f"metrics {list(study.metrics)} need a run summary, but the base system has "
                                        f"no [analysis] table (probe: {info['probe_status']}"
                                        f"{': ' + info['probe_error'] if info['probe_error'] else ''})"])
    unknown = [m for m in study.metrics if m not in info["summary_keys"]]
    if unknown:
        raise StudyError(study.source, [f"metrics {unknown} are not summary keys; the summary has: "
                                        f"{', '.join(info['summary_keys'])}"])


def versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for name in ("numpy", "scipy", "fmpy", "pyarrow", "dask", "distributed", "matplotlib"):
        try:
            out[name] = __import__(name).__version__
        except Exception:
            out[name] = "not installed"
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5)
        if rev.returncode == 0:
            out["pysim_git"] = rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def environment(backend: str, workers: int, extra: dict[str, Any]) -> dict[str, Any]:
    return {"backend": backend, "workers": workers, "hostname": socket.gethostname(), "platform": platform.platform(),
            "cpu_count": os.cpu_count(), "python": sys.executable, "argv": sys.argv,
            "PYSIM_FMU_DIR": os.environ.get("PYSIM_FMU_DIR"), **extra}


class _Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, handled like Ctrl-C (``signum`` gives the exit code 128 + signum)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _on_signal(signum: int, frame: Any) -> None:
    raise _Terminated(signum)


def run_batch(study_path: Path, out_dir: Path, workers: int = 1, dask: str | None = None, resume: bool = False,
              runs: int | None = None, progress: bool = True, report: bool = True,
              log: Callable[..., None] = print) -> Outcome:
    """The whole command (see module docstring); raises StudyError / JournalError / WorkerStartError."""
    t_start = time.perf_counter()
    started_at = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    out_dir = Path(out_dir)
    check_out_folder(out_dir)
    check_workers(workers, dask)
    check_dask_address(dask)
    prep = prepare(study_path, runs)
    lock = _lock(out_dir, resume)
    try:
        return _run_locked(prep, out_dir, workers, dask, resume, progress, report, log, t_start, started_at)
    finally:
        if lock is not None:
            unlock_directory(lock)


def _lock(out_dir: Path, resume: bool) -> int | None:
    """Hold the study folder for this batch (created if missing): a second batch into it, with or
    without --resume, would mix two journals' worth of appends."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        lock = lock_directory(out_dir)
    except OSError as exc:
        raise BatchSetupError(f"output folder {out_dir}: {exc.strerror}; choose a folder you can write", EXIT_FOLDER) from None
    if lock is None:
        raise BatchSetupError(f"output folder {out_dir} is in use by a batch that is still running; wait for it to "
                              f"end (see `pysim status {out_dir}`) or choose another --out", EXIT_FOLDER)
    return lock


def _disk_message(exc: OSError, where: str, out_dir: Path, study: Study, done: int, total: int) -> str:
    what = "the disk is full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else (exc.strerror or str(exc))
    head = "disk full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else "cannot write the study folder"
    return (f"{head}: {where} ({what}); {done} of {total} runs are recorded in {out_dir / 'journal.jsonl'} (a run in "
            f"flight when it happened is not, and runs again); free some space and continue with "
            f"`pysim batch {study.source} --out {out_dir} --resume`")


def _run_locked(prep: Prepared, out_dir: Path, workers: int, dask: str | None, resume: bool, progress: bool,
                report: bool, log: Any, t_start: float, started_at: str) -> Outcome:
    study = prep.study
    journal = Journal(out_dir, study.fingerprint(), resume, study.runs, str(Path(study.source).resolve()),
                      accepted=(study.legacy_fingerprint(),))
    todo = [c for c in prep.cases if c.run not in journal.rows]
    counts = Counter(r["status"] for r in journal.rows.values())
    workers = min(workers, max(1, len(todo)))  # a worker with no case to run only costs its start-up
    backend: Any = None
    extra: dict[str, Any] = {}
    bar: Progress | None = None
    interrupted = False
    disk_error: tuple[OSError, str] | None = None
    exit_interrupted = EXIT_INTERRUPTED
    handled = (signal.SIGTERM, signal.SIGHUP)
    previous = {s: signal.signal(s, _on_signal) for s in handled} if _main_thread() else {}
    try:
        if dask is None:
            from pysim.batch.pool import LocalPool

            backend = LocalPool(study, workers, log_dir=out_dir / "logs")
            info = backend.start()
        else:
            from pysim.batch.dask_backend import DaskBackend

            backend = DaskBackend(study, dask, workers, make_payload(study, prep.system))  # a dead address fails first
            probe = WorkerProcess(study)  # the metrics check runs here, before the cluster gets any work
            try:
                info = probe.wait_ready()
            finally:
                probe.stop()
            check_probe(study, info)
            extra = backend.info()
        check_probe(study, info)
        try:
            journal.begin()
        except OSError as exc:
            disk_error = (exc, f"cannot begin {journal.path.name}")
            raise _Stop from None
        if resume:
            note = " (its journal was empty)" if journal.was_empty else ""
            log(f"resuming: {len(journal.rows)} of {len(prep.cases)} runs already done, {len(todo)} to go{note}")
        bar = Progress(len(prep.cases), len(journal.rows), sum(v for k, v in counts.items() if k != "completed"),
                       enabled=progress)

        def on_row(row: dict[str, Any], trace: bytes | None) -> None:
            nonlocal disk_error
            try:
                if trace is not None:
                    write_trace(out_dir, row["run"], trace)
                journal.record(row)
            except OSError as exc:
                disk_error = (exc, f"run {row['run']} could not be recorded")
                raise _Stop from None
            counts[row["status"]] += 1
            bar.update(row["status"] != "completed")

        backend.run(todo, on_row)
    except _Stop:
        pass
    except KeyboardInterrupt as exc:
        interrupted = True
        exit_interrupted = 128 + getattr(exc, "signum", signal.SIGINT)
    finally:
        if bar is not None:
            bar.close()
        if backend is not None:
            if dask is None:
                extra["memory"] = backend.memory()
            backend.close()
        journal.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    wall = time.perf_counter() - t_start
    done = len(journal.rows)
    if disk_error is not None:
        try:
            _write_study_json(out_dir, study, prep, counts, wall, started_at, "stopped: " + disk_error[1], dask,
                              workers, extra)
        except OSError:
            pass  # the message says what is on disk: the journal
        return Outcome(EXIT_SOME_FAILED, dict(counts), wall, done, out_dir,
                       _disk_message(disk_error[0], disk_error[1], out_dir, study, done, len(prep.cases)))
    if not journal.began:  # never began: only KeyboardInterrupt during start-up gets here
        return Outcome(exit_interrupted, dict(counts), wall, done, out_dir, "interrupted before the first run")
    outcome = Outcome(exit_interrupted if interrupted else EXIT_OK, dict(counts), wall, done, out_dir)
    try:
        if not interrupted:
            write_results(out_dir, study, journal.rows.values())
            if any(k != "completed" for k in counts):
                outcome.exit_code = EXIT_SOME_FAILED
        _write_study_json(out_dir, study, prep, counts, wall, started_at, "interrupted" if interrupted else "finished",
                          dask, workers, extra)
    except OSError as exc:
        return Outcome(EXIT_SOME_FAILED, dict(counts), wall, done, out_dir,
                       _disk_message(exc, "results.parquet or study.json could not be written", out_dir, study, done,
                                     len(prep.cases)))
    if interrupted:
        outcome.message = (f"interrupted: {done} of {len(prep.cases)} runs are recorded in {journal.path}; "
                           f"continue with --resume")
        return outcome
    if report:
        try:
            from pysim.batch.report import write_report

            paths, stats = write_report(out_dir, study, prep.region)
            if stats:
                _add_to_study_json(out_dir, {"report": stats})
        except Exception as exc:  # a figure must never cost the results
            log(f"report not written: {type(exc).__name__}: {exc}")
    per_status = ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
    outcome.message = f"{done} runs ({per_status}) in {wall:.1f} s -> {out_dir}"
    return outcome


class _Stop(Exception):
    """Stops the batch at once after a disk problem (kept in ``disk_error``)."""


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _write_study_json(out_dir: Path, study: Study, prep: Prepared, counts: Counter, wall: float, started_at: str,
                      status: str, dask: str | None, workers: int, extra: dict[str, Any]) -> None:
    info = {
        "kind": "study",
        "status": status,
        "study_file": study.source,
        "study_text": study.text,
        "study": {**{k: v for k, v in asdict(study).items() if k != "text"}, "system": str(study.system)},
        "fingerprint": study.fingerprint(),
        "runs": len(prep.cases),
        "totals": {"recorded": sum(counts.values()), **dict(counts)},
        "started_at": started_at,
        "wall_s": round(wall, 3),
        "versions": versions(),
        "environment": environment("dask" if dask else "local", workers, {**({"dask": dask} if dask else {}), **extra}),
    }
    _write_atomic(Path(out_dir) / STUDY_JSON, info)


def _write_atomic(path: Path, info: dict[str, Any]) -> None:
    """study.json as a whole or not at all (a full disk leaves no half of it, nor its temp file)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(json.dumps(info, indent=2, default=str) + "\n")
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _add_to_study_json(out_dir: Path, extra: dict[str, Any]) -> None:
    path = Path(out_dir) / STUDY_JSON
    info = json.loads(path.read_text())
    info.update(extra)
    _write_atomic(path, info)


def main(study_path: Path, out_dir: Path, workers: int = 1, dask: str | None = None, resume: bool = False,
         runs: int | None = None, debug: bool = False) -> int:
    """CLI entry: prints errors for people, returns the exit code."""
    try:
        outcome = run_batch(study_path, out_dir, workers, dask, resume, runs,
                            log=lambda text: print(text, file=sys.stderr))
    except BatchSetupError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except JournalError as exc:  # the folder cannot take this study: as `pysim run` with a folder it refuses
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FOLDER
    except (StudyError, WorkerStartError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except Exception:
        if debug:
            raise
        import traceback

        print(f"error: unexpected {traceback.format_exc(limit=0).strip()} (rerun with --debug for the traceback)",
              file=sys.stderr)
        return EXIT_SOME_FAILED
    print(outcome.message, file=sys.stderr if outcome.exit_code != EXIT_OK else sys.stdout)
    return outcome.exit_code
