"""The journal: every finished run appended as one JSON line the moment it is known.

Why a JSON-lines journal and not a growing Parquet file: a Parquet file is only
readable once its footer is written, so a SIGKILL would lose everything; a
line-per-run file loses at most the line being written (a torn last line is
ignored on resume).  JSON floats are written with ``repr`` and read back
bit-exactly, so a resumed batch produces the same table as an uninterrupted
one.  ``--resume`` reads it, skips the finished runs, and appends the rest.

Each line goes out with ``os.write`` on a descriptor of its own; if the disk fills midway the
file is cut back to the last whole line (``ftruncate`` needs no free space), so even a full
disk leaves no torn line, and a torn line left by a SIGKILL is cut off the same way on resume
(never by rewriting the file, which a full disk would turn into an empty one).

What ``--resume`` refuses, each with the fix: a file that is not a journal (random bytes, no
header), a header of another study (see :meth:`~pysim.batch.study.Study.fingerprint`), a line
in the middle that is not a run's JSON, and a run index outside the study.  An empty journal
(a parent killed between creating it and writing its header) is a batch with no run done.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from pysim.cosim.folder_kind import JOURNAL_FILE

FORMAT = 1


class JournalError(ValueError):
    """The output folder's journal does not fit this batch; the message says what to do."""


class JournalWriteError(OSError):
    """Appending to the journal failed (disk full, ...); the file still ends with a whole line."""


def read_journal(path: Path, runs: int | None = None) -> tuple[dict[str, Any], dict[int, dict[str, Any]], int]:
    """(header, rows by run, byte length of the whole lines) of a journal; raises JournalError.

    ``runs``: the study's run count, to refuse rows of runs it does not have."""
    data = path.read_bytes()
    if not data:
        return {}, {}, 0
    fix = f"remove {path.name} (or the folder) to start the batch afresh, or choose another --out"
    lines = data.split(b"\n")
    if len(lines) == 1 and data.startswith(b'{"journal"'):
        return {}, {}, 0  # the header itself torn: a parent killed as it began
    head = _json_line(lines[0])
    if not isinstance(head, dict) or "journal" not in head:
        raise JournalError(f"{path} is not a pysim batch journal (its first line is not the journal's header but "
                           f"{_shown(lines[0])}); {fix}")
    rows: dict[int, dict[str, Any]] = {}
    good = len(lines[0]) + 1
    for i, line in enumerate(lines[1:-1], start=2):  # lines[-1]: b"" or the torn last line of a killed parent
        row = _json_line(line)
        if not isinstance(row, dict):
            raise JournalError(f"{path}: line {i} is not a run's record (not a torn last line: the journal was edited "
                               f"or damaged): {_shown(line)}; {fix}")
        run = row.get("run")
        if isinstance(run, bool) or not isinstance(run, int) or run < 0 or (runs is not None and run >= runs):
            have = f"runs 0..{runs - 1}" if runs is not None else "non-negative run indices"
            raise JournalError(f"{path}: line {i} records run {run!r}, but the study has {have} (the journal was "
                               f"edited or belongs to another study); {fix}")
        rows[run] = row
        good += len(line) + 1
    return head, rows, min(good, len(data))


def _shown(line: bytes) -> str:
    """A line as a message may quote it: its start if it is text, else what it is."""
    try:
        text = line.decode()
    except UnicodeDecodeError:
        return f"{len(line)} bytes that are not text"
    return repr(text[:60] + ("..." if len(text) > 60 else ""))


def _json_line(line: bytes) -> Any:
    try:
        return json.loads(line.decode())
    except (UnicodeDecodeError, ValueError):
        return None


class Journal:
    """Append-only record of finished runs (see module docstring)."""

    def __init__(self, out_dir: Path, fingerprint: str, resume: bool, runs: int | None = None,
                 study_file: str | None = None, accepted: tuple[str, ...] = ()) -> None:
        """``accepted``: fingerprints besides ``fingerprint`` that name the same study (an older
        pysim's; see :meth:`~pysim.batch.study.Study.legacy_fingerprint`)."""
        self.path = Path(out_dir) / JOURNAL_FILE
        self.rows: dict[int, dict[str, Any]] = {}
        self.fingerprint = fingerprint
        self.runs = runs
        self.study_file = study_file
        self.was_empty = False
        self.began = False
        if self.path.exists():
            if not resume:
                raise JournalError(
                    f"{out_dir} already holds a batch ({JOURNAL_FILE}); pass --resume to continue it, "
                    "or choose another --out")
            self._read((fingerprint, *accepted))
        elif resume and not Path(out_dir).exists():
            raise JournalError(f"--resume: {out_dir} does not exist; run without --resume to start the batch")
        self._fd = -1

    def begin(self) -> None:
        """Create the file (once every check has passed, so a rejected study leaves no journal)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        self.began = True
        if not os.fstat(self._fd).st_size:
            self._write({"journal": FORMAT, "kind": "study", "study": self.fingerprint, "runs": self.runs,
                         "study_file": self.study_file})

    def _read(self, fingerprints: tuple[str, ...]) -> None:
        try:
            head, rows, good = read_journal(self.path, self.runs)
        except OSError as exc:
            raise JournalError(f"{self.path} cannot be read ({exc.strerror}); check the folder's permissions") from None
        if not head:
            self.was_empty = True
            if good < self.path.stat().st_size:
                os.truncate(self.path, good)
            return
        if head.get("study") not in fingerprints:
            raise JournalError(
                f"{self.path} belongs to a different study (or a different --runs, or an edited base system): "
                f"journal {head.get('study')!r}, this batch {self.fingerprint!r}; resume with the same study file "
                "and --runs, or choose another --out")
        self.fingerprint = head["study"]  # appends continue the journal as it began
        self.rows = rows
        if good < self.path.stat().st_size:  # cut the torn line so appends start on a fresh line
            os.truncate(self.path, good)

    def _write(self, obj: dict[str, Any]) -> None:
        assert self._fd >= 0, "begin() first"
        payload = memoryview((json.dumps(obj, allow_nan=True) + "\n").encode())
        size = os.fstat(self._fd).st_size
        try:
            while payload:
                payload = payload[os.write(self._fd, payload):]
        except OSError as exc:
            os.ftruncate(self._fd, size)
            raise JournalWriteError(exc.errno, f"cannot append to {self.path}: {exc.strerror}") from None

    def record(self, row: dict[str, Any]) -> None:
        self._write(row)
        self.rows[int(row["run"])] = row

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
