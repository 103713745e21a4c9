"""``pysim status STUDYFOLDER``: a study's progress, read from its journal.

Why from the journal and not study.json: study.json is written when a batch ends, so after a
SIGKILL of the parent, a full disk or while the batch still runs, only the journal knows which
runs are done.  A batch holds a lock on its folder while it runs (the kernel drops it when the
process dies), which tells a running batch from one that stopped.  ``resumable`` says whether
``pysim batch STUDY --out DIR --resume`` would continue it: its journal reads, and the study
file it names still has the meaning the journal was begun with.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

from pysim.batch.journal import JournalError, read_journal
from pysim.cosim.folder_kind import JOURNAL_FILE, RESULTS_FILE, STUDY_JSON, is_locked


def _study_json(folder: Path) -> tuple[dict[str, Any], str | None]:
    path = folder / STUDY_JSON
    if not path.exists():
        return {}, None
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return {}, f"study.json cannot be read ({type(exc).__name__}: {exc})"
    return (info, None) if isinstance(info, dict) else ({}, "study.json is not a JSON object")


def study_status(folder: str | Path) -> dict[str, Any]:
    """The progress of the study in ``folder`` (see module docstring), as a JSON-ready dict."""
    folder = Path(folder)
    info, problem = _study_json(folder)
    head: dict[str, Any] = {}
    rows: dict[int, dict[str, Any]] = {}
    journal = folder / JOURNAL_FILE
    if journal.exists():
        try:
            head, rows, _ = read_journal(journal)
        except (JournalError, OSError) as exc:
            problem = str(exc)
    runs = info.get("runs") or head.get("runs")
    study_file = info.get("study_file") or head.get("study_file")
    counts = Counter(str(r.get("status")) for r in rows.values())
    out: dict[str, Any] = {"kind": "study", "study_file": study_file, "runs": runs, "recorded": len(rows),
                           **{k: counts.get(k, 0) for k in ("completed", "failed", "crashed", "timeout")}}
    out["to_go"] = runs - len(rows) if isinstance(runs, int) else None
    if is_locked(folder):
        out["status"] = "running"
    elif isinstance(runs, int) and len(rows) >= runs and (folder / RESULTS_FILE).exists():
        out["status"] = "finished"
    elif info.get("status") == "interrupted":
        out["status"] = "interrupted"
    else:
        out["status"] = "stopped"  # a parent killed, a full disk: no study.json says how it ended
    out["resumable"], out["why"] = _resumable(head, study_file, runs, problem, journal.exists())
    if out["resumable"] and out["status"] != "finished" and study_file:
        out["resume_with"] = f"python -m pysim batch {study_file} --out {folder} --resume"
    return out


def _resumable(head: dict[str, Any], study_file: str | None, runs: Any, problem: str | None,
               has_journal: bool) -> tuple[bool, str]:
    if problem:
        return False, problem
    if not has_journal:
        return False, f"no {JOURNAL_FILE}: nothing to resume from"
    if not head and not study_file:
        return True, ("its journal is empty (the batch stopped before recording a run); --resume with the study "
                      "file starts it from run 0")
    if not study_file or not Path(study_file).is_file():
        return False, f"the study file {study_file!r} the journal names is not there; --resume needs the same study"
    from pysim.batch.study import StudyError, parse_study

    try:
        study = parse_study(study_file, runs if isinstance(runs, int) else None)
    except StudyError as exc:
        return False, f"the study file no longer parses: {exc}"
    if head and head.get("study") not in (study.fingerprint(), study.legacy_fingerprint()):
        return False, (f"{study_file} (or its base system) has changed its meaning since the journal began; resume "
                       "with the study as it was, or start afresh in another folder")
    return True, "its journal reads and the study file still means what it did"
