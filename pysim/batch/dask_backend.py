"""The Dask backend: one task per run on a ``LocalCluster`` or an existing scheduler.

One code path for both (``--dask local`` only creates the cluster first).
What travels: the :class:`~pysim.batch.study.Study` (plain data) and a
:class:`~pysim.batch.case.Payload` with the base system file and its FMUs'
bytes, scattered once to every worker (``broadcast=True``), then one small
:class:`~pysim.batch.sampling.Case` per task; what comes back is a row (and the
trace bytes for a run whose trace is kept).  Nothing pickles an FMU instance.

On the worker, each Dask worker thread keeps one supervised worker process
(:class:`~pysim.batch.worker.WorkerProcess`) for the study and reuses it for
every task, so the system is loaded once per worker and a crashing or hanging
FMU becomes a ``crashed`` / ``timeout`` row, exactly as on the local pool.
A Dask worker that dies for other reasons shows up as ``KilledWorker``; that
run is recorded as ``crashed`` too.
"""

from __future__ import annotations

import threading
import uuid
from collections.abc import Callable, Iterable
from typing import Any

from pysim.batch.case import Payload
from pysim.batch.checks import BatchSetupError
from pysim.batch.sampling import Case
from pysim.batch.study import Study
from pysim.batch.worker import Timeouts, WorkerProcess, lost_row

OnRow = Callable[[dict[str, Any], "bytes | None"], None]

_state = threading.local()  # per Dask worker thread: (fingerprint, WorkerProcess, Timeouts)


def _supervised(study: Study, payload: Payload | None) -> tuple[WorkerProcess, Timeouts]:
    key = study.fingerprint()
    held = getattr(_state, "held", None)
    if held is not None and held[0] == key and held[1].proc.poll() is None:
        return held[1], held[2]
    if held is not None:
        held[1].kill()
    w = WorkerProcess(study, payload)
    info = w.wait_ready()
    timeouts = held[2] if held is not None and held[0] == key else Timeouts(study, info["n_ticks"])
    _state.held = (key, w, timeouts)
    return w, timeouts


def run_case_task(shipped: tuple[Study, Payload | None], case: Case) -> tuple[dict[str, Any], bytes | None]:
    """The Dask task: run ``case`` in this worker thread's supervised process."""
    study, payload = shipped
    w, timeouts = _supervised(study, payload)
    row, trace, usable = w.run_blocking(case, timeouts)
    if not usable:
        _state.held = None  # the next task starts a fresh process
    return row, trace


class DaskBackend:
    """``address``: "local" (start a LocalCluster of ``workers`` processes) or a scheduler address."""

    def __init__(self, study: Study, address: str, workers: int, payload: Payload) -> None:
        from dask.distributed import Client, LocalCluster

        self.study = study
        self.payload = payload
        self.cluster = None
        if address == "local":
            self.cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                                        dashboard_address=None)
            self.client = Client(self.cluster)
        else:
            import dask

            timeout = dask.config.get("distributed.comm.timeouts.connect")
            try:
                self.client = Client(address, timeout=timeout)
            except (OSError, TimeoutError) as exc:
                raise BatchSetupError(
                    f"--dask {address}: no Dask scheduler answered within {timeout} ({type(exc).__name__}: "
                    f"{str(exc).splitlines()[0] if str(exc) else 'no detail'}); start one there (`dask scheduler`, "
                    "then `dask worker ADDRESS`), check the address, or use --dask local", 1) from None
        self.address = self.client.scheduler.address
        self.futures: list[Any] = []

    def info(self) -> dict[str, Any]:
        workers = self.client.scheduler_info().get("workers", {})
        return {"scheduler": self.address, "dask_workers": len(workers),
                "threads": sum(w.get("nthreads", 0) for w in workers.values()),
                "local_cluster": self.cluster is not None}

    def run(self, cases: Iterable[Case], on_row: OnRow) -> None:
        from dask.distributed import as_completed
        from distributed.scheduler import KilledWorker

        cases = list(cases)
        shipped = self.client.scatter((self.study, self.payload), broadcast=True, hash=False)
        token = uuid.uuid4().hex[:8]
        by_key = {}
        for case in cases:
            fut = self.client.submit(run_case_task, shipped, case, pure=False, key=f"pysim-run-{token}-{case.run}")
            by_key[fut.key] = case
            self.futures.append(fut)
        for fut in as_completed(self.futures):
            try:
                row, trace = fut.result()
            except KilledWorker as exc:
                row, trace = lost_row(by_key[fut.key], "crashed", f"the Dask worker running it died ({exc})",
                                      float("nan"), self.study.metrics), None
            on_row(row, trace)
            fut.release()

    def close(self) -> None:
        if self.futures:
            self.client.cancel(self.futures)
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
