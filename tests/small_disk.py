"""A real small file system for the full-disk tests: a tmpfs mounted for one test, unmounted after.

Why a real one: a full disk shows its damage (a torn line, a run.json that cannot be written,
a temporary file left behind) only on a real file system running out of space.  Mounting needs
root (CI and these machines run as root); elsewhere the tests are skipped with the reason.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest


@contextmanager
def small_disk(path: Path, size: str = "200k", options: str = "") -> Iterator[Path]:
    """``path`` as a tmpfs of ``size`` for the duration of the block (pytest.skip without root)."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("needs root to mount a small tmpfs (CI and these machines run as root)")
    path.mkdir(parents=True, exist_ok=True)
    opts = f"size={size}" + (f",{options}" if options else "")
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def fill(disk: Path, leave_bytes: int) -> Path:
    """Fill ``disk`` with a file until about ``leave_bytes`` are free; returns the filler file."""
    filler = disk / "filler"
    free = shutil.disk_usage(disk).free
    with filler.open("wb") as f:
        f.write(bytes(max(0, free - leave_bytes)))
    return filler
