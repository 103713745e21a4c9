"""Checks of a batch's command line (workers, the Dask address) and of its output folder.

Why before anything starts: ``--workers 0`` was accepted and recorded as such, ``--workers
10000`` started 788 processes and no run in 100 s, a malformed ``--dask`` address and a closed
port ended in tracebacks, and ``--out`` naming a file or a run's folder failed late or mixed the
two records.  Each is a one-paragraph message here, found before the first worker starts.
"""

from __future__ import annotations

import os
from pathlib import Path

from pysim.cosim.folder_kind import refusal_for_study

WORKERS_PER_CPU = 4  # a worker is a process holding the loaded system; more per CPU only waits


class BatchSetupError(ValueError):
    """The batch cannot start as asked; the message names the problem and the fix.  ``exit_code``:
    2 for invalid input (as an invalid study), 1 when the world is at fault (a scheduler not
    reachable) or the output folder cannot take the study, as for the rest of the CLI."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def max_workers() -> int:
    return WORKERS_PER_CPU * (os.cpu_count() or 1)


def check_workers(workers: int, dask: str | None) -> None:
    """``--workers`` is at least 1 and at most WORKERS_PER_CPU per CPU (for local processes)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise BatchSetupError(f"--workers {workers!r}: give at least 1 (the number of worker processes that run cases "
                              "side by side)")
    if (dask is None or dask == "local") and workers > max_workers():
        raise BatchSetupError(f"--workers {workers} is more than {WORKERS_PER_CPU} per CPU on this machine "
                              f"({os.cpu_count()} CPUs: at most {max_workers()}); each worker is a process holding the "
                              "system, and more than that only wait for a CPU; use fewer, or --dask with a cluster")


def check_dask_address(address: str | None) -> None:
    """``--dask`` is "local" or an address distributed can parse, with a scheme it knows."""
    if address is None or address == "local":
        return
    from distributed.comm import registry
    from distributed.comm.addressing import parse_address, parse_host_port

    schemes = sorted(registry.backends)
    try:
        scheme, location = parse_address(address)
        if scheme not in registry.backends:
            raise ValueError(f"unknown scheme {scheme!r}; known: {', '.join(schemes)}")
        if scheme != "inproc":
            parse_host_port(location)
    except ValueError as exc:
        raise BatchSetupError(f"--dask {address!r} is not a scheduler address ({exc}); write 'local' or "
                              "tcp://HOST:PORT, e.g. --dask tcp://127.0.0.1:8786") from None


def check_out_folder(out_dir: Path) -> None:
    """``--out`` is a folder (or can become one) that holds no single run.  Exit code 1, as
    ``pysim run``'s for a folder it refuses: the input is valid, the folder cannot take it."""
    problem = refusal_for_study(out_dir)
    if problem is not None:
        raise BatchSetupError(f"output folder {out_dir}: {problem}", 1)
