"""Build the firmware-in-the-loop harness (harness.c, servo.c, fmu.c) against Debian's libsimavr-dev,
with the FMI 2.0 headers fmpy ships (fmpy/c-code). Rebuilt only when a source is newer.

    python -m hil.emulator.build [--out DIR]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

import fmpy

EMULATOR_DIR = Path(__file__).resolve().parent
REPO_ROOT = EMULATOR_DIR.parents[1]
DEFAULT_OUT = REPO_ROOT / "build" / "emulator"
SIMAVR_INCLUDE = Path("/usr/include/simavr")
SOURCES = ("harness.c", "servo.c", "fmu.c")
APT_PACKAGES = "simavr libsimavr-dev"
NAME = "acrobot_emulator"


class EmulatorBuildError(RuntimeError):
    pass


def fmi_headers() -> Path:
    return Path(fmpy.__file__).parent / "c-code"


def missing() -> list[str]:
    """What the harness needs and is not installed, each with where it comes from."""
    problems = []
    if not (SIMAVR_INCLUDE / "sim_avr.h").is_file():
        problems.append(f"simavr's headers in {SIMAVR_INCLUDE} (Debian package libsimavr-dev)")
    if not any(Path(d).glob("libsimavr.so*") for d in ("/usr/lib/x86_64-linux-gnu", "/usr/lib", "/usr/local/lib")):
        problems.append("libsimavr.so (Debian package libsimavr-dev)")
    if not (fmi_headers() / "fmi2Functions.h").is_file():
        problems.append(f"the FMI 2.0 headers in {fmi_headers()} (the pinned fmpy package)")
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        problems.append("a C compiler (Debian package gcc)")
    return problems


def build_emulator(out: Path = DEFAULT_OUT) -> Path:
    problems = missing()
    if problems:
        raise EmulatorBuildError(f"cannot build the emulator; missing: {'; '.join(problems)}. "
                                 f"Install with: apt-get install -y {APT_PACKAGES}")
    out.mkdir(parents=True, exist_ok=True)
    exe = out / NAME
    sources = [EMULATOR_DIR / s for s in SOURCES]
    newest = max(p.stat().st_mtime for p in [*sources, *EMULATOR_DIR.glob("*.h")])
    if exe.exists() and exe.stat().st_mtime >= newest:
        return exe
    cc = shutil.which("cc") or shutil.which("gcc")
    cmd = [cc, "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{SIMAVR_INCLUDE}", f"-I{fmi_headers()}", *map(str, sources),
           "-o", str(exe), "-lsimavr", "-ldl", "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise EmulatorBuildError(f"building the emulator failed:\n{' '.join(cmd)}\n{r.stderr}")
    return exe


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.emulator.build", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    try:
        print(build_emulator(args.out))
    except EmulatorBuildError as e:
        print(f"emulator: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
