"""``port = "virtual"`` and ``port = "emulated"``: a stand-in device as a child process for one run.

Why a child process per run (and not one long-lived device): each run then starts from the same
device state (boot, plant held at its start until ARM), so two runs of one system file see the
same device; the child is stopped in the component's close(), on every exit path. The two kinds
differ only in what is spawned (the Python virtual bench, or the firmware's ELF on an emulated
ATmega2560, hil.emulator) and in what their logs are called; the start and its manifold form,
the log and the stop are this one class.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.stand_in import StandInStartError

VIRTUAL = "virtual"
EMULATED = "emulated"
START_KEYS = ("q_u", "q_a", "dq_u", "dq_a")  # what manifold = {...} becomes (both devices take them)
# A real device runs on after the host leaves: the firmware sends a MODE's ACK at once and writes the
# servo at its next tick, so the stand-in is stopped 3 ticks after the host is done (the emulated
# servo's log then shows the torque-off the device acknowledged).
LINGER_S = 0.006


@dataclass(frozen=True)
class Kind:
    name: str
    what: str  # for messages
    log_name: str  # in the run folder
    stats_key: str  # its STATS line in timing.json


KINDS = {VIRTUAL: Kind(VIRTUAL, "virtual bench", "virtual_bench.log", "virtual_bench"),
         EMULATED: Kind(EMULATED, "emulator", "emulator.log", "emulator")}


def start_values(options: dict[str, Any], model: dict[str, float]) -> dict[str, Any]:
    """The child's options; ``manifold = {q_u, p_u, I}`` becomes the plant's start (q_u, q_a, dq_u,
    dq_a) on the VNHC constraint manifold, as ``[initial] provider = ManifoldStart`` does for the
    co-simulated plant. Both children simulate Acrobot.fmu at Table I, which ``model`` is."""
    out = {k: v for k, v in options.items() if k != "manifold"}
    m = options.get("manifold")
    if m is not None:
        from pysim.acrobot.manifold import on_manifold

        out.update(on_manifold(model, float(m["q_u"]), float(m["p_u"]), float(m["I"])))
    return out


def emulated_missing(options: dict[str, Any]) -> str | None:
    """Why the emulated firmware cannot run here, with the fix; None if it can. Checked when the
    run starts (not at load: ``pysim check`` on another machine must pass)."""
    from hil.emulator import emulator_available
    from hil.emulator.build import DEFAULT_OUT as EMULATOR_OUT
    from hil.emulator.build import NAME as EMULATOR_NAME
    from hil.firmware.build import DEFAULT_OUT as FIRMWARE_OUT
    from hil.firmware.build import NAME as FIRMWARE_NAME

    problems = emulator_available()
    if problems:
        return (f"port = \"emulated\" needs {'; '.join(problems)}: install with apt-get install -y gcc-avr avr-libc "
                "arduino-core-avr simavr libsimavr-dev (setup.sh does as root), then build with "
                "python -m hil.firmware.build && python -m hil.emulator.build")
    unbuilt = [(what, path, cmd) for what, path, cmd in (
        ("firmware", FIRMWARE_OUT / f"{FIRMWARE_NAME}.elf", "python -m hil.firmware.build"),
        ("emulator", EMULATOR_OUT / EMULATOR_NAME, "python -m hil.emulator.build")) if not path.is_file()]
    if unbuilt:
        return (f"port = \"emulated\": {' and '.join(f'the {w} is not built ({p} is missing)' for w, p, _ in unbuilt)}; "
                f"build with: {' && '.join(c for *_, c in unbuilt)}")
    return None


def _spawner(kind: str) -> Callable[..., Any]:
    if kind == VIRTUAL:
        from hil.virtual_bench.spawn import spawn
    else:
        from hil.emulator import spawn
    return spawn


class ChildStartError(RuntimeError):
    """The child did not start. ``log``: its whole log, which the component writes into the run
    folder (the child's own log file was in a temporary folder, gone with the child)."""

    def __init__(self, kind: Kind, exit_code: int | None, log: str) -> None:
        lines = [ln for ln in log.splitlines() if ln.strip()]
        last = lines[-1].strip() if lines else "it logged nothing"
        more = f" (the last of its {len(lines)} log lines)" if len(lines) > 1 else ""
        super().__init__(f"the {kind.what} did not start (exit {exit_code}): {last}{more}; its whole log is "
                         f"{kind.log_name} in the run folder")
        self.kind = kind
        self.log = log


class ChildDevice:
    """The child, its pty path and its log (copied into the run folder at the end)."""

    def __init__(self, kind: str, options: dict[str, Any], model: dict[str, float]) -> None:
        self.kind = KINDS[kind]
        self.options = start_values(options, model)
        self._dir = Path(tempfile.mkdtemp(prefix="hil_bridge_"))
        self.log_path = self._dir / self.kind.log_name
        try:
            self.process = _spawner(kind)(log_path=self.log_path, **self.options)
        except StandInStartError as exc:
            self.remove()
            raise ChildStartError(self.kind, exc.exit_code, exc.log) from None
        except BaseException:
            self.remove()
            raise
        self.path = self.process.path
        self.exit_code: int | None = None

    def start_encoder(self) -> int | None:
        """The encoder count the device reads once it holds its start, if it does not from boot: the
        emulated device is powered on hanging at rest (count 0) and its bar is lifted to the start
        angle after ``lift_at`` (0.02 s), as a hand would. The host takes its initial values
        (the washout filter's state) only after that, else the lift looks like a 30 rad/s swing."""
        if self.kind.name != EMULATED or "q_u" not in self.options:
            return None
        from hil.protocol import ENCODER_CPR_DEFAULT, rad_to_encoder_counts

        return rad_to_encoder_counts(float(self.options["q_u"]), int(self.options.get("encoder_cpr") or ENCODER_CPR_DEFAULT))

    def stop(self) -> int | None:
        if self.exit_code is None:
            time.sleep(LINGER_S)
            self.exit_code = self.process.stop()
            if hasattr(self.process, "cleanup"):  # the emulator's extracted FMUs
                self.process.cleanup()
        return self.exit_code

    def log_text(self) -> str:
        return self.log_path.read_text() if self.log_path.exists() else ""

    def remove(self) -> None:
        shutil.rmtree(self._dir, ignore_errors=True)
