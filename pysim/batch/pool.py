"""The local backend: N long-lived worker processes fed one case at a time.

Why not ``concurrent.futures.ProcessPoolExecutor``: when one of its workers
dies from a signal, the whole executor becomes ``BrokenProcessPool`` and every
pending future fails; it also cannot kill a task that hangs.  Here each worker
has exactly one case in flight, so a worker that dies (EOF on its pipe) or
misses its deadline names the run to blame; that run is recorded as
``crashed`` / ``timeout``, a fresh worker is started and the batch goes on.
"""

from __future__ import annotations

import select
import time
from collections import deque
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, BinaryIO

from pysim.batch.case import Payload
from pysim.batch.sampling import Case
from pysim.batch.study import Study
from pysim.batch.worker import Timeouts, WorkerProcess, WorkerStartError, crash_error

OnRow = Callable[[dict[str, Any], "bytes | None"], None]


class LocalPool:
    """Runs cases on ``workers`` processes; see module docstring."""

    def __init__(self, study: Study, workers: int, log_dir: Path | None = None, payload: Payload | None = None) -> None:
        self.study = study
        self.n = max(1, int(workers))
        self.log_dir = log_dir
        self.payload = payload
        self.workers: list[WorkerProcess] = []
        self.logs: list[BinaryIO] = []
        self.started_workers = 0
        self.replaced = 0
        self.rss_history: list[list[float]] = []
        self.cpu_history: list[tuple[int, float]] = []  # (runs, CPU seconds in runs) of each finished worker
        self.info: dict[str, Any] | None = None
        self.timeouts: Timeouts | None = None

    def _spawn(self) -> WorkerProcess:
        log = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log = (self.log_dir / f"worker-{self.started_workers}.log").open("ab")
            self.logs.append(log)
        self.started_workers += 1
        w = WorkerProcess(self.study, self.payload, stderr=log)
        self.workers.append(w)
        return w

    def start(self) -> dict[str, Any]:
        """Start the workers and wait for the first to be ready: its probe is the study's last check.

        Raises WorkerStartError (the engine's message) if the base system does not load in a worker.
        """
        first = self._spawn()
        for _ in range(self.n - 1):
            self._spawn()
        self.info = first.wait_ready()
        self.timeouts = Timeouts(self.study, self.info["n_ticks"])
        return self.info

    def run(self, cases: Iterable[Case], on_row: OnRow) -> None:
        """Run every case; ``on_row(row, trace)`` is called in this process as each finishes."""
        assert self.timeouts is not None, "start() first"
        timeouts = self.timeouts
        pending = deque(cases)
        while pending or any(w.case is not None for w in self.workers):
            for w in self.workers:
                if w.ready and w.case is None and pending:
                    w.start(pending.popleft(), timeouts.current())
            waiting = [w for w in self.workers if w.case is not None or not w.ready]
            if not waiting:
                break
            wait = max(0.0, min(w.deadline for w in waiting) - time.monotonic())
            readable, _, _ = select.select(waiting, [], [], wait)
            for w in readable:
                msg = w.read()
                if not w.ready:
                    w.accept_ready(msg)  # a replacement worker
                elif msg is None:
                    w.proc.wait()
                    on_row(w.lost("crashed", crash_error(w.proc.returncode)), None)
                    self._replace(w)
                else:
                    row, trace = w.finish(msg)
                    timeouts.observe(row["wall_s"])
                    on_row(row, trace)
            now = time.monotonic()
            for w in waiting:
                if w in readable or w not in self.workers or now < w.deadline:
                    continue
                if not w.ready:
                    raise WorkerStartError(f"a replacement worker did not start within {w.deadline - w.started:.0f} s")
                limit = w.deadline - w.started
                w.kill()
                on_row(w.lost("timeout", timeouts.explain(limit) + "; the worker was killed and replaced"), None)
                self._replace(w)

    def _replace(self, w: WorkerProcess) -> None:
        w.kill()
        self.rss_history.append(w.rss_mb)
        self.cpu_history.append((w.runs_done, w.cpu_s - w.cpu_ready))
        self.workers.remove(w)
        self.replaced += 1
        self._spawn()

    def close(self) -> None:
        """Stop every worker (idle ones politely, busy ones by SIGKILL) and close the logs."""
        for w in self.workers:
            if w.case is None and w.ready:
                w.stop()
            else:
                w.kill()
            self.rss_history.append(w.rss_mb)
            self.cpu_history.append((w.runs_done, w.cpu_s - w.cpu_ready))
        self.workers = []
        for log in self.logs:
            log.close()
        self.logs = []

    def memory(self) -> dict[str, Any]:
        """RSS of the workers at start and after their last run (MB), and their CPU time, for study.json."""
        hist = [h for h in self.rss_history + [w.rss_mb for w in self.workers] if h]
        cpu = self.cpu_history + [(w.runs_done, w.cpu_s - w.cpu_ready) for w in self.workers]
        return {"workers_started": self.started_workers, "workers_replaced": self.replaced,
                "rss_mb_first": [round(h[0], 1) for h in hist], "rss_mb_last": [round(h[-1], 1) for h in hist],
                "rss_mb_every_100_runs": [[round(x, 1) for x in h[::100]] for h in hist],
                "runs_per_worker": [n for n, _ in cpu], "cpu_s_in_runs": [round(c, 3) for _, c in cpu]}
