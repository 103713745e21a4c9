"""What the HIL tests share: `pysim check` run as a child, with every process it starts recorded; a
stand-in device child stopped for a while, as a stop of the machine stops it; the emulator's
toolchain required (a failure under CI=true, where setup.sh installs it; a skip elsewhere).

Why watch /proc rather than trust the code: "check opens no port and starts no device" is the
rule a user relies on before plugging in a bench; a child started and ended within the check is
only visible while it runs.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def children_of(pid: int) -> dict[int, list[str]]:
    """The running children of process ``pid`` and their command lines, word by word (from /proc;
    a child that ends while it is read is left out)."""
    out = {}
    for f in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            pids = f.read_text().split()
        except OSError:
            continue
        for child in pids:
            try:
                out[int(child)] = Path(f"/proc/{child}/cmdline").read_bytes().decode().split("\0")
            except OSError:
                pass
    return out


def check_and_its_children(scenario: Path) -> tuple[int, str, list[str]]:
    """(exit code, output, command lines of every child) of `python -m pysim check scenario`."""
    proc = subprocess.Popen([sys.executable, "-m", "pysim", "check", str(scenario)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    commands: dict[str, str] = {}
    while proc.poll() is None:  # watch the check's children while it runs (the FMU binary probe has some)
        for pid, argv in children_of(proc.pid).items():
            commands.setdefault(str(pid), " ".join(argv))
        time.sleep(0.002)
    return proc.returncode, proc.stdout.read(), list(commands.values())


def children_matching(needle: str) -> list[int]:
    """This process's children whose command line has ``needle`` in one of its words."""
    return [pid for pid, argv in children_of(os.getpid()).items() if any(needle in word for word in argv)]


def rows_in(trace: Path) -> int:
    """Rows of a run's trace.csv so far (0 before it exists)."""
    try:
        return max(0, len(trace.read_text().splitlines()) - 1)
    except OSError:
        return 0


def freeze_child(needle: str, trace: Path, rows: int, seconds: float) -> threading.Thread:
    """A started thread: once the run's ``trace`` holds ``rows`` rows (so the device is ticking, not
    still starting up), stop the child matching ``needle`` (SIGSTOP) for ``seconds``. Join it after
    the run."""
    def freeze() -> None:
        deadline = time.monotonic() + 30
        while rows_in(trace) < rows and time.monotonic() < deadline:
            time.sleep(0.01)
        pids = children_matching(needle)
        for pid in pids:
            os.kill(pid, signal.SIGSTOP)
        time.sleep(seconds)
        for pid in pids:
            os.kill(pid, signal.SIGCONT)

    thread = threading.Thread(target=freeze)
    thread.start()
    return thread


def require_emulator(what: str) -> None:
    """Fail (CI=true: setup.sh installs the AVR toolchain and libsimavr there) or skip (elsewhere),
    naming what is missing and the install command, unless the emulator can run."""
    import pytest

    from hil.emulator import emulator_available

    if problems := emulator_available():
        msg = f"{what} needs: {'; '.join(problems)} (apt-get install -y gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev)"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)


def build_emulated(what: str) -> Path:
    """The firmware and the harness built at their default places, where port = "emulated" looks:
    the release firmware's ELF. Tests take it from the session fixture ``emulated_firmware``
    (tests/conftest.py), so that one session builds it once."""
    require_emulator(what)
    from hil.emulator.build import build_emulator
    from hil.firmware.build import build_firmware

    elf = build_firmware().elf
    build_emulator()
    return elf


def refusals_per_tick(client, rounds: int, per_tick: int) -> tuple[list[int], int]:
    """A device in SAFE sent ``per_tick`` setpoints after each of ``rounds`` telemetries: the number
    of ERROR answers after each telemetry on the wire (before the next one: the device sends its
    answers between its telemetries), in the wire's order, and the number of rounds answered in
    time (sent while no newer telemetry was waiting: a host that fell behind answers a backlog of
    telemetries within one of the device's ticks, where only the first refusal is answered).
    The device answers at most one refused setpoint a tick (docs/hil-protocol.md, SETPOINT)."""
    import select

    from hil.protocol import Error, ErrorCode, Setpoint, Telemetry

    counts: list[int] = []
    timely = 0

    def note(_t, m) -> None:
        if isinstance(m, Telemetry):
            counts.append(0)
        elif isinstance(m, Error) and m.code == ErrorCode.NOT_ARMED and counts:
            counts[-1] += 1

    for _ in range(rounds):
        _, tel = client.wait_for(lambda m: isinstance(m, Telemetry), 0.5, other=note)
        counts.append(0)
        newer = bool(client.pending) or bool(select.select([client.fd], [], [], 0)[0])
        for _ in range(per_tick):
            client.send(Setpoint(goal_position=600, answers_tick=tel.tick))
        timely += not newer
    client.first(lambda m: False, 0.05, other=note)  # the answers to the last round
    return counts, timely


def assert_refusals_once_a_tick(client) -> None:
    """A device in SAFE answers refused setpoints at most once a tick, and every one when the host
    sends one a tick and keeps up (a setpoint answering a backlog shares a device tick with the one
    before, and goes unanswered); with three a tick, the first of each tick. Closes ``client``."""
    one, timely = refusals_per_tick(client, 200, 1)
    three, _ = refusals_per_tick(client, 200, 3)
    client.close()
    assert timely >= 40 and max(one) <= 1 and sum(one) >= 0.95 * timely, (timely, one)
    assert max(three) <= 1 and sum(three) >= 0.95 * timely, (timely, three)
