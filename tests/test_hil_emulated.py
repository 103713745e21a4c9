"""The HIL bridge against the bench's own firmware on the emulated ATmega2560 (``port = "emulated"``,
scenarios/hil_emulated.toml), through pysim.simulate: a run, and each device fault's named error.
What a test sees comes from the firmware (its telemetry, INFO, ERROR frames, its watchdog) and
from the emulator's log of the Dynamixel packets the emulated servo received, in emulated time.

Without libsimavr or the AVR toolchain: a failure under CI=true (setup.sh installs them there), a
skip naming the install command otherwise, as tests/test_emulator.py. The load-time checks need
neither. Timing limits are loosened as in tests/test_hil_bridge.py (``LOOSE_TIMING``: a shared,
loaded machine), except where a test is about them.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import pysim
from hil.bridge import BenchComponent
from hil.protocol import PROTOCOL_VERSION
from tests.hil_support import check_and_its_children, freeze_child
from tests.realtime import realtime

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "hil_emulated.toml"
START = {"manifold": {"q_u": 0.39269908169872414, "p_u": 0.0, "I": 10.0}}
LOOSE_TIMING = {"max_consecutive_misses": 20, "link_timeout": 0.1}  # as scenarios/hil_emulated.toml, which says why
LOOSE_DEVICE = {"watchdog_ticks": 25}  # the scenario's firmware variant (it says why); the stall test runs the release build


def hil(tmp_path: Path, stop: float, name: str, emulated: dict | None = None, timing: dict | None = LOOSE_TIMING,
        ) -> tuple[pysim.Result, Path]:
    system = pysim.load(SCENARIO, stop_time=stop, overrides={
        "bench.emulated": {**START, **(emulated or {})}, **({"bench.timing": timing} if timing else {})})
    out = tmp_path / name
    return pysim.simulate(system, out), out


def read(out: Path, name: str) -> dict:
    return json.loads((out / name).read_text())


def servo_writes(log: str, register: str) -> list[tuple[float, int]]:
    """(emulated time, value) of each write to ``register`` the emulated servo applied."""
    return [(float(t), int(v)) for t, v in re.findall(rf"^t=([0-9.]+) SERVO {register} (\d+)$", log, re.M)]


def fault_time(log: str, fault: str) -> float:
    return float(re.search(rf"^t=([0-9.]+) FAULT {fault}", log, re.M).group(1))


# ---------------------------------------------------------------------------- at load and at start
def test_check_starts_no_emulator(fmu_dir):
    """`pysim check` on hil_emulated.toml: ok, and neither the emulator nor a firmware build was started."""
    code, out, commands = check_and_its_children(SCENARIO)
    assert code == 0, out
    assert out.rstrip().endswith("ok")
    started = [c for c in commands if "acrobot_emulator" in c or "avr-" in c or "hil.emulator" in c]
    assert started == [], f"pysim check started: {started}"


def test_bad_emulated_options_listed_at_load():
    with pytest.raises(ValueError) as err:
        BenchComponent("bench", port="emulated", emulated={"rx_dorp": 0.1, "q_u": 0.3, **START}, virtual={"drop": 0.1})
    text = str(err.value)
    for part in ("rx_dorp", "rx_drop", "servo_silent_after", "not both", 'port = "virtual" only'):
        assert part in text, part


def test_unbuilt_firmware_is_named_at_instantiate(fmu_dir, tmp_path, monkeypatch):
    """No ELF where the bridge looks: the run fails at instantiate naming the build command (the
    same check passes at load, above). The build folders are pointed at an empty folder."""
    from hil.emulator import build as emulator_build
    from hil.firmware import build as firmware_build

    monkeypatch.setattr(firmware_build, "DEFAULT_OUT", tmp_path / "no_firmware")
    monkeypatch.setattr(emulator_build, "DEFAULT_OUT", tmp_path / "no_emulator")
    result, out = hil(tmp_path, 1.0, "unbuilt")
    assert result.status == "failed" and result.ticks == 0
    assert "python -m hil.firmware.build" in result.error and "python -m hil.emulator.build" in result.error
    assert read(out, "run.json")["failed_component"]["function"] == "instantiate"


# ---------------------------------------------------------------------------- a run
@realtime(stall_ms=10)
def test_emulated_run_gains_energy_like_the_cosimulation(emulated_firmware, fmu_dir, tmp_path):
    """5 s against the firmware vs bench_servo's co-simulation from the same start. Tolerances as
    in test_hil_bridge's virtual run (measured here: max |q_u difference| 0.010 rad over the first
    second, swing envelopes within 10%); the setpoint reaches the emulated servo about 1.8 ms after
    its tick (simavr paces received bytes at half the wire rate; hil/README.md), not 0.25 ms."""
    cosim = pysim.simulate(pysim.load(ROOT / "scenarios" / "bench_servo.toml", stop_time=5.0))
    result, out = hil(tmp_path, 5.0, "run", LOOSE_DEVICE)
    assert result.status == "completed", result.error
    assert result.ticks == 2500
    a, b = cosim.signal("plant.q_u"), result.signal("bench.q_u")
    assert np.abs(a[:500] - b[:500]).max() < 0.05
    env_a = np.array([np.abs(a[i:i + 500]).max() for i in range(0, 2500, 500)])
    env_b = np.array([np.abs(b[i:i + 500]).max() for i in range(0, 2500, 500)])
    assert np.all(np.abs(env_b - env_a) <= 0.2 * env_a), (env_a, env_b)
    assert env_b[-1] > 1.5 * env_b[0]  # the VNHC pumps energy through the firmware too
    assert np.allclose(b, 2 * np.pi * result.signal("bench.encoder") / 4096)  # the firmware's encoder count
    t = read(out, "timing.json")
    assert t["ticks"] == 2501 and t["device"]["firmware"] == "0.1.0"
    assert t["shutdown"]["safe_acknowledged"] and t["shutdown"]["torque_off_acknowledged"]
    emu = t["emulator"]  # the emulator's STATS line
    assert emu["servo"]["bus_contention"] == 0 and emu["servo"]["checksum_errors"] == 0
    assert emu["device_to_host"]["frames"] >= 2500
    log = (out / "emulator.log").read_text()
    # the shutdown as the servo saw it: legs straight, then torque off, after the run's setpoints
    goals, torque = servo_writes(log, "Goal Position"), servo_writes(log, "Torque Enable")
    assert torque[-1][1] == 0 and goals[-1][1] == 512 and goals[-1][0] < torque[-1][0]
    assert len({g for _, g in goals}) > 50  # the controller's setpoints reached the servo


def test_a_stopped_emulator_is_named_in_the_run_warnings(emulated_firmware, fmu_dir, tmp_path):
    """The emulator stopped (SIGSTOP) for 60 ms mid-run, as a stop of this machine stops it: emulated
    time stands still meanwhile, so the firmware's watchdog does not see it, the host's limits are
    set wider, and the run completes; its warnings say that the emulator fell that far behind real
    time (its lag), the machine's doing."""
    thread = freeze_child("acrobot_emulator", tmp_path / "frozen" / "trace.csv", rows=200, seconds=0.06)  # 0.4 s into the run
    try:
        result, out = hil(tmp_path, 1.5, "frozen", LOOSE_DEVICE, {"max_consecutive_misses": 100, "link_timeout": 0.5})
    finally:
        thread.join()
    assert result.status == "completed", result.error
    said = [w for w in result.warnings if "the emulator fell up to" in w]
    assert len(said) == 1 and "slip" in said[0], result.warnings
    late = float(said[0].split(" up to ")[1].split(" ms")[0])
    assert 55 <= late < 1000, said
    assert said[0] in read(out, "run.json")["warnings"]
    assert read(out, "timing.json")["emulator"]["lag_max_ms"] == pytest.approx(late, abs=0.05)


# ---------------------------------------------------------------------------- device faults
def test_version_mismatch_refused_at_handshake(emulated_firmware, fmu_dir, tmp_path):
    """A firmware built to speak the next protocol version (emulated.protocol_version): refused by name, never armed."""
    result, out = hil(tmp_path, 2.0, "version", {"protocol_version": PROTOCOL_VERSION + 1})
    assert result.status == "failed" and result.ticks == 0
    v = PROTOCOL_VERSION
    assert f"protocol version mismatch: the device speaks version {v + 1}, this host version {v}" in result.error
    assert read(out, "run.json")["failed_component"]["function"] == "handshake"
    assert all(v == 0 for _, v in servo_writes((out / "emulator.log").read_text(), "Torque Enable"))  # never armed


@realtime(stall_ms=10)
def test_reboot_is_a_named_error(emulated_firmware, fmu_dir, tmp_path):
    """The ATmega2560 is reset 1 s into the run: its new INFO (boot counter in EEPROM) or its tick
    starting over ends the run by name."""
    result, out = hil(tmp_path, 3.0, "reboot", {**LOOSE_DEVICE, "reboot_after": 1.0})
    assert result.status == "failed"
    assert "the device rebooted" in result.error or "it rebooted" in result.error, result.error
    assert 0.98 < result.time[-1] < 1.1
    assert "FAULT reboot" in (out / "emulator.log").read_text()


@realtime(stall_ms=10)
def test_stall_trips_the_device_watchdog_and_the_host_timeout(emulated_firmware, fmu_dir, tmp_path):
    """The device stops sending 0.8 s into the run (host -> device still works), where the hip's
    setpoint is about 575 counts, far from legs straight (512; near 0.5 s it crosses 512, and a
    watchdog writing 512 over a 512 writes nothing). The host's link
    timeout is set to 15 periods here so that the firmware's watchdog (5 periods) acts first: the
    servo receives legs straight at least 10 ms after the last setpoint and before the host's own
    MODE SAFE arrives, from the firmware alone; then the host ends the run with the named error.

    Which goal write is the watchdog's: the last one before SAFE, if it is 512 and 10 ms or more
    after the last setpoint.  The setpoints' own goals are written some ticks after their frames
    (2 ms, and up to 6 ms when simavr lags: a last setpoint of 512 written that late is not the
    watchdog's, hence the 10 ms).  A run whose last setpoint was 512 already (the
    watchdog then has nothing to write) is repeated, up to 3 runs; a watchdog that acted early
    would write 512 early in every run, and fail that way."""
    for attempt in range(3):
        result, out = hil(tmp_path, 3.0, f"stall{attempt}", {"stall_after": 0.8, "log_frames": True},
                          {"max_consecutive_misses": 20, "link_timeout": 0.03})
        assert result.status == "failed" and "link lost: no " in result.error and "the device is stalled" in result.error
        assert "tick 2000 us, watchdog 5 ticks" in result.error  # the release build
        t = read(out, "timing.json")
        since = t["link_lost"].get("ms_since_last_frame", t["link_lost"]["ms_since_last_byte"])
        assert t["link_lost"]["cause"] == "silent" and 30.0 <= since < 40.0
        assert 0.79 < result.time[-1] < 0.9
        log = (out / "emulator.log").read_text()
        stall = fault_time(log, "stall")
        host = [(float(t), int(n)) for t, n in re.findall(r"^t=([0-9.]+) HOST frame of (\d+) bytes", log, re.M)]
        safe = next(t for t, n in host if t > stall and n == 15)  # the host's MODE SAFE (a 15-byte frame; setpoints are 20)
        last = max(t for t, n in host if t < safe and n == 20)  # the last setpoint
        goals = servo_writes(log, "Goal Position")
        after = [(t, g) for t, g in goals if last < t < safe]
        assert len([1 for t, _ in after if t < last + 0.010 - 1e-4]) <= 4  # the setpoints still in flight, no more
        watchdog = [(t, g) for t, g in after if t >= last + 0.010 - 1e-4]
        if watchdog:
            break
        # no watchdog write: the servo's goal must have been 512 already when SAFE came (the last
        # setpoints can be 512, leaving the watchdog nothing to write), else nothing wrote legs straight
        held = [g for t, g in goals if t < safe]
        assert held and held[-1] == 512, (last, after)
    else:
        pytest.fail("the last setpoint was 512 in 3 runs")
    straight = watchdog[-1][0]
    # the watchdog: not before 5 periods after the last setpoint, and before the host's SAFE arrived
    # (measured 16 ms after the last setpoint's arrival in one run; the firmware's own test sees 10-12 ms)
    assert len(watchdog) == 1 and watchdog[0][1] == 512, (last, watchdog, safe)
    assert straight - last <= 0.020 and straight < safe, (stall, last, straight, safe)
    assert any(t > straight and v == 0 for t, v in servo_writes(log, "Torque Enable"))


@pytest.mark.parametrize("fault", ["silent", "error"])
@realtime(stall_ms=10)
def test_servo_fault_ends_the_run_by_name(emulated_firmware, fmu_dir, tmp_path, fault):
    """The emulated RX-24F stops answering (the firmware sets SERVO_TIMEOUT and sends ERROR
    SERVO_FAULT detail 0x100) or answers with the overload bit (servo_error 0x20, ERROR detail
    0x20): the host ends the run with a named servo fault, the trace so far on disk."""
    options = {"servo_silent_after": 0.5} if fault == "silent" else {"servo_error_after": 0.5, "servo_error_bits": 0x20}
    result, out = hil(tmp_path, 3.0, fault, {**LOOSE_DEVICE, **options})
    assert result.status == "failed" and "servo fault: " in result.error, result.error
    assert "tick 2000 us, watchdog 25 ticks" in result.error  # the variant's own INFO
    events = [e for e in read(out, "events.json") if e["event"] == "servo fault"]  # the device's ERROR SERVO_FAULT
    if fault == "silent":
        assert "did not answer for 20 ticks in a row" in result.error
        assert "ERROR SERVO_FAULT (no answer)" in result.error  # the firmware's 0x100
        status = result.signal("bench.status").astype(int)
        assert status[-1] & (1 << 6)  # SERVO_TIMEOUT in the last telemetry
        assert 0.5 < result.time[-1] < 0.6  # 20 ticks = 40 ms after the servo fell silent
    else:
        assert "error bits 0x20 (overload)" in result.error
        assert 0.48 < result.time[-1] < 0.52  # the fault's 0.5 s count from the torque on, a few ms before t = 0
    if fault == "silent":
        assert events and events[0]["detail"] == 0x100
    else:  # the run ends on the telemetry's error bits; the ERROR frame may come just before or after it
        assert all(e["detail"] == 0x20 for e in events)
    assert len((out / "trace.csv").read_text().splitlines()) > 240
