"""Start a virtual bench as a child process and learn its pty path: what ``port = "virtual"`` does.

Why a child process and not a thread: the bench must keep its 2 ms clock while the host process
runs the engine, and a real device is another machine; two processes on 2 cores come closest.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


try:  # resolved here, in the parent: the child between fork and exec may not import or load libraries
    import ctypes

    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _prctl = None


def _terminate_with_parent() -> None:
    """In the child before exec: PR_SET_PDEATHSIG (1) = SIGTERM, so it ends when the host process dies."""
    if _prctl is not None:
        _prctl(1, int(signal.SIGTERM))


class BenchProcess:
    """A running virtual bench. ``path``: its pty; ``log_path``: its log (mode changes, faults,
    the final STATS line); ``stop()`` ends it with SIGTERM and returns its exit code."""

    def __init__(self, args: list[str], log_path: Path | None = None, startup_timeout: float = 20.0) -> None:
        self.log_path = log_path or Path(tempfile.mkstemp(prefix="virtual_bench_", suffix=".log")[1])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, [env.get("PYTHONPATH")])])
        self._log = open(self.log_path, "w")
        # Its own session: a Ctrl-C in the host's terminal goes to the host's process group only, so
        # the bench (a device, in the stand-in) is still there to receive the host's safe shutdown.
        # And SIGTERM when the host process dies (even by SIGKILL): no bench is left running.
        self.proc = subprocess.Popen([sys.executable, "-m", "hil.virtual_bench", *args], stdout=subprocess.PIPE, stderr=self._log, env=env, text=True,
                                     start_new_session=True, preexec_fn=_terminate_with_parent)
        deadline = time.monotonic() + startup_timeout
        line = ""
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if line or self.proc.poll() is not None:
                break
        if not line.startswith("/"):
            self.stop()
            raise RuntimeError(f"virtual bench did not start (exit {self.proc.returncode}); its log {self.log_path}:\n{self.log_text()}")
        self.path = line.strip()

    def log_text(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self, timeout: float = 5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        if self.proc.stdout:
            self.proc.stdout.close()
        return self.proc.returncode

    def __enter__(self) -> "BenchProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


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
