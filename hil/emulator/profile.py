"""Where the firmware's CPU time goes: the emulator's PROFILE line (``profile = true``, ``--profile``)
mapped to the firmware's functions.

Why a profile of the emulated MCU: the bench's budget is one 2 ms tick of a 16 MHz ATmega2560, and
what fills it (interrupts, the Arduino core's Serial, the protocol, the servo bus) is invisible
from the host; a host sees only late replies. This is how the SAFE-streaming finding in
hil/README.md was measured. The samples are the pc every 97 cycles, so a function's share is its
share of the CPU, interrupt handlers included; the symbols come from the ELF by ``avr-nm``
(binutils-avr, installed with gcc-avr), the interrupt vectors' names from avr-libc's header.

    python -m hil.emulator.profile results/run/emulator.log [--elf FIRMWARE.elf] [--top 15]
"""

from __future__ import annotations

import argparse
import bisect
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from hil.stand_in import log_records

TICK_S = 0.002  # the firmware's period (INFO's tick_us): shares are also shown as µs per tick
VECTOR_HEADER = Path("/usr/lib/avr/include/avr/iomxx0_1.h")  # avr-libc's ATmega640/1280/2560 names
UNKNOWN = "(no symbol)"


class ProfileError(ValueError):
    pass


@dataclass(frozen=True)
class Profile:
    every_cycles: int
    f_cpu: int
    samples: int
    pcs: dict[int, int]  # byte address -> samples
    elf: Path | None  # the firmware the log's BOOT line names

    @property
    def seconds(self) -> float:
        """The emulated time the samples span."""
        return self.samples * self.every_cycles / self.f_cpu


@dataclass(frozen=True)
class Share:
    function: str
    samples: int
    share: float  # of all samples
    us_per_tick: float  # share x the 2 ms tick


def parse(log_text: str, source: str = "the log") -> Profile:
    """The PROFILE line of an emulator log, and the ELF its BOOT line names."""
    records = log_records(log_text, "PROFILE")
    if not records:
        raise ProfileError(f"no PROFILE line in {source}: run the emulator with --profile "
                           "(in a system file: emulated = {profile = true})")
    data = records[-1]
    boot = re.search(r" BOOT (\S+) on an emulated", log_text)
    return Profile(int(data["every_cycles"]), int(data["f_cpu"]), int(data["samples"]),
                   {int(a): int(n) for a, n in data["pc"]}, Path(boot.group(1)) if boot else None)


def vector_names(header: Path = VECTOR_HEADER) -> dict[str, str]:
    """``__vector_25`` -> ``USART0_RX``, from avr-libc's own header (empty if it is not installed)."""
    if not header.is_file():
        return {}
    return {f"__vector_{n}": name for name, n in re.findall(r"#define\s+(\w+)_vect_num\s+(\d+)", header.read_text())}


def symbols(elf: Path) -> tuple[list[tuple[int, int, str]], list[tuple[int, str]]]:
    """The ELF's code symbols from ``avr-nm``, vectors named: those with a size as (start, size,
    name), and the sizeless labels (the vector table's ``__vectors``, the start-up code's) as
    (start, name), each sorted."""
    nm = shutil.which("avr-nm")
    if nm is None:
        raise ProfileError("avr-nm is not installed (Debian package binutils-avr, which gcc-avr brings)")
    if not elf.is_file():
        raise ProfileError(f"no firmware ELF {elf}: give the one the run used with --elf")
    out = subprocess.run([nm, "--defined-only", "--numeric-sort", "--print-size", "--demangle", str(elf)],
                         capture_output=True, text=True, check=True).stdout
    vectors = vector_names()
    sized, labels = [], []
    for line in out.splitlines():
        parts = line.split(maxsplit=3)
        if len(parts) == 4 and len(parts[2]) == 1 and parts[2] in "tTwW":
            name = parts[3]
            sized.append((int(parts[0], 16), int(parts[1], 16), f"{name} ({vectors[name]})" if name in vectors else name))
        elif len(parts) >= 3 and len(parts[1]) == 1 and parts[1] in "tTwW":
            labels.append((int(parts[0], 16), line.split(maxsplit=2)[2]))
    return sorted(sized), sorted(labels)


def by_function(profile: Profile, elf: Path | None = None) -> list[Share]:
    """The samples summed per function, most first. A pc inside no sized symbol goes to the label
    before it (an interrupt's jump in ``__vectors``: 3 cycles per interrupt), else ``(no symbol)``."""
    elf = elf or profile.elf
    if elf is None:
        raise ProfileError("the log names no firmware ELF (no BOOT line): give the one the run used with --elf")
    sized, labels = symbols(elf)
    starts, label_starts = [s[0] for s in sized], [s[0] for s in labels]
    counts: dict[str, int] = {}
    for pc, n in profile.pcs.items():
        i = bisect.bisect_right(starts, pc) - 1
        if i >= 0 and pc < sized[i][0] + sized[i][1]:
            name = sized[i][2]
        else:
            j = bisect.bisect_right(label_starts, pc) - 1
            name = labels[j][1] if j >= 0 else UNKNOWN
        counts[name] = counts.get(name, 0) + n
    total = max(profile.samples, 1)
    return [Share(f, n, n / total, n / total * TICK_S * 1e6) for f, n in sorted(counts.items(), key=lambda kv: -kv[1])]


def table(profile: Profile, shares: list[Share], top: int) -> str:
    lines = [f"{profile.samples} samples, one per {profile.every_cycles} cycles ({profile.seconds:.3f} s emulated at "
             f"{profile.f_cpu / 1e6:g} MHz)", f"{'share':>7}  {'µs/tick':>8}  function"]
    lines += [f"{s.share * 100:6.2f}%  {s.us_per_tick:8.1f}  {s.function}" for s in shares[:top]]
    rest = shares[top:]
    if rest:
        lines.append(f"{sum(s.share for s in rest) * 100:6.2f}%  {sum(s.us_per_tick for s in rest):8.1f}  ({len(rest)} more)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.emulator.profile", description=__doc__.split("\n\n")[0])
    ap.add_argument("log", type=Path, help="an emulator log (a run folder's emulator.log) with a PROFILE line")
    ap.add_argument("--elf", type=Path, help="the firmware ELF (default: the one the log's BOOT line names)")
    ap.add_argument("--top", type=int, default=15, help="functions shown (default 15)")
    a = ap.parse_args(argv)
    try:
        if not a.log.is_file():
            raise ProfileError(f"no log {a.log}")
        profile = parse(a.log.read_text(), str(a.log))
        print(table(profile, by_function(profile, a.elf), a.top))
    except ProfileError as e:
        print(f"profile: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
