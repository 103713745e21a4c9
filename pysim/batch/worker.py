"""Supervise one worker process: start it, hand it cases, notice crashes and hangs.

Used by both backends: the local pool holds N of these; under Dask each Dask
worker thread holds one, so a segfaulting FMU is a ``crashed`` row on Dask
too, instead of a dead Dask worker whose task the scheduler would retry on
the next worker (and kill that one as well).
"""

from __future__ import annotations

import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, BinaryIO

import pysim
from pysim.batch.case import Payload
from pysim.batch.child import recv, send
from pysim.batch.sampling import Case
from pysim.batch.study import Study

#: Until a run has finished, the expected run time is a deliberately generous guess per step.
PRIOR_S_PER_TICK = 1e-4
PRIOR_SETUP_S = 1.0
STARTUP_TIMEOUT_S = 120.0
EXPECTED_WINDOW = 50  # the median of the last N finished runs is the expected time


class WorkerStartError(RuntimeError):
    """The worker could not load the base system; the text is the engine's error."""


def child_env() -> dict[str, str]:
    """The parent's environment with this pysim importable (its folder first on PYTHONPATH)."""
    env = dict(os.environ)
    root = str(Path(pysim.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def describe_exit(returncode: int | None) -> str:
    """'signal SIGSEGV (11)' or 'exit code 3': what killed a worker, for the error column."""
    if returncode is None:
        return "an unknown cause"
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = "signal"
        return f"signal {name} ({-returncode})"
    return f"exit code {returncode}"


def crash_error(returncode: int | None) -> str:
    """The error text of a crashed run (the same on every backend, so tables compare equal)."""
    return f"the worker process died from {describe_exit(returncode)} during this run; it was replaced"


def lost_row(case: Case, status: str, error: str, wall_s: float, metrics: tuple[str, ...]) -> dict[str, Any]:
    """The row of a run whose worker died or was killed: no metrics, the reason in ``error``."""
    return {"run": case.run, "seed": case.seed, **case.values, "status": status, "error": error,
            "wall_s": wall_s, **{m: None for m in metrics}}


class Timeouts:
    """Per-run deadline: ``timeout_s`` if the study gives one, else factor x the expected time.

    The expected time is the median wall time of the recent finished runs; before
    the first one finishes it is a generous guess from the number of steps.  A
    floor (``min_timeout_s``) keeps a loaded, shared machine from killing runs
    that are merely slow.
    """

    def __init__(self, study: Study, n_ticks: int) -> None:
        self.study = study
        self.prior = PRIOR_SETUP_S + PRIOR_S_PER_TICK * n_ticks
        self.recent: list[float] = []

    def observe(self, wall_s: float) -> None:
        self.recent.append(wall_s)
        del self.recent[:-EXPECTED_WINDOW]

    @property
    def expected(self) -> float:
        return statistics.median(self.recent) if self.recent else self.prior

    def current(self) -> float:
        if self.study.timeout_s is not None:
            return float(self.study.timeout_s)
        return max(self.study.timeout_factor * self.expected, self.study.min_timeout_s)

    def explain(self, limit: float) -> str:
        if self.study.timeout_s is not None:
            return f"no result within the study's timeout_s = {limit:.3g} s"
        return (f"no result within {limit:.3g} s ({self.study.timeout_factor:g} x the expected "
                f"{self.expected:.3g} s, at least {self.study.min_timeout_s:g} s)")


class WorkerProcess:
    """One ``python -m pysim.batch.child`` (see :mod:`pysim.batch.child`)."""

    def __init__(self, study: Study, payload: Payload | None = None, stderr: BinaryIO | None = None) -> None:
        self.study = study
        self.proc = subprocess.Popen([sys.executable, "-m", "pysim.batch.child"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=stderr, env=child_env())
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.stdin, self.stdout = self.proc.stdin, self.proc.stdout
        send(self.stdin, ("init", study, payload))
        self.info: dict[str, Any] | None = None
        self.case: Case | None = None
        self.started = time.monotonic()
        self.deadline = self.started + STARTUP_TIMEOUT_S
        self.rss_mb: list[float] = []
        self.cpu_s = self.cpu_ready = 0.0
        self.runs_done = 0

    def fileno(self) -> int:
        return self.stdout.fileno()

    @property
    def ready(self) -> bool:
        return self.info is not None

    def read(self) -> Any:
        """The next message (call when readable); None if the process has died."""
        try:
            return recv(self.stdout)
        except (OSError, EOFError, ValueError):
            return None

    def accept_ready(self, msg: Any) -> dict[str, Any]:
        """Handle the first message; raises WorkerStartError if the child could not start."""
        if msg is None:
            self.proc.wait()
            raise WorkerStartError(f"the worker process died while loading the base system "
                                   f"({describe_exit(self.proc.returncode)})")
        if msg[0] == "error":
            self.kill()
            raise WorkerStartError(msg[1])
        self.info = msg[1]
        self.rss_mb.append(self.info["rss_mb"])
        self.cpu_s = self.cpu_ready = self.info["cpu_s"]
        return self.info

    def wait_ready(self) -> dict[str, Any]:
        return self.accept_ready(self.read())

    def start(self, case: Case, timeout: float) -> None:
        self.case = case
        self.started = time.monotonic()
        self.deadline = self.started + timeout
        send(self.stdin, ("run", case))

    def finish(self, msg: Any) -> tuple[dict[str, Any], bytes | None]:
        """A ``row`` message -> (row, trace); the worker is idle again."""
        _, row, trace, rss, cpu = msg
        self.rss_mb.append(rss)
        self.cpu_s = cpu
        self.runs_done += 1
        self.case = None
        return row, trace

    def lost(self, status: str, error: str) -> dict[str, Any]:
        """The row for the case in flight when this worker died or was killed."""
        assert self.case is not None
        row = lost_row(self.case, status, error, time.monotonic() - self.started, self.study.metrics)
        self.case = None
        return row

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        for f in (self.stdin, self.stdout):
            try:
                f.close()
            except OSError:
                pass

    def stop(self) -> None:
        """Ask an idle worker to exit; kill it if it does not within a second."""
        try:
            send(self.stdin, ("stop",))
            self.proc.wait(timeout=1.0)
        except (OSError, subprocess.TimeoutExpired, ValueError):
            pass
        self.kill()

    def run_blocking(self, case: Case, timeouts: Timeouts) -> tuple[dict[str, Any], bytes | None, bool]:
        """Run one case and wait for it: (row, trace, worker_still_usable). Used under Dask."""
        import select

        limit = timeouts.current()
        self.start(case, limit)
        readable, _, _ = select.select([self.stdout], [], [], limit)
        if not readable:
            self.kill()
            return self.lost("timeout", timeouts.explain(limit) + "; the worker was killed and replaced"), None, False
        msg = self.read()
        if msg is None:
            self.proc.wait()
            return self.lost("crashed", crash_error(self.proc.returncode)), None, False
        row, trace = self.finish(msg)
        timeouts.observe(row["wall_s"])
        return row, trace, True
