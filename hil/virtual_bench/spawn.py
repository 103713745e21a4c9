"""Start a virtual bench as a child process and learn its pty path: what ``port = "virtual"`` does.

Why a child process and not a thread: the bench must keep its 2 ms clock while the host process
runs the engine, and a real device is another machine; two processes on 2 cores come closest.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from hil.stand_in import StandInProcess

REPO_ROOT = Path(__file__).resolve().parents[2]


class BenchProcess(StandInProcess):
    """A running virtual bench. ``path``: its pty; ``log_path``: its log (mode changes, faults,
    the final STATS line); ``stop()`` ends it with SIGTERM and returns its exit code."""

    what = "virtual bench"

    def __init__(self, args: list[str], log_path: Path | None = None, startup_timeout: float = 20.0) -> None:
        self.log_path = log_path or Path(tempfile.mkstemp(prefix="virtual_bench_", suffix=".log")[1])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, [env.get("PYTHONPATH")])])
        self._start([sys.executable, "-m", "hil.virtual_bench", *args], startup_timeout, env)


def spawn(log_path: Path | None = None, **options) -> BenchProcess:
    """``spawn(q_u=0.39, drop=0.01, stall_after=1.0)``: each keyword is the CLI option of the same
    name (underscores for dashes; True for a flag, None to omit)."""
    args: list[str] = []
    for key, value in options.items():
        if value is None or value is False:
            continue
        flag = "--" + key.replace("_", "-")
        args += [flag] if value is True else [flag, str(value)]
    return BenchProcess(args, log_path=log_path)
