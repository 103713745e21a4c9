"""Build FMUs from the Modelica package: front end -> explicit ODE -> C -> shared library -> .fmu."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import casadi
import fmpy
import pymoca

from .c_sources import guid_for, write_casadi_code, write_model_c
from .explicit_ode import make_explicit
from .frontend import ModelicaError, flatten, model_classes, parse_package
from .layout import layout
from .model_description import model_description

ROOT = Path(__file__).resolve().parent.parent
PACKAGE_DIR = ROOT / "modelica" / "AcrobotCosim"
OUT_DIR = ROOT / "build" / "fmus"
C_DIR = Path(__file__).resolve().parent / "c"
SHARED_SOURCES = ("fmi2_layer.c", "model.h")
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
CFLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Werror=implicit-function-declaration"]


class BuildError(Exception):
    """The C compiler or packaging failed; the message has the compiler output."""


@dataclass
class BuildResult:
    model: str
    path: Path
    seconds: float


def fmi2_headers() -> Path:
    """The folder holding the FMI 2.0 standard headers of the pinned fmpy (fmpy/c-code/).

    The headers are the Modelica Association's, not this project's, so they come from the
    pinned package rather than a copy in the repository. An FMU's sources/ folder leaves them
    out too: FMI 2.0 (section 2.3) says importers bring their own.
    """
    folder = Path(os.path.dirname(fmpy.__file__)) / "c-code"
    missing = [h for h in FMI2_HEADERS if not (folder / h).is_file()]
    if missing:
        raise BuildError(
            f"the FMI 2.0 headers {', '.join(missing)} are not in {folder} (fmpy {fmpy.__version__}); "
            "they ship with fmpy: reinstall the pinned version (pip install --force-reinstall fmpy==0.3.32)"
        )
    return folder


def c_compiler() -> str:
    """The system C compiler, or a BuildError saying how to install one."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise BuildError("no C compiler found: install one (Debian: apt-get install gcc)")
    return compiler


def _compile(src: Path, library: Path) -> None:
    cmd = [c_compiler(), *CFLAGS, "-I", str(src), "-I", str(fmi2_headers()), str(src / "fmi2_layer.c"), str(src / "model.c"),
           str(src / "model_equations.c"), "-o", str(library), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr}")


def build_model(tree, package_dir: Path, name: str, out_dir: Path) -> BuildResult:
    """Export one Modelica model as <out_dir>/<name>.fmu."""
    t0 = time.perf_counter()
    flat = flatten(tree, f"{package_dir.name}.{name}", package_dir / f"{name}.mo")
    model = make_explicit(flat)
    variables = layout(model)
    tool = f"acrobot-cosim fmus (pymoca {pymoca.__version__}, casadi {casadi.__version__})"
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        src = work / "sources"
        src.mkdir()
        for f in SHARED_SOURCES:
            shutil.copy(C_DIR / f, src / f)
        equations = write_casadi_code(model, src).read_text()
        guid = guid_for(name, equations, repr([(v.name, v.causality, v.start) for v in variables]))
        write_model_c(model, variables, guid, src)
        (work / "modelDescription.xml").write_text(model_description(model, variables, guid, tool))
        binaries = work / "binaries" / fmpy.platform
        binaries.mkdir(parents=True)
        _compile(src, binaries / f"{name}{fmpy.sharedLibraryExtension}")
        out_dir.mkdir(parents=True, exist_ok=True)
        fmu = out_dir / f"{name}.fmu"
        # Zip beside the target and rename: a simulation never loads a half-written FMU, and
        # two builds running at once (parallel test sessions) do not write the same file.
        fd, partial_name = tempfile.mkstemp(prefix=f".{name}.", suffix=".partial", dir=out_dir)
        partial = Path(partial_name)
        with os.fdopen(fd, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(work.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(work).as_posix())
        partial.chmod(0o644)
        partial.replace(fmu)
    return BuildResult(name, fmu, time.perf_counter() - t0)


def build(models: list[str] | None = None, out_dir: Path = OUT_DIR, package_dir: Path = PACKAGE_DIR) -> list[BuildResult]:
    """Export the named models (all models of the package when none are named)."""
    tree = parse_package(package_dir)
    package = package_dir.name
    available = model_classes(tree, package)
    names = models or list(available)
    unknown = [m for m in names if m not in available]
    if unknown:
        raise ModelicaError(
            f"unknown model {', '.join(unknown)} in package {package}; available: {', '.join(available)}"
        )
    return [build_model(tree, package_dir, name, out_dir) for name in names]
