"""The FMU component loader: where an FMU file is (``${FMU_DIR}``), its modelDescription.xml
(read once per file version, and said in a line when it cannot be read), its kind (FMI version
and interface), binaries, roles, starts, parameters, start values and declared feedthrough."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from fmpy.model_description import ModelDescription, read_model_description

from pysim.cosim import feedthrough
from pysim.cosim.fmu_binary import binary_problems
from pysim.cosim.fmu_kinds import TABLE_KEYS as FMU_TABLE_KEYS
from pysim.cosim.fmu_kinds import UnsupportedFMU, fmu_kind
from pysim.cosim.load.context import Context
from pysim.cosim.load.typed import roles_of, typed
from pysim.cosim.spec import FMUSpec
from pysim.cosim.starts import parse_starts, written_directly

REPO_ROOT = Path(__file__).resolve().parents[3]
FMU_DIR_PLACEHOLDER = "${FMU_DIR}"
FMU_DIR_ENV = "PYSIM_FMU_DIR"

KEYS = {"fmu", "parameters", "start", "roles", "starts", "feedthrough"} | FMU_TABLE_KEYS


def default_fmu_dir() -> Path:
    """Where ``${FMU_DIR}`` points: ``$PYSIM_FMU_DIR`` or ``<repo>/build/fmus``."""
    env = os.environ.get(FMU_DIR_ENV)
    return Path(env) if env else REPO_ROOT / "build" / "fmus"


def unreadable_model_description(path: Path, exc: Exception) -> str:
    """Why an FMU's modelDescription.xml could not be read, in a line or three.

    fmpy's schema validation lists every element that breaks the schema of the version the file
    declares; for a file whose fmiVersion was edited, or an FMU damaged on the way, that is a
    screenful saying one thing: the file does not match the version it claims."""
    from fmpy.model_description import ValidationError

    if isinstance(exc, ValidationError):
        problems = [str(p).strip() for p in getattr(exc, "problems", [])] or [str(exc)]
        version = _declared_version(path)
        shown = "; ".join(problems[:2]) + (f"; and {len(problems) - 2} more" if len(problems) > 2 else "")
        return (f"{path.name}'s modelDescription.xml does not follow the FMI {version} schema it declares "
                f"({len(problems)} problem{'s' if len(problems) != 1 else ''}: {shown}); the FMU was damaged or edited "
                "by hand: export it again from its tool")
    return (f"cannot read modelDescription.xml of {path}: {type(exc).__name__}: {exc} "
            "(is it an FMU, i.e. a zip file with a modelDescription.xml?)")


def _declared_version(path: Path) -> str:
    """The fmiVersion attribute as written in the FMU's modelDescription.xml, or '?'."""
    import re
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            head = zf.read("modelDescription.xml")[:4096].decode("utf-8", "replace")
    except (OSError, KeyError, zipfile.BadZipFile):
        return "?"
    found = re.search(r'fmiVersion\s*=\s*"([^"]*)"', head)
    return found.group(1) if found else "?"


_md_cache: dict[tuple[Path, int, int], ModelDescription] = {}


def model_description(path: Path) -> ModelDescription:
    """modelDescription.xml, parsed once per file version (a batch loads the same system often)."""
    stat = path.stat()
    key = (path, stat.st_size, stat.st_mtime_ns)
    md = _md_cache.get(key)
    if md is None:
        md = _md_cache[key] = read_model_description(str(path))
    return md


def fmu_path(ctx: Context, ref: str) -> Path:
    """An ``fmu = "..."`` (or interface) reference as an absolute path: ``${FMU_DIR}/...``, or
    relative to the system file."""
    if ref.startswith(FMU_DIR_PLACEHOLDER):
        return (ctx.fmu_dir / ref[len(FMU_DIR_PLACEHOLDER):].lstrip("/\\")).resolve()
    p = Path(ref).expanduser()
    return (p if p.is_absolute() else ctx.base_dir / p).resolve()


def model_description_of(ctx: Context, name: str, table: dict[str, Any], quiet: bool = False) -> ModelDescription | None:
    """The model description of component ``name``'s FMU, or a problem noted (none if ``quiet``:
    override routing asks before the component is loaded, which reports it)."""
    ref = table.get("fmu")
    if not isinstance(ref, str):
        if not quiet:
            ctx.problems.append(f"components.{name}.fmu must be a path string")
        return None
    path = fmu_path(ctx, ref)
    if not path.is_file():
        if not quiet:
            hint = " (build the project's FMUs with: python -m fmus build)" if ref.startswith(FMU_DIR_PLACEHOLDER) else ""
            what = "is a folder, not an .fmu file" if path.is_dir() else "FMU file not found"
            ctx.problems.append(f"component '{name}': {what}: {path}{hint}")
        return None
    try:
        return model_description(path)
    except Exception as exc:
        if not quiet:
            ctx.problems.append(f"component '{name}': {unreadable_model_description(path, exc)}")
        return None


def load(ctx: Context, name: str, table: dict[str, Any]) -> None:
    """``[components.name] fmu = "..."``: checked, and added to the context if sound."""
    ctx.unknown_keys(name, table, KEYS, "an FMU", {"inputs": " (constant inputs of an FMU are 'start' values)"})
    md = model_description_of(ctx, name, table)
    if md is None:
        return
    path = fmu_path(ctx, table["fmu"])
    try:
        kind = fmu_kind(md, table, path.name)
    except UnsupportedFMU as exc:
        ctx.problems.append(f"component '{name}': {exc}")
        return
    binary = binary_problems(path, md, model_exchange=kind.interface == "ModelExchange")
    if binary:
        ctx.problems += [f"component '{name}': {p}" for p in binary]
        return
    variables = kind.interface_of(md)
    roles = roles_of(ctx, name, table, variables, path.name)
    spec = FMUSpec(name, variables, roles, path=path, md=md, kind=kind)
    spec.starts, bad = parse_starts(name, table.get("starts"), spec)  # before the values that go through it
    ctx.problems += bad
    typed(ctx, name, spec, "parameters", table.get("parameters", {}))
    typed(ctx, name, spec, "start", table.get("start", {}), written_directly(spec, table))
    if "feedthrough" in table:
        spec.feedthrough, bad = feedthrough.from_table(spec, table["feedthrough"])
        ctx.problems += bad
    ctx.add_stepped(spec)


def resolved_entry(spec: FMUSpec, raw: dict[str, Any]) -> dict[str, Any]:
    """The component's table in the resolved description (its path absolute)."""
    entry: dict[str, Any] = {"fmu": str(spec.path)}
    for key in ("parameters", "start", "roles", "starts", "feedthrough"):
        if raw.get(key):
            entry[key] = dict(raw[key])
    entry.update({key: raw[key] for key in sorted(FMU_TABLE_KEYS) if key in raw})
    return entry
