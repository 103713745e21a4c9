"""A stand-in device (the virtual bench, the emulated firmware) as a child process behind a pty.

Why one class for both: the host meets either the same way (a pty path on the child's first
stdout line, a log file, SIGTERM to stop), and the rules that keep a session safe are the same:
the child runs in its own session, so a Ctrl-C in the host's terminal reaches only the host and
the device is still there to receive the host's safe shutdown; and it gets SIGTERM when the host
process dies (even by SIGKILL), so no device is left running.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path
from typing import IO

try:  # resolved here, in the parent: the child between fork and exec may not import or load libraries
    import ctypes

    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _prctl = None


def log_records(log: str, kind: str = "STATS") -> list[dict]:
    """Every ``KIND {json}`` record a stand-in logged, oldest first: STATS as it exits, PROFILE before
    it (the emulator's ``--profile``). A record cut short (a child killed as it wrote) is skipped, as
    a log is read while or after its child ends.

    Why one reader: the bridge, the benchmarks, the tests' retry and the profiler all read these lines."""
    found = []
    for line in log.splitlines():
        _, sep, body = line.partition(f" {kind} {{")
        if sep:
            try:
                found.append(json.loads("{" + body))
            except ValueError:
                continue
    return found


def last_stats(log: str) -> dict | None:
    """The STATS record a stand-in logged as it exited last (a log may hold one per run of it), or None."""
    records = log_records(log)
    return records[-1] if records else None


def clock_lateness(stats: dict) -> tuple[float, int] | None:
    """How late a stand-in's own clock ran [ms], and how often it gave up a deadline, from the STATS
    line it logs on exit: the virtual bench's pacer woke that late (``period_error.max_us``; its
    overruns), or the emulator fell that far behind real time (``lag_max_ms``; its slips). Both run
    at SCHED_FIFO above the host, so a late clock means the machine did not run them on time: it
    stopped, or it is too slow for the emulator."""
    if "period_error" in stats and "max_us" in stats["period_error"]:
        return stats["period_error"]["max_us"] / 1e3, int(stats["period_error"].get("overruns", 0))
    if "lag_max_ms" in stats:
        return float(stats["lag_max_ms"]), int(stats.get("slips", 0))
    return None


def terminate_with_parent() -> None:
    """In the child before exec: PR_SET_PDEATHSIG (1) = SIGTERM, so it ends when the host process dies."""
    if _prctl is not None:
        _prctl(1, int(signal.SIGTERM))


class StandInStartError(RuntimeError):
    """The stand-in exited (or printed no pty path) before it was ready; ``exit_code`` and ``log``
    (its whole log text) let a caller whose log file is temporary keep the log and say why."""

    def __init__(self, message: str, exit_code: int | None, log: str) -> None:
        super().__init__(message)
        self.exit_code = exit_code
        self.log = log


class StandInProcess:
    """A running stand-in. ``path``: its pty; ``log_path``: its log; ``stop()`` ends it with SIGTERM."""

    what = "stand-in device"
    log_path: Path
    proc: subprocess.Popen | None = None
    path: str = ""
    _log: IO[str] | None = None

    def _start(self, cmd: list[str], startup_timeout: float, env: dict[str, str] | None = None) -> None:
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self._log, env=env, text=True,
                                     start_new_session=True, preexec_fn=terminate_with_parent)
        deadline = time.monotonic() + startup_timeout
        line = ""
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if line or self.proc.poll() is not None:
                break
        if not line.startswith("/"):
            self.stop()
            log = self.log_text()
            raise StandInStartError(f"{self.what} did not start (exit {self.proc.returncode}); its log "
                                    f"{self.log_path}:\n{log}", self.proc.returncode, log)
        self.path = line.strip()

    def log_text(self) -> str:
        if self._log is not None and not self._log.closed:
            self._log.flush()
        return self.log_path.read_text() if self.log_path.exists() else ""

    def stop(self, timeout: float = 5.0) -> int | None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._log is not None:
            self._log.close()
        if self.proc is not None and self.proc.stdout:
            self.proc.stdout.close()
        return self.proc.returncode if self.proc is not None else None

    def __enter__(self) -> StandInProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
