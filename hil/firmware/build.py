"""Build the bench firmware for the Arduino Mega 2560 with Debian's gcc-avr, avr-libc and
arduino-core-avr: ELF + HEX in build/firmware/, flash and RAM use printed and checked.

Why a script and not arduino-cli or a Makefile: the Debian packages ship the core's sources but no
build tool, and the tests and the emulator need the ELF path and the size numbers as values; one
Python function gives both to the CLI and to them. Object files are rebuilt only when a source is
newer, so a second build costs well under a second.

    python -m hil.firmware.build [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

FIRMWARE_DIR = Path(__file__).resolve().parent
REPO_ROOT = FIRMWARE_DIR.parents[1]
DEFAULT_OUT = REPO_ROOT / "build" / "firmware"
ARDUINO_AVR = Path(os.environ.get("ARDUINO_AVR", "/usr/share/arduino/hardware/arduino/avr"))
MCU = "atmega2560"
F_CPU = 16_000_000
FLASH_BYTES = 256 * 1024 - 8 * 1024  # minus the 8 KiB the Mega's stk500v2 bootloader keeps
RAM_BYTES = 8 * 1024
APT_PACKAGES = "gcc-avr avr-libc arduino-core-avr"
OWN_SOURCES = ("acrobot_bench.cpp", "device.c", "dynamixel.c", "protocol.c")
NAME = "acrobot_bench"

COMMON = [f"-mmcu={MCU}", f"-DF_CPU={F_CPU}L", "-DARDUINO=10819", "-DARDUINO_AVR_MEGA2560", "-DARDUINO_ARCH_AVR",
          "-Os", "-g", "-ffunction-sections", "-fdata-sections"]
CFLAGS = ["-std=gnu11"]
# gcc-avr 5.4's float.h lacks DECIMAL_DIG, which the core's WString.cpp uses
CXXFLAGS = ["-std=gnu++11", "-fno-exceptions", "-fno-threadsafe-statics", "-DDECIMAL_DIG=__DECIMAL_DIG__"]
OWN_WARNINGS = ["-Wall", "-Wextra", "-Werror"]


class FirmwareBuildError(RuntimeError):
    pass


@dataclass
class FirmwareImage:
    elf: Path
    hex: Path
    flash: int  # .text + .data [bytes]
    ram: int  # .data + .bss (static RAM; the stack takes what is left) [bytes]

    def report(self) -> str:
        return (f"{self.elf}\n  flash {self.flash} B of {FLASH_BYTES} ({100 * self.flash / FLASH_BYTES:.1f}%)\n"
                f"  RAM   {self.ram} B of {RAM_BYTES} ({100 * self.ram / RAM_BYTES:.1f}%), "
                f"{RAM_BYTES - self.ram} B left for the stack")


def missing_tools() -> list[str]:
    """What is not installed, each with the package that brings it."""
    tools = (("avr-gcc", "gcc-avr"), ("avr-g++", "gcc-avr"), ("avr-size", "binutils-avr"), ("avr-objcopy", "binutils-avr"))
    problems = [f"{tool} (Debian package {pkg})" for tool, pkg in tools if shutil.which(tool) is None]
    if not (ARDUINO_AVR / "cores" / "arduino" / "Arduino.h").is_file():
        problems.append(f"the Arduino AVR core in {ARDUINO_AVR} (Debian package arduino-core-avr; or set ARDUINO_AVR)")
    libc_probe = ["avr-gcc", f"-mmcu={MCU}", "-E", "-x", "c", "-", "-include", "avr/io.h", "-o", os.devnull]
    if shutil.which("avr-gcc") and subprocess.run(libc_probe, input=b"", capture_output=True).returncode != 0:
        problems.append("avr-libc's headers (Debian package avr-libc)")
    return problems


def _compile(src: Path, obj: Path, extra: list[str], includes: list[str]) -> None:
    if obj.exists() and obj.stat().st_mtime >= max(src.stat().st_mtime, *(h.stat().st_mtime for h in FIRMWARE_DIR.glob("*.h"))):
        return
    tool = {".c": ["avr-gcc", *CFLAGS], ".cpp": ["avr-g++", *CXXFLAGS], ".S": ["avr-gcc", "-x", "assembler-with-cpp"]}[src.suffix]
    cmd = [*tool, *COMMON, *extra, *includes, "-c", str(src), "-o", str(obj)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise FirmwareBuildError(f"compiling {src} failed:\n{' '.join(cmd)}\n{r.stderr}")


def section_sizes(elf: Path) -> dict[str, int]:
    out = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = int(parts[1])
    return sizes


def build_firmware(out: Path = DEFAULT_OUT, defines: dict[str, str] | None = None) -> FirmwareImage:
    """Compile the Arduino core and the firmware, link, make the HEX, check the sizes.

    ``defines`` (``-DNAME=VALUE`` for the firmware's own sources, not the core) make a variant, e.g.
    ``{"HP_PROTOCOL_VERSION": "2u"}`` for a mismatch test; give each variant its own ``out``, since
    objects are reused by modification time alone."""
    problems = missing_tools()
    if problems:
        raise FirmwareBuildError(f"cannot build the firmware; missing: {'; '.join(problems)}. "
                                 f"Install with: apt-get install -y {APT_PACKAGES}")
    core_dir = ARDUINO_AVR / "cores" / "arduino"
    includes = [f"-I{core_dir}", f"-I{ARDUINO_AVR / 'variants' / 'mega'}", f"-I{FIRMWARE_DIR}"]
    (out / "core").mkdir(parents=True, exist_ok=True)
    core_objs = []
    for src in sorted(core_dir.iterdir()):
        if src.suffix in (".c", ".cpp", ".S"):
            obj = out / "core" / (src.name + ".o")
            _compile(src, obj, [], includes)
            core_objs.append(obj)
    own_objs = []
    for name in OWN_SOURCES:
        obj = out / (name + ".o")
        _compile(FIRMWARE_DIR / name, obj, [*OWN_WARNINGS, *(f"-D{k}={v}" for k, v in (defines or {}).items())], includes)
        own_objs.append(obj)
    archive = out / "core.a"
    archive.unlink(missing_ok=True)
    ar = "avr-gcc-ar" if shutil.which("avr-gcc-ar") else "avr-ar"
    subprocess.run([ar, "rcs", str(archive), *map(str, core_objs)], check=True)
    elf, hexfile = out / f"{NAME}.elf", out / f"{NAME}.hex"
    link = ["avr-gcc", f"-mmcu={MCU}", "-Os", "-Wl,--gc-sections", "-o", str(elf), *map(str, own_objs), str(archive), "-lm"]
    r = subprocess.run(link, capture_output=True, text=True)
    if r.returncode != 0:
        raise FirmwareBuildError(f"linking failed:\n{' '.join(link)}\n{r.stderr}")
    subprocess.run(["avr-objcopy", "-O", "ihex", "-R", ".eeprom", str(elf), str(hexfile)], check=True)
    s = section_sizes(elf)
    image = FirmwareImage(elf, hexfile, flash=s.get(".text", 0) + s.get(".data", 0),
                          ram=s.get(".data", 0) + s.get(".bss", 0) + s.get(".noinit", 0))
    if image.flash > FLASH_BYTES or image.ram > RAM_BYTES:
        raise FirmwareBuildError(f"the firmware does not fit the {MCU}: {image.report()}")
    return image


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.firmware.build", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    args = ap.parse_args(argv)
    try:
        image = build_firmware(args.out)
    except FirmwareBuildError as e:
        print(f"firmware: {e}", file=sys.stderr)
        return 1
    print(image.report())
    return 0


if __name__ == "__main__":
    sys.exit(main())
