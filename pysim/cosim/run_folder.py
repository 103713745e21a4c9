"""Run folders that never mix two runs and always say what happened.

The rules (README "Run folders"):

* ``run.json`` is written when the run starts (status ``running``, pid, host, start time) and
  rewritten when it ends; both writes are atomic (temp file + rename), so it is never torn.
* The folder is locked (``flock`` on ``.pysim.lock``) for the life of the run.  A folder locked
  by a live run is refused, even with ``overwrite``.  The kernel drops the lock when the
  process dies, however it dies, so a ``running`` run.json in an unlocked folder is a run whose
  process died (SIGKILL, power loss): :func:`folder_status` reports it as ``crashed``.
* A folder that already holds a run is refused unless ``overwrite``; ``overwrite`` first
  removes the old run's files (those its run.json lists, and the engine's own names).
* Every problem with the folder itself (a file in its place, no permission, a full disk) is a
  :class:`~pysim.cosim.errors.RunFolderError` with a one-paragraph message.
"""

from __future__ import annotations

import datetime as _dt
import errno
import fcntl
import json
import os
import platform
import shutil
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pysim.cosim.errors import RunFolderError
from pysim.cosim.folder_kind import is_locked, refusal_for_run

RUN_FILE = "run.json"
TRACE_FILE = "trace.csv"
TRACE_PARQUET = "trace.parquet"
SYSTEM_FILE = "system.toml"
EVENTS_FILE = "events.json"
SUMMARY_FILE = "summary.json"
LOCK_FILE = ".pysim.lock"
RESERVE_FILE = ".pysim.reserve"
# Space held for the final run.json while a run goes (a final run.json of Fig. 5 is 1.2 KiB): on a
# full disk the reserve is given back so that run.json can still say "failed: disk full"
# instead of being left "running" and read as "crashed".
RESERVE_BYTES = 16 * 1024
ENGINE_FILES = (RUN_FILE, TRACE_FILE, TRACE_PARQUET, SYSTEM_FILE, EVENTS_FILE, SUMMARY_FILE)
TRACE_PARTS = TRACE_PARQUET + ".parts"  # a killed Parquet run's flushed parts (see pysim.cosim.trace)


def os_problem(exc: OSError) -> str:
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return "the disk is full; free some space or write the run elsewhere"
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "cannot write there (permission denied or read-only file system); choose a folder you can write"
    if exc.errno == errno.ENOTDIR:
        return "a part of the path is a file, not a folder; choose another --out"
    return f"{exc.strerror or exc} ; choose another folder"


def write_text_atomic(path: Path, text: str) -> None:
    """Write a file so that a reader sees the old or the new file, never half of one (and a full
    disk leaves neither half a file nor its temporary file)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, payload: Any) -> None:
    """JSON by :func:`write_text_atomic`."""
    write_text_atomic(path, json.dumps(payload, indent=2, default=str, allow_nan=False) + "\n")


def read_run_record(folder: Path) -> tuple[dict[str, Any] | None, str | None]:
    """(run.json's record, None), (None, what is wrong with the run.json there), or (None, None) without one."""
    path = folder / RUN_FILE
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None, None
    except (OSError, UnicodeDecodeError) as exc:
        return None, f"run.json cannot be read ({exc})"
    try:
        info = json.loads(text)
    except ValueError as exc:
        what = "is empty" if not text.strip() else f"is not valid JSON ({exc}; truncated?)"
        return None, f"run.json {what}"
    if not isinstance(info, dict) or "status" not in info:
        return None, f"run.json holds a JSON {type(info).__name__} without a status, not a run's record"
    return info, None


def _read_run_json(folder: Path) -> dict[str, Any] | None:
    return read_run_record(folder)[0]


def folder_status(folder: str | Path, _lock_held_by_caller: bool = False) -> dict[str, Any] | None:
    """run.json of a folder with ``status`` corrected: a ``running`` run whose lock is free crashed."""
    folder = Path(folder)
    info, problem = read_run_record(folder)
    if problem is not None:
        return {"status": "unknown", "error": f"{problem}; the other files are as the run left them; "
                                              "replace the run with --overwrite, or read its trace directly"}
    if info is None:
        traces = [n for n in (TRACE_FILE, TRACE_PARQUET, TRACE_PARTS) if (folder / n).exists()]
        if traces:
            return {"status": "unknown", "error": f"{', '.join(traces)} without run.json (written by another tool?)"}
        return None
    if info.get("status") == "running" and (_lock_held_by_caller or not is_locked(folder / LOCK_FILE)):
        info = dict(info, status="crashed",
                    error=f"the process (pid {info.get('pid')} on {info.get('host')}) died without finishing the run; "
                          "the trace holds what was flushed before (at most ~1 s of simulated time is lost)")
    return info


class RunFolder:
    """A claimed output folder (see module docstring); use :meth:`claim`."""

    def __init__(self, path: Path, lock_fd: int) -> None:
        self.path = path
        self._lock_fd = lock_fd
        self.files: list[str] = []
        self.started = _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")

    @classmethod
    def claim(cls, path: str | Path, overwrite: bool = False) -> RunFolder:
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise RunFolderError(str(path), "is a file, not a folder; give --out a folder path (it is created if missing)")
        refusal = refusal_for_run(path)
        if refusal is not None:
            raise RunFolderError(str(path), refusal)
        try:
            path.mkdir(parents=True, exist_ok=True)
            fd = os.open(path / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise RunFolderError(str(path), os_problem(exc)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            info = _read_run_json(path) or {}
            raise RunFolderError(str(path), f"is in use by a live run (pid {info.get('pid', '?')} on "
                                            f"{info.get('host', '?')}, started {info.get('started', '?')}); "
                                            "wait for it to end or choose another folder (--overwrite cannot "
                                            "take a folder from a live run)") from None
        folder = cls(path, fd)
        try:
            folder._clear_previous(overwrite)
            folder._reserve()
        except BaseException:
            folder.release()
            raise
        return folder

    def _previous_files(self) -> list[Path]:
        info = _read_run_json(self.path) or {}
        listed = info.get("files") if isinstance(info.get("files"), list) else []
        names = set(ENGINE_FILES) | {n for n in listed if isinstance(n, str) and n and "/" not in n and n not in (".", "..")}
        return [self.path / n for n in sorted(names) if (self.path / n).is_file()] + \
            [p for p in [self.path / TRACE_PARTS] if p.is_dir()]

    def _clear_previous(self, overwrite: bool) -> None:
        old = self._previous_files()
        if not old:
            return
        if not overwrite:
            info = folder_status(self.path, _lock_held_by_caller=True) or {}
            what = f"status {info.get('status', 'unknown')}"
            if info.get("started"):
                what += f", started {info['started']}"
            raise RunFolderError(str(self.path), f"already holds a run ({what}: {', '.join(p.name for p in old)}); "
                                                 "use --overwrite to replace it (overwrite=True in Python), "
                                                 "or choose another folder")
        for p in old:
            try:
                shutil.rmtree(p) if p.is_dir() else p.unlink()
            except OSError as exc:
                raise RunFolderError(str(self.path), f"cannot remove the old run's {p.name}: {os_problem(exc)}") from None

    def _reserve(self) -> None:
        """Hold RESERVE_BYTES for the final run.json (see RESERVE_BYTES); a disk too full even for
        that is refused now, before the run, with the same message as any full disk."""
        reserve = self.path / RESERVE_FILE
        try:
            with reserve.open("wb") as f:
                f.write(bytes(RESERVE_BYTES))
        except OSError as exc:
            reserve.unlink(missing_ok=True)
            raise RunFolderError(str(self.path), os_problem(exc)) from None

    def give_back_reserve(self) -> None:
        (self.path / RESERVE_FILE).unlink(missing_ok=True)

    def write_run_json(self, info: dict[str, Any]) -> None:
        """Write run.json atomically; on a full disk, once more after giving back the reserve."""
        payload = {"kind": "run", "pid": os.getpid(), "host": platform.node(), "started": self.started, **info,
                   "files": sorted(set(self.files) | {RUN_FILE})}
        for attempt in (1, 2):
            try:
                write_json_atomic(self.path / RUN_FILE, payload)
                return
            except OSError as exc:
                if attempt == 1 and exc.errno in (errno.ENOSPC, errno.EDQUOT) and (self.path / RESERVE_FILE).exists():
                    self.give_back_reserve()
                    continue
                raise RunFolderError(str(self.path), os_problem(exc)) from None

    def add_files(self, names: Iterable[str]) -> None:
        for n in names:
            if n not in self.files:
                self.files.append(n)

    def release(self) -> None:
        if self._lock_fd >= 0:
            self.give_back_reserve()
            try:
                fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            finally:
                os.close(self._lock_fd)
                self._lock_fd = -1
