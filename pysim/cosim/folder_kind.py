"""What an output folder holds: one run, one batch study, both, or nothing yet.

Why: a run folder and a study folder are two different records (``run.json`` and a trace; a
journal, ``results.parquet`` and ``study.json``), and writing one into the other gave folders
that no command could read right (``pysim status`` called a study folder with a run beside it
"completed").  Every command that writes or reads a folder first asks :func:`folder_kind` and
refuses the other kind by name, with the fix.

The kind is read from the files themselves, so folders written before the kind was recorded
are recognised too; ``run.json`` and ``study.json`` also carry ``"kind"`` for other tools.
The study's file names live here rather than in :mod:`pysim.batch` because the engine must be
able to refuse a study folder without importing the batch package.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

RUN_MARKERS = ("run.json", "trace.csv", "trace.parquet", "trace.parquet.parts")
JOURNAL_FILE, STUDY_JSON, RESULTS_FILE = "journal.jsonl", "study.json", "results.parquet"  # a study's records
STUDY_MARKERS = (JOURNAL_FILE, STUDY_JSON, RESULTS_FILE)
RUN, STUDY, MIXED = "run", "study", "mixed"


def markers(folder: str | Path) -> tuple[list[str], list[str]]:
    """The run files and the study files present in ``folder`` (empty lists for a missing folder)."""
    folder = Path(folder)
    if not folder.is_dir():
        return [], []
    return ([n for n in RUN_MARKERS if (folder / n).exists()],
            [n for n in STUDY_MARKERS if (folder / n).exists()])


def folder_kind(folder: str | Path) -> str | None:
    """``"run"``, ``"study"``, ``"mixed"`` (both: written by a pysim that did not check), or None."""
    run, study = markers(folder)
    if run and study:
        return MIXED
    return RUN if run else STUDY if study else None


def mixed_problem(folder: str | Path) -> str:
    """The one-paragraph description of a folder holding both kinds."""
    run, study = markers(folder)
    return (f"holds both a run ({', '.join(run)}) and a batch study ({', '.join(study)}), written by an older pysim "
            "that did not tell them apart; move the run's files or the study's files into a folder of their own")


def refusal_for_run(folder: str | Path) -> str | None:
    """Why a single run cannot be written into ``folder`` (None: it can, as far as its kind goes)."""
    kind = folder_kind(folder)
    if kind == MIXED:
        return mixed_problem(folder)
    if kind == STUDY:
        return (f"holds a batch study ({', '.join(markers(folder)[1])}), not a run; a run written beside it would mix "
                "the two (--overwrite replaces a run, never a study); choose another --out, or see the study with "
                f"`pysim status {folder}`")
    return None


def refusal_for_study(folder: str | Path) -> str | None:
    """Why a batch study cannot be written into ``folder`` (None: it can, as far as its kind goes)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        return "is a file, not a folder; give --out a folder path (it is created if missing)"
    kind = folder_kind(folder)
    if kind == MIXED:
        return mixed_problem(folder)
    if kind == RUN:
        return (f"holds a single run ({', '.join(markers(folder)[0])}), not a batch study; a study written beside it "
                f"would mix the two; choose another --out (see the run with `pysim status {folder}`)")
    return None


def lock_directory(folder: Path) -> int | None:
    """Hold an exclusive ``flock`` on the folder itself (no file is created); None if another
    process holds it.  The kernel drops it when the process dies, however it dies."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def is_locked(path: Path) -> bool:
    """Whether a live process holds an exclusive ``flock`` on ``path``, a folder
    (:func:`lock_directory`) or a file (a run's lock file); a missing path is not locked."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


def unlock_directory(fd: int) -> None:
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)
