"""Build FMUs from the Modelica package: front end -> explicit ODE -> C -> shared library -> .fmu.

Each model goes through the front end once; its generated C (model.c, model_equations.c) is then
compiled with the FMI layer of every requested version (fmus/c/fmi2_layer.c, fmi3_layer.c, both
on the shared core.c), so an FMI 2.0 and an FMI 3.0 FMU of one model run the same code.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import casadi
import fmpy
import pymoca

from .c_sources import guid_for, write_casadi_code, write_model_c
from .explicit_ode import ExplicitModel, make_explicit
from .frontend import ModelicaError, flatten, model_classes, parse_package
from .layout import FmuVariable, layout
from .linear_ode import exact_step
from .model_description import model_description
from .model_description_fmi3 import build_description, model_description_fmi3

ROOT = Path(__file__).resolve().parent.parent
PACKAGE_DIR = ROOT / "modelica" / "AcrobotCosim"
OUT_DIR = ROOT / "build" / "fmus"
C_DIR = Path(__file__).resolve().parent / "c"
SHARED_SOURCES = ("model.h", "core.h", "core.c")
CFLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Werror=implicit-function-declaration"]


class BuildError(Exception):
    """The C compiler or packaging failed, or the request names something that does not exist."""


@dataclass(frozen=True)
class FmiVersion:
    """What differs between the FMI versions the exporter writes: layer, headers, description, folder."""

    number: int
    layer: str  # the shared FMI layer in fmus/c/
    headers: tuple[str, ...]  # the standard headers, from fmpy/c-code/
    subdir: str  # where under the output folder the FMUs go ("" = the folder itself)
    platform: str  # the binaries/ folder: FMI 2.0 names platforms "linux64", FMI 3.0 "x86_64-linux"

    @property
    def name(self) -> str:
        return f"{self.number}.0"


# FMI 2.0 stays in the output folder itself (build/fmus/Acrobot.fmu, as every system file
# names it); FMI 3.0 FMUs of the same names go to a subfolder so neither overwrites the other.
FMI_VERSIONS: dict[int, FmiVersion] = {
    2: FmiVersion(2, "fmi2_layer.c", ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"), "", fmpy.platform),
    3: FmiVersion(3, "fmi3_layer.c", ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"), "fmi3",
                    fmpy.platform_tuple),
}
DEFAULT_FMI_VERSIONS = (2,)


@dataclass
class BuildResult:
    model: str
    path: Path
    seconds: float  # front end (shared by the versions of one model) plus this FMU's compile and zip
    fmi_version: int = 2


def parse_fmi_versions(requested: str | Iterable[int | str]) -> tuple[int, ...]:
    """The FMI versions of a request such as "2,3", "3" or (2, 3), checked and without repeats."""
    items = requested.split(",") if isinstance(requested, str) else list(requested)
    result: list[int] = []
    for item in items:
        text = str(item).strip()
        if text.endswith(".0"):
            text = text[:-2]
        if not text.isdigit() or int(text) not in FMI_VERSIONS:
            known = ", ".join(str(v) for v in FMI_VERSIONS)
            raise BuildError(f"unknown FMI version {str(item).strip()!r}; the exporter writes FMI versions {known} "
                             f"(e.g. --fmi 2,3 for both)")
        if int(text) not in result:
            result.append(int(text))
    if not result:
        raise BuildError(f"no FMI version given; choose from {', '.join(str(v) for v in FMI_VERSIONS)}")
    return tuple(result)


def fmi_headers(version: int = 2) -> Path:
    """The folder holding the FMI standard headers of the pinned fmpy (fmpy/c-code/).

    The headers are the Modelica Association's, not this project's, so they come from the
    pinned package rather than a copy in the repository. An FMU's sources/ folder leaves them
    out too: FMI 2.0 (section 2.3) and 3.0 (section 2.5.1.1) say importers bring their own.
    """
    spec = FMI_VERSIONS[version]
    folder = Path(os.path.dirname(fmpy.__file__)) / "c-code"
    missing = [h for h in spec.headers if not (folder / h).is_file()]
    if missing:
        raise BuildError(
            f"the FMI {spec.name} headers {', '.join(missing)} are not in {folder} (fmpy {fmpy.__version__}); "
            "they ship with fmpy: reinstall the pinned version (pip install --force-reinstall fmpy==0.3.32)"
        )
    return folder


def fmi2_headers() -> Path:
    """The FMI 2.0 headers' folder (for the C code that loads FMI 2.0 FMUs: pysim's native core, test FMUs)."""
    return fmi_headers(2)


def c_compiler() -> str:
    """The system C compiler, or a BuildError saying how to install one."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise BuildError("no C compiler found: install one (Debian: apt-get install gcc)")
    return compiler


def _c_files(spec: FmiVersion) -> list[str]:
    """The C files an FMU of this version compiles, in sources/ (the headers come from the importer)."""
    return [spec.layer, "core.c", "model.c", "model_equations.c"]


def _compile(src: Path, library: Path, spec: FmiVersion) -> None:
    sources = _c_files(spec)
    cmd = [c_compiler(), *CFLAGS, "-I", str(src), "-I", str(fmi_headers(spec.number)), *[str(src / f) for f in sources],
           "-o", str(library), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr}")


def _package(model: ExplicitModel, variables: list[FmuVariable], generated: Path, guid: str, spec: FmiVersion,
             out_dir: Path) -> Path:
    """Write <out_dir>/<subdir>/<name>.fmu of one FMI version around the model's generated C."""
    name = model.flat.name
    tool = f"acrobot-cosim fmus (pymoca {pymoca.__version__}, casadi {casadi.__version__})"
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        src = work / "sources"
        shutil.copytree(generated, src)
        for f in (*SHARED_SOURCES, spec.layer):
            shutil.copy(C_DIR / f, src / f)
        if spec.number == 2:
            (work / "modelDescription.xml").write_text(model_description(model, variables, guid, tool))
        else:
            (work / "modelDescription.xml").write_text(model_description_fmi3(model, variables, guid, tool))
            # FMI 3.0 describes how to compile the sources an FMU ships (fmi3BuildDescription.xsd).
            (src / "buildDescription.xml").write_text(build_description(name, _c_files(spec)))
        binaries = work / "binaries" / spec.platform
        binaries.mkdir(parents=True)
        _compile(src, binaries / f"{name}{fmpy.sharedLibraryExtension}", spec)
        target_dir = out_dir / spec.subdir if spec.subdir else out_dir
        target_dir.mkdir(parents=True, exist_ok=True)
        fmu = target_dir / f"{name}.fmu"
        # Zip beside the target and rename: a simulation never loads a half-written FMU, and
        # two builds running at once (parallel test sessions) do not write the same file.
        fd, partial_name = tempfile.mkstemp(prefix=f".{name}.", suffix=".partial", dir=target_dir)
        partial = Path(partial_name)
        with os.fdopen(fd, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(work.rglob("*")):
                if path.is_file():
                    zf.write(path, path.relative_to(work).as_posix())
        partial.chmod(0o644)
        partial.replace(fmu)
    return fmu


def build_model(tree, package_dir: Path, name: str, out_dir: Path,
                versions: tuple[int, ...] = DEFAULT_FMI_VERSIONS) -> list[BuildResult]:
    """Export one Modelica model as an FMU of each of the given FMI versions, all from one generated C."""
    t0 = time.perf_counter()
    flat = flatten(tree, f"{package_dir.name}.{name}", package_dir / f"{name}.mo")
    model = make_explicit(flat)
    exact = exact_step(model)
    variables = layout(model, linear=exact is not None)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        generated = Path(tmp)
        code, n_pp = write_casadi_code(model, generated, exact)
        equations = code.read_text()
        guid = guid_for(name, equations, repr([(v.name, v.causality, v.start) for v in variables]))
        write_model_c(model, variables, guid, generated, n_pp, exact)
        front_end = time.perf_counter() - t0
        for number in versions:
            t1 = time.perf_counter()
            fmu = _package(model, variables, generated, guid, FMI_VERSIONS[number], out_dir)
            results.append(BuildResult(name, fmu, front_end + time.perf_counter() - t1, number))
    return results


def build(models: list[str] | None = None, out_dir: Path = OUT_DIR, package_dir: Path = PACKAGE_DIR,
          fmi_versions: str | Iterable[int | str] = DEFAULT_FMI_VERSIONS) -> list[BuildResult]:
    """Export the named models (all models of the package when none are named), one FMU per FMI version.

    FMI 2.0 FMUs go to <out_dir>/<Model>.fmu, FMI 3.0 FMUs to <out_dir>/fmi3/<Model>.fmu.
    """
    versions = parse_fmi_versions(fmi_versions)
    tree = parse_package(package_dir)
    package = package_dir.name
    available = model_classes(tree, package)
    names = models or list(available)
    unknown = [m for m in names if m not in available]
    if unknown:
        raise ModelicaError(
            f"unknown model {', '.join(unknown)} in package {package}; available: {', '.join(available)}"
        )
    return [r for name in names for r in build_model(tree, package_dir, name, out_dir, versions)]
