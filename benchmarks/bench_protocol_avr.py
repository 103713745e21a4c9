"""Cycle counts of the C frame module (hil/firmware/protocol.c) on an ATmega2560 at 16 MHz, in
simavr: encode a TELEMETRY, decode a SETPOINT (what the firmware does every tick), and the CRC-32
beside avr-libc's CRC-16/CCITT as the baseline. Needs avr-gcc, avr-libc and simavr
(Debian: apt-get install gcc-avr avr-libc simavr).

    python benchmarks/bench_protocol_avr.py
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import typer

ROOT = Path(__file__).resolve().parent.parent
F_CPU = 16_000_000


def main() -> None:
    """Print the frame module's cycle counts on the emulated ATmega2560 beside CRC-16's."""
    raise typer.Exit(cycles())


def cycles() -> int:
    missing = [t for t in ("avr-gcc", "simavr") if shutil.which(t) is None]
    if missing:
        print(f"missing {', '.join(missing)}: apt-get install gcc-avr avr-libc simavr", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        elf = Path(tmp) / "cycles.elf"
        subprocess.run(["avr-gcc", "-mmcu=atmega2560", f"-DF_CPU={F_CPU}UL", "-std=gnu99", "-Os", "-Wall", "-Wextra",
                        f"-I{ROOT / 'hil' / 'firmware'}", str(ROOT / "benchmarks" / "avr" / "protocol_cycles.c"),
                        str(ROOT / "hil" / "firmware" / "protocol.c"), "-o", str(elf)], check=True)
        size = ""
        if shutil.which("avr-size"):
            size = subprocess.run(["avr-size", str(elf)], capture_output=True, text=True).stdout.strip()
        out = ""
        try:  # the program ends by sleeping with interrupts off, which ends simavr
            proc = subprocess.run(["simavr", "-m", "atmega2560", "-f", str(F_CPU), str(elf)], capture_output=True, text=True,
                                  timeout=5)
            out = proc.stdout + proc.stderr
        except subprocess.TimeoutExpired as e:
            out = (e.stdout or b"").decode(errors="replace") + (e.stderr or b"").decode(errors="replace")
    out = re.sub(r"\x1b\[[0-9;]*m", "", out)  # simavr colours the UART output
    rows = re.findall(r"(\w+) wire=(\d+) encode=(\d+) decode=(\d+) crc32=(\d+) crc16=(\d+) ok=(\d+)", out)
    if len(rows) != 2:
        print(f"simavr output not understood:\n{out}", file=sys.stderr)
        return 1

    def us(cycles: str) -> float:
        return int(cycles) / F_CPU * 1e6

    print(f"ATmega2560 @ {F_CPU / 1e6:g} MHz (simavr's cycle count; -Os)")
    print(f"  {'frame':9s} {'wire B':>6s} {'encode':>16s} {'decode':>16s} {'CRC-32':>15s} {'CRC-16 (avr-libc)':>19s}")
    for name, wire, enc, dec, c32, c16, _ in rows:
        print(f"  {name:9s} {wire:>6s} {enc:>7s} cy {us(enc):5.0f} us {dec:>7s} cy {us(dec):5.0f} us "
              f"{c32:>6s} cy {us(c32):4.0f} us {c16:>9s} cy {us(c16):4.0f} us")
    if size:
        print("  program size (this benchmark + protocol.c):\n    " + size.replace("\n", "\n    "))
    return 0


if __name__ == "__main__":
    typer.run(main)
