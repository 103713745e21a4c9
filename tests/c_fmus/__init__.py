"""Hand-written FMI 1.0, 2.0 and 3.0 FMUs for the tests, and broken copies of any FMU.

The FMUs stand for "an FMU from another tool": each model is a folder ``<Name>/`` with one C
file (``model.c``), its static ``modelDescription.xml`` and, if it has them, ``resources/``.
They share only the FMI layer of their version (Reference-FMUs style: ``cs_layer.c`` for FMI
2.0, with ``me_layer.c`` beside it for Model Exchange, ``cs3_layer.c`` for FMI 3.0 (``me3_layer.c``
beside it),
``cs1_layer.c`` for FMI 1.0 (``me1_layer.c`` beside it), picked by the modelDescription's ``fmiVersion``) and nothing with
the project's exporter, so an engine test with them is a test against the standard, not
against the exporter's habits. The headers are fmpy's. Models:

- ``TypedIO``: every type and causality, outputs in closed form (see ``TypedIO/model.c``), a
  gain read from ``resources/gain.txt``; instantiation fails with a log if it is missing.
- ``Crashy``: ``y = x * time``; above ``threshold`` it aborts, segfaults, hangs or returns
  fmi2Error at ``t_fault`` (``mode`` 0..3; see ``Crashy/model.c``).
- ``AcrobotStartParams``: the general acrobot of Table I under other names, its states without
  start values (set through the parameters ``theta_torso_0`` ...), its own RK4 (see
  ``AcrobotStartParams/model.c``): the plant of a swap that needs ``starts``.
- ``TypedIO3`` (FMI 3.0): every FMI 3.0 type, arrays sized by a structural parameter, a String
  and a Binary parameter, a time event and a state event (Event Mode optional), a value read
  from ``resources/scale.txt`` (see ``TypedIO3/model.c``).
- ``TypedIO1`` (FMI 1.0): every FMI 1.0 type, a gain read from ``resources/gain.txt``.
- ``BouncingBall``: Model Exchange only; a state event (the bounce, counted in a second event
  iteration), a time event (a kick at ``t_kick``) and a step event (the apex); see its model.c.
- ``BouncingBall3`` (FMI 3.0, over ``cs3_layer.c`` and ``me3_layer.c``): BouncingBall's
  equations and events as FMI 3.0 Model Exchange (no input event, no terminate).
- ``BouncingBall1`` (FMI 1.0, over ``cs1_layer.c`` and ``me1_layer.c``): the same as FMI 1.0
  Model Exchange.

The broken copies (truncated library, wrong architecture, not an ELF file, no binaries for
this platform) are for load-time checks: the damage is done to a copy of a real FMU, so the
rest of the FMU stays valid and only the one defect is tested.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import fmpy

from fmus.build import BuildError, c_compiler, fmi2_headers

HERE = Path(__file__).resolve().parent
LAYERS = {"1.0": HERE / "cs1_layer.c", "2.0": HERE / "cs_layer.c", "3.0": HERE / "cs3_layer.c"}  # by fmiVersion
# beside the layer, for a model with <ModelExchange> (FMI 1.0: without <Implementation>)
ME_LAYERS = {"1.0": HERE / "me1_layer.c", "2.0": HERE / "me_layer.c", "3.0": HERE / "me3_layer.c"}
CFLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
          "-Werror=implicit-function-declaration"]
EM_AARCH64 = 183  # ELF e_machine of 64-bit ARM


def models() -> list[str]:
    """The test FMUs this folder can build."""
    return sorted(p.name for p in HERE.iterdir() if (p / "model.c").is_file() and (p / "modelDescription.xml").is_file())


def _write_zip_atomically(target: Path, add: Callable[[zipfile.ZipFile], None]) -> None:
    """Zip beside the target and rename, so that parallel test sessions never read a half-written FMU."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, partial = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=".partial", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
            add(zf)
        os.chmod(partial, 0o644)
        os.replace(partial, target)
    except BaseException:
        Path(partial).unlink(missing_ok=True)
        raise


def build_c_fmu(name: str, out_dir: Path) -> Path:
    """Compile test FMU ``name`` with the system C compiler against fmpy's FMI headers (the
    layer of its modelDescription's fmiVersion) and
    zip it as ``out_dir/<name>.fmu`` (binaries/<platform>/<name>.so, modelDescription.xml,
    resources/ when the model has them). Returns the .fmu path."""
    available = models()
    if name not in available:
        raise ValueError(f"no test FMU '{name}' in {HERE}; available: {', '.join(available)}")
    folder = HERE / name
    md = fmpy.read_model_description(str(folder / "modelDescription.xml"), validate=False)
    interfaces = [i for i in (md.coSimulation, md.modelExchange) if i is not None]
    if not interfaces or any(i.modelIdentifier != name for i in interfaces):
        raise BuildError(f"{folder / 'modelDescription.xml'}: expected <CoSimulation> or <ModelExchange> with "
                         f"modelIdentifier=\"{name}\"")
    me = md.modelExchange is not None
    if me and md.fmiVersion not in ME_LAYERS:
        raise BuildError(f"{folder / 'modelDescription.xml'}: no Model Exchange layer for FMI {md.fmiVersion}")
    layers = [LAYERS[md.fmiVersion]] + ([ME_LAYERS[md.fmiVersion]] if me else [])
    defines = ["-DTEST_FMU_ME3"] if me and md.fmiVersion == "3.0" else []  # cs3_layer.c then leaves ME to me3_layer.c
    platform = fmpy.platform_tuple if md.fmiVersion == "3.0" else fmpy.platform  # x86_64-linux, linux64
    library = f"binaries/{platform}/{name}{fmpy.sharedLibraryExtension}"
    with tempfile.TemporaryDirectory() as tmp:
        so = Path(tmp) / Path(library).name
        cmd = [c_compiler(), *CFLAGS, f"-DMODEL_IDENTIFIER={name}", *defines, "-I", str(HERE), "-I", str(fmi2_headers()),
               *map(str, layers), str(folder / "model.c"),
               "-o", str(so), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"C compilation of test FMU {name} failed ({' '.join(cmd)}):\n{proc.stderr}")
        resources = folder / "resources"

        def add(zf: zipfile.ZipFile) -> None:
            zf.write(folder / "modelDescription.xml", "modelDescription.xml")
            zf.write(so, library)
            if resources.is_dir():
                for path in sorted(resources.rglob("*")):
                    if path.is_file():
                        zf.write(path, f"resources/{path.relative_to(resources).as_posix()}")

        target = Path(out_dir) / f"{name}.fmu"
        _write_zip_atomically(target, add)
    return target


# ------------------------------------------------------------------ broken copies of any FMU

def rewrite_fmu(fmu: Path, out: Path, transform: Callable[[str, bytes], bytes | None]) -> Path:
    """Copy ``fmu`` to ``out`` with every member passed through ``transform(name, data)``;
    a member for which it returns None is left out. Returns ``out``."""
    with zipfile.ZipFile(fmu) as src:
        members = [(info.filename, src.read(info)) for info in src.infolist() if not info.is_dir()]

    def add(zf: zipfile.ZipFile) -> None:
        for member, data in members:
            new = transform(member, data)
            if new is not None:
                zf.writestr(member, new)

    _write_zip_atomically(Path(out), add)
    return Path(out)


def _is_library(member: str) -> bool:
    return member.startswith(f"binaries/{fmpy.platform}/") and member.endswith(fmpy.sharedLibraryExtension)


def truncated_copy(fmu: Path, out: Path, size: int = 1000) -> Path:
    """The FMU with its shared libraries for this platform cut to ``size`` bytes: what an
    interrupted copy or a full disk leaves (and what killed the loader with SIGBUS)."""
    return rewrite_fmu(fmu, out, lambda m, d: d[:size] if _is_library(m) else d)


def without_binaries(fmu: Path, out: Path) -> Path:
    """The FMU without its ``binaries/<platform>/`` folder (other platforms kept)."""
    return rewrite_fmu(fmu, out, lambda m, d: None if m.startswith(f"binaries/{fmpy.platform}/") else d)


def without_member(fmu: Path, out: Path, prefix: str) -> Path:
    """The FMU without the members whose path starts with ``prefix`` (e.g. ``"resources/"``)."""
    return rewrite_fmu(fmu, out, lambda m, d: None if m.startswith(prefix) else d)


def wrong_machine_copy(fmu: Path, out: Path, e_machine: int = EM_AARCH64) -> Path:
    """The FMU with its libraries' ELF ``e_machine`` patched (default aarch64): a library
    built for another architecture, otherwise intact. e_machine is the 2 bytes at offset 18,
    in the file's byte order (little-endian here)."""
    def patch(member: str, data: bytes) -> bytes:
        if not _is_library(member):
            return data
        order = "little" if data[5] == 1 else "big"
        return data[:18] + e_machine.to_bytes(2, order) + data[20:]

    return rewrite_fmu(fmu, out, patch)


def not_elf_copy(fmu: Path, out: Path) -> Path:
    """The FMU with its libraries replaced by text (e.g. a Git LFS pointer checked out as is)."""
    text = b"version https://git-lfs.github.com/spec/v1\noid sha256:0\nsize 45848\n"
    return rewrite_fmu(fmu, out, lambda m, d: text if _is_library(m) else d)


__all__ = ["build_c_fmu", "models", "rewrite_fmu", "truncated_copy", "without_binaries", "without_member",
           "wrong_machine_copy", "not_elf_copy", "EM_AARCH64"]
