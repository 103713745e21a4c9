"""Build the FMUs only when an input changed: a stamp in the output folder holds a hash of everything a
build reads, and the files it wrote.

Why a hash and not modification times: a checkout, a ``git stash`` or a copied tree resets mtimes, and
the build's inputs include things with no file of their own here (the pinned pymoca, CasADi and fmpy,
whose FMI headers are compiled in; the C compiler). Why the stamp lists the FMUs with their size and
mtime: a build that stopped half-way, an FMU deleted or rebuilt by hand since, must not pass for the
build the hash describes. The stamp is removed before a build starts and written, atomically, only
after its last FMU, so an interrupted build is never trusted.

The exporter's inputs are taken by folder (every file of the Modelica package, every ``.py``, ``.c``
and ``.h`` of ``fmus/``), so a new exporter module or C file is covered without being listed here.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import tempfile
from pathlib import Path

import casadi
import fmpy
import pymoca

from .build import DEFAULT_FMI_VERSIONS, OUT_DIR, PACKAGE_DIR, BuildResult, build, c_compiler, parse_fmi_versions

FMUS_DIR = Path(__file__).resolve().parent
STAMP = ".source-hash"
CODE_SUFFIXES = (".py", ".c", ".h")


def _files(folder: Path, suffixes: tuple[str, ...] | None) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                  and (suffixes is None or p.suffix in suffixes))


def _compiler_identity() -> str:
    """The compiler's path and the first line of its ``--version`` (a new gcc may compile differently)."""
    cc = c_compiler()
    proc = subprocess.run([cc, "--version"], capture_output=True, text=True)
    return f"{cc}: {proc.stdout.splitlines()[0] if proc.stdout else proc.stderr.strip()}"


def source_hash(package_dir: Path = PACKAGE_DIR, code_dir: Path = FMUS_DIR) -> str:
    """SHA-256 of what a build of ``package_dir`` reads: the package's files, the exporter's code and C
    layer (``code_dir``), the versions of the tools it runs, the compiler and the platform."""
    h = hashlib.sha256()
    tools = {"pymoca": pymoca.__version__, "casadi": casadi.__version__, "fmpy": fmpy.__version__,
             "python": platform.python_version(), "platform": fmpy.platform, "cc": _compiler_identity()}
    h.update(json.dumps(tools, sort_keys=True).encode())
    for label, folder, suffixes in (("package", Path(package_dir), None), ("exporter", Path(code_dir), CODE_SUFFIXES)):
        for path in _files(folder, suffixes):
            data = path.read_bytes()
            h.update(f"{label}/{path.relative_to(folder).as_posix()}\0{len(data)}\0".encode())
            h.update(data)
    return h.hexdigest()


def _stamp_of(fmu: Path) -> list[int]:
    st = fmu.stat()
    return [st.st_size, st.st_mtime_ns]


def _options(options: dict) -> str:
    """The build's other options (e.g. which FMI versions) as the stamp keeps them: "2,3", (2, 3)
    and "2.0,3" are one build, and no versions given is the exporter's default."""
    options = {**options, "fmi_versions": list(parse_fmi_versions(options.get("fmi_versions", DEFAULT_FMI_VERSIONS)))}
    return json.dumps(options, sort_keys=True, default=repr)


def _read_stamp(out_dir: Path) -> dict | None:
    try:
        return json.loads((out_dir / STAMP).read_text())
    except (OSError, ValueError):
        return None


def is_fresh(out_dir: Path, digest: str, models: list[str] | None, options: dict | None = None) -> bool:
    """Whether ``out_dir`` holds a complete build of ``digest``, with the same ``options``, of
    ``models`` (None: every model) or more, each FMU as that build wrote it."""
    stamp = _read_stamp(out_dir)
    if (not isinstance(stamp, dict) or stamp.get("hash") != digest or stamp.get("options") != _options(options or {})
            or not isinstance(stamp.get("fmus"), dict) or not isinstance(stamp.get("models"), list)):
        return False
    if models is None and not stamp.get("all_models"):
        return False
    if models is not None and not set(models) <= set(stamp["models"]):
        return False
    for relative, recorded in stamp["fmus"].items():
        fmu = out_dir / relative
        if not fmu.is_file() or _stamp_of(fmu) != recorded:
            return False
    return True


def _write_stamp(out_dir: Path, digest: str, results: list[BuildResult], all_models: bool, options: dict) -> None:
    # FMUs by their path under out_dir: one model may have several (one per FMI version)
    stamp = {"hash": digest, "options": _options(options), "all_models": all_models,
             "models": sorted({r.model for r in results}),
             "fmus": {r.path.resolve().relative_to(out_dir.resolve()).as_posix(): _stamp_of(r.path) for r in results}}
    fd, partial = tempfile.mkstemp(prefix=f"{STAMP}.", suffix=".partial", dir=out_dir)
    with os.fdopen(fd, "w") as fh:
        json.dump(stamp, fh, indent=1)
    Path(partial).replace(out_dir / STAMP)


def build_if_stale(models: list[str] | None = None, out_dir: Path = OUT_DIR, package_dir: Path = PACKAGE_DIR,
                   **options) -> list[BuildResult]:
    """Build as ``fmus.build.build(models, out_dir, package_dir, **options)`` does, unless ``out_dir``
    already holds a complete build of the same inputs (``source_hash``) and options: then build
    nothing and return ``[]``."""
    out_dir = Path(out_dir)
    digest = source_hash(package_dir)
    if is_fresh(out_dir, digest, models, options):
        return []
    (out_dir / STAMP).unlink(missing_ok=True)  # from here until the last FMU, the folder is not a build of anything
    results = build(models, out_dir, package_dir, **options)
    _write_stamp(out_dir, digest, results, models is None, options)
    return results

