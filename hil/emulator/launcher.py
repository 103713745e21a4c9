"""Start the emulator: build the firmware and the harness if needed, extract the FMUs, pass their
GUIDs and value references to the C harness, and read its pty path from its first line of stdout.

Why the FMUs' metadata is read here and handed over on the command line: fmpy already parses
modelDescription.xml; the C harness then needs no XML parser, only dlopen.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import fmpy

from hil.firmware.build import DEFAULT_OUT as FIRMWARE_OUT
from hil.firmware.build import FirmwareBuildError, build_firmware, missing_tools
from hil.protocol import PROTOCOL_VERSION
from hil.stand_in import StandInProcess, terminate_with_parent
from pysim.cosim.system import FMU_DIR_ENV, default_fmu_dir  # ${FMU_DIR}: one rule for engine, bench and emulator

from .build import EmulatorBuildError, build_emulator, missing

# options of the harness that take a value, with their Python keyword (underscores for dashes)
VALUE_OPTIONS = ("inner_step", "encoder_cpr", "duration", "seed", "link", "rx_drop", "rx_corrupt", "tx_drop", "tx_corrupt",
                 "stall_after", "disconnect_after", "reboot_after", "servo_silent_after", "servo_error_after", "servo_error_bits",
                 "lift_at", "realtime_priority", "inject")
FLAG_OPTIONS = ("no_throttle", "no_hold", "log_frames", "log_uart", "profile")
WATCHDOG_TICKS = 5  # the release firmware's (HP_WATCHDOG_TICKS in hil/firmware/acrobot_bench.cpp)
FIRMWARE_OPTIONS = ("protocol_version", "watchdog_ticks")  # choose the firmware variant, not a harness option
PLANT_SETTINGS = ("q_u", "q_a", "dq_u", "dq_a", "b_u", "c_u")  # Acrobot start values and pivot friction
OPTIONS = VALUE_OPTIONS + FLAG_OPTIONS + PLANT_SETTINGS  # what harness_args takes
HELP = {
    "inner_step": "plant + servo PID step [s] (default 0.0005)",
    "encoder_cpr": "encoder counts per revolution (default 4096)",
    "duration": "exit after this many emulated seconds (default: until SIGTERM)",
    "seed": "fault randomness (default 1)",
    "link": "also make this symlink to the pty",
    "rx_drop": "fraction of host frames dropped before UART0",
    "rx_corrupt": "fraction of host frames with a corrupted byte",
    "tx_drop": "fraction of device frames dropped",
    "tx_corrupt": "fraction of device frames with a corrupted byte",
    "stall_after": "stop forwarding device bytes T s after the first torque on",
    "disconnect_after": "close the pty and exit T s after the first torque on",
    "reboot_after": "reset the ATmega2560 T s after the first torque on",
    "servo_silent_after": "the servo stops answering T s after the first torque on",
    "servo_error_after": "the servo reports --servo-error-bits from T s after the first torque on",
    "servo_error_bits": "error bits for --servo-error-after (default 0x20, overload)",
    "lift_at": "emulated time the bar is lifted to its start angle (default 0.02 s)",
    "realtime_priority": "SCHED_FIFO priority if permitted, 0 = off (default 10)",
    "no_throttle": "run as fast as possible (speed measurement)",
    "no_hold": "do not hold the bar until the first torque on",
    "log_frames": "log every frame both ways with emulated and wall time (a host frame when its last byte enters UART0)",
    "log_uart": "log every host byte as UART0 receives it (its stop bit), each start of the firmware's receive interrupt, "
                "and each overrun",
    "inject": "S:HEX: put these host bytes on UART0's line at emulated time S (a list: several); for tests that need "
              "a frame at a known instant",
    "profile": "sample the CPU's pc every 97 cycles; a PROFILE line before STATS "
               "(read it with python -m hil.emulator.profile LOG)",
    "protocol_version": f"run a firmware built to speak this protocol version (default {PROTOCOL_VERSION}; a mismatch test)",
    "watchdog_ticks": f"run a firmware built with this watchdog, in periods (default {WATCHDOG_TICKS}, the release build's)",
    "q_u": "Acrobot start q_u [rad]",
    "q_a": "Acrobot start q_a [rad]",
    "dq_u": "Acrobot start dq_u [rad/s]",
    "dq_a": "Acrobot start dq_a [rad/s]",
    "b_u": "pivot viscous friction [N m s/rad]",
    "c_u": "pivot Coulomb friction [N m]",
}


def emulator_available() -> list[str]:
    """Everything missing to run the emulator (empty when it can run)."""
    return missing_tools() + missing()


def firmware_for(protocol_version: int | None = None, watchdog_ticks: int | None = None) -> Path:
    """The firmware ELF (built or brought up to date): the release build, or a variant compiled in
    its own folder: for another protocol version with -DHP_PROTOCOL_VERSION (as an old or newer
    firmware would be: its frames carry that version, its decoder accepts only it); for another
    watchdog with -DHP_WATCHDOG_TICKS (its INFO says so). Why a wider watchdog: the emulator is a
    process on the host's own machine, and a stop of that machine (a shared VM stops for several ms)
    delays the host's commands past the release build's 10 ms as no separate MCU would see them
    (scenarios/hil_emulated.toml)."""
    v = PROTOCOL_VERSION if protocol_version is None else int(protocol_version)
    w = WATCHDOG_TICKS if watchdog_ticks is None else int(watchdog_ticks)
    problems = [f"protocol_version must lie in 0..255, got {protocol_version}"] if not 0 <= v <= 255 else []
    problems += [f"watchdog_ticks must lie in 1..255, got {watchdog_ticks}"] if not 1 <= w <= 255 else []
    if problems:
        raise ValueError("; ".join(problems))
    if (v, w) == (PROTOCOL_VERSION, WATCHDOG_TICKS):
        return build_firmware().elf
    name = "firmware" + (f"_protocol{v}" if v != PROTOCOL_VERSION else "") + (f"_watchdog{w}" if w != WATCHDOG_TICKS else "")
    return build_firmware(FIRMWARE_OUT.parent / name, defines={"HP_PROTOCOL_VERSION": f"{v}u", "HP_WATCHDOG_TICKS": f"{w}u"}).elf


def _fmu(path: Path, tmp: Path, name: str) -> tuple[Path, str, str, dict[str, int]]:
    if not path.is_file():
        raise FileNotFoundError(f"no FMU {path} (build the project's FMUs with: python -m fmus build, or set {FMU_DIR_ENV})")
    md = fmpy.read_model_description(path)
    unzip = Path(fmpy.extract(path, unzipdir=tmp / name))
    return unzip, md.coSimulation.modelIdentifier, md.guid, {v.name: v.valueReference for v in md.modelVariables}


def harness_args(tmp: Path, fmus: Path | None = None, **options) -> list[str]:
    """The harness's command line for these options (each the CLI option of the same name)."""
    d = fmus or default_fmu_dir()
    pdir, pid, pguid, pvr = _fmu(d / "Acrobot.fmu", tmp, "plant")
    sdir, sid, sguid, svr = _fmu(d / "ServoPID.fmu", tmp, "servo")
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise TypeError(f"unknown emulator option(s) {', '.join(unknown)}; options: {', '.join(OPTIONS)}")
    problems = []
    for key in ("rx_drop", "rx_corrupt", "tx_drop", "tx_corrupt"):
        if options.get(key) is not None and not 0.0 <= float(options[key]) <= 1.0:
            problems.append(f"{key} must lie in [0, 1], got {options[key]}")
    if options.get("inner_step") is not None and not 0.0 < float(options["inner_step"]) <= 0.002:
        problems.append(f"inner_step must lie in (0, 0.002] s, got {options['inner_step']}")
    if options.get("encoder_cpr") is not None and int(options["encoder_cpr"]) <= 0:
        problems.append(f"encoder_cpr must be > 0, got {options['encoder_cpr']}")
    if problems:
        raise ValueError("; ".join(problems))
    args = ["--plant", str(pdir), "--plant-id", pid, "--plant-guid", pguid,
            "--plant-vr", ",".join(str(pvr[n]) for n in ("q_u", "q_a", "dq_u", "dq_a", "tau")),
            "--servo", str(sdir), "--servo-id", sid, "--servo-guid", sguid,
            "--servo-vr", ",".join(str(svr[n]) for n in ("q_ref", "q_meas", "tau", "tau_max"))]
    # one integration step per inner step, as the virtual bench sets them
    step = float(options.get("inner_step") or 0.0005)
    args += ["--set", f"{pvr['max_internal_step']}={step!r}", "--servo-set", f"{svr['max_internal_step']}={step!r}"]
    for key, value in options.items():
        if value is None or value is False:
            continue
        if key in PLANT_SETTINGS:
            args += ["--set", f"{pvr[key]}={float(value)!r}"]
        elif key in FLAG_OPTIONS:
            args.append("--" + key.replace("_", "-"))
        elif isinstance(value, (list, tuple)):
            for v in value:
                args += ["--" + key.replace("_", "-"), str(v)]
        else:
            args += ["--" + key.replace("_", "-"), str(value)]
    return args


class EmulatorProcess(StandInProcess):
    """A running emulator. ``path``: its pty; ``log_path``: its log (servo writes, faults, LAG lines,
    the final STATS line); ``stop()`` ends it with SIGTERM and returns its exit code."""

    what = "emulator"

    def __init__(self, firmware: Path | None = None, log_path: Path | None = None, startup_timeout: float = 30.0,
                 fmus: Path | None = None, **options) -> None:
        self._tmp = Path(tempfile.mkdtemp(prefix="emulator_"))
        self.log_path = log_path or self._tmp / "emulator.log"
        self._log = None
        self.proc = None
        try:
            version, watchdog = options.pop("protocol_version", None), options.pop("watchdog_ticks", None)
            elf = firmware or firmware_for(version, watchdog)
            exe = build_emulator()
            cmd = [str(exe), "--firmware", str(elf), *harness_args(self._tmp, fmus, **options)]
        except (FirmwareBuildError, EmulatorBuildError, FileNotFoundError, ValueError, TypeError):
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        self._start(cmd, startup_timeout)

    def cleanup(self) -> None:
        """Remove the extracted FMUs (and the log, if it was the default one)."""
        self.stop()
        shutil.rmtree(self._tmp, ignore_errors=True)


def spawn(log_path: Path | None = None, firmware: Path | None = None, **options) -> EmulatorProcess:
    """``spawn(q_u=0.39, rx_corrupt=0.1, servo_silent_after=1.0)``: each keyword is the harness option
    of the same name (underscores for dashes; True for a flag, None to omit)."""
    return EmulatorProcess(firmware=firmware, log_path=log_path, **options)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.emulator", description="The bench firmware on an emulated ATmega2560 "
                                 "behind a pty (prints the pty path, logs to stderr).")
    for key in VALUE_OPTIONS + FIRMWARE_OPTIONS + PLANT_SETTINGS:
        ap.add_argument("--" + key.replace("_", "-"), dest=key, metavar="V", help=HELP[key])
    for key in FLAG_OPTIONS:
        ap.add_argument("--" + key.replace("_", "-"), dest=key, action="store_true", help=HELP[key])
    ap.add_argument("--firmware", type=Path, help="the firmware ELF (default: build hil/firmware)")
    a = vars(ap.parse_args(argv))
    firmware = a.pop("firmware")
    version, watchdog = a.pop("protocol_version"), a.pop("watchdog_ticks")
    tmp = Path(tempfile.mkdtemp(prefix="emulator_"))
    try:
        elf = firmware or firmware_for(version, watchdog)
        given = {k: v for k, v in a.items() if v not in (None, False)}
        cmd = [str(build_emulator()), "--firmware", str(elf), *harness_args(tmp, **given)]
    except (FirmwareBuildError, EmulatorBuildError, FileNotFoundError, ValueError) as e:
        print(f"emulator: {e}", file=sys.stderr)
        shutil.rmtree(tmp, ignore_errors=True)
        return 2
    # SIGTERM and SIGINT go on to the emulator, which then writes its STATS and exits, before the
    # extracted FMUs are removed; and it ends if this wrapper is killed (it ran on without a parent,
    # at SCHED_FIFO 10, and its /tmp/emulator_* folder stayed behind)
    proc = subprocess.Popen(cmd, preexec_fn=terminate_with_parent)
    forward = lambda sig, frame: proc.send_signal(sig)  # noqa: E731
    previous = {sig: signal.signal(sig, forward) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        return proc.wait()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        shutil.rmtree(tmp, ignore_errors=True)
