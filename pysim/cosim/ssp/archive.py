"""Where an SSP's files are: an unpacked folder as it is, a ``.ssp`` archive unpacked once.

Why a cache keyed by the archive's content: the FMUs inside are loaded by path, for as long as
the run (and its ``system.toml``) refers to them, and a batch loads the same archive in every
worker; unpacking once per content into a folder of its own, renamed into place when complete,
gives every process the same files without a race and without unpacking twice.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

SSD_NAME = "SystemStructure.ssd"
CACHE_ENV = "PYSIM_SSP_CACHE"


def is_ssp(path: Path) -> bool:
    """An ``.ssp`` archive, an ``.ssd`` file, or a folder holding a SystemStructure.ssd."""
    return path.suffix.lower() in (".ssp", ".ssd") or (path.is_dir() and (path / SSD_NAME).is_file())


def cache_root() -> Path:
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path(tempfile.gettempdir()) / "pysim-ssp"


def ssd_file(path: Path) -> Path:
    """The SystemStructure.ssd to read for ``path`` (archive unpacked first); raises ValueError."""
    if path.is_dir():
        ssd = path / SSD_NAME
        if not ssd.is_file():
            raise ValueError(f"folder has no {SSD_NAME} (an unpacked SSP has it at its top)")
        return ssd
    if not path.is_file():
        raise ValueError("file not found")
    if path.suffix.lower() == ".ssd":
        return path
    if not zipfile.is_zipfile(path):
        raise ValueError("not an SSP archive (an .ssp is a zip file with SystemStructure.ssd at its top)")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:20]
    folder = cache_root() / digest
    if not (folder / SSD_NAME).is_file():
        _unpack(path, folder)
    return folder / SSD_NAME


def _unpack(path: Path, folder: Path) -> None:
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        if SSD_NAME not in names:
            raise ValueError(f"the archive has no {SSD_NAME} at its top; it holds: {', '.join(names[:10])}")
        for name in names:
            if name.startswith("/") or ".." in Path(name).parts:
                raise ValueError(f"the archive's entry '{name}' points outside the archive; refusing to unpack it")
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=folder.name + ".", dir=folder.parent))
        try:
            zf.extractall(tmp)
            try:
                tmp.rename(folder)
            except OSError:  # another process was quicker: its copy is the same content
                if not (folder / SSD_NAME).is_file():
                    raise
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
