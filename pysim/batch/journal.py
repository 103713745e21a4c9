"""The journal: every finished run appended as one JSON line the moment it is known.

Why a JSON-lines journal and not a growing Parquet file: a Parquet file is only
readable once its footer is written, so a SIGKILL would lose everything; a
line-per-run file loses at most the line being written (a torn last line is
ignored on resume).  JSON floats are written with ``repr`` and read back
bit-exactly, so a resumed batch produces the same table as an uninterrupted
one.  ``--resume`` reads it, skips the finished runs, and appends the rest.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TextIO

JOURNAL_FILE = "journal.jsonl"
FORMAT = 1


class JournalError(ValueError):
    """The output folder's journal does not fit this batch; the message says what to do."""


class Journal:
    """Append-only record of finished runs (see module docstring)."""

    def __init__(self, out_dir: Path, fingerprint: str, resume: bool) -> None:
        self.path = Path(out_dir) / JOURNAL_FILE
        self.rows: dict[int, dict[str, Any]] = {}
        if self.path.exists():
            if not resume:
                raise JournalError(
                    f"{out_dir} already holds a batch ({JOURNAL_FILE}); pass --resume to continue it, "
                    "or choose another --out")
            self._read(fingerprint)
        elif resume and not Path(out_dir).exists():
            raise JournalError(f"--resume: {out_dir} does not exist; run without --resume to start the batch")
        self.fingerprint = fingerprint
        self._f: TextIO | None = None

    def begin(self) -> None:
        """Create the file (once every check has passed, so a rejected study leaves no journal)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = self.path.open("a")
        if not self.path.stat().st_size:
            self._write({"journal": FORMAT, "study": self.fingerprint})

    def _read(self, fingerprint: str) -> None:
        lines = self.path.read_text().splitlines()
        try:
            head = json.loads(lines[0]) if lines else {}
        except json.JSONDecodeError:
            head = {}
        if head.get("study") != fingerprint:
            raise JournalError(
                f"{self.path} belongs to a different study (or a different --runs, or an edited base system): "
                f"journal {head.get('study')!r}, this batch {fingerprint!r}; resume with the same study file "
                "and --runs, or choose another --out")
        good = 1
        for i, line in enumerate(lines[1:], start=1):
            try:
                row = json.loads(line)
            except json.JSONDecodeError:  # torn last line of a killed parent
                if i != len(lines) - 1:
                    raise JournalError(f"{self.path}: line {i + 1} is not JSON (not a torn last line); "
                                       "the journal was edited") from None
                continue
            self.rows[int(row["run"])] = row
            good = i + 1
        if good < len(lines):  # drop the torn line so appends start on a fresh line
            self.path.write_text("\n".join(lines[:good]) + "\n")

    def _write(self, obj: dict[str, Any]) -> None:
        assert self._f is not None, "begin() first"
        self._f.write(json.dumps(obj, allow_nan=True) + "\n")
        self._f.flush()

    def record(self, row: dict[str, Any]) -> None:
        self.rows[int(row["run"])] = row
        self._write(row)

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
