"""Firmware in the loop: the bench firmware's own ELF on an emulated ATmega2560 (hil/emulator), a
host client on pyserial over the emulator's pty, the plant from the real FMUs. What each test sees
comes from the firmware (telemetry, its C decoder, its watchdog) and from the emulated servo's
log of the Dynamixel packets it received, with emulated timestamps.

Without libsimavr or the AVR toolchain: a failure under CI=true (setup.sh installs them there), a
skip naming the install command otherwise. Timing is read from the device's own clock and the
emulator's emulated time, never from the test machine's speed."""

from __future__ import annotations

import math
import os
import re
import select
import subprocess
import sys
import time
from itertools import pairwise

import pytest

from hil.client import BenchClient, HandshakeError, LinkClosed, LinkTimeout
from hil.emulator import spawn
from hil.protocol import (
    FRAME_SIZES,
    PROTOCOL_VERSION,
    Ack,
    Error,
    ErrorCode,
    Hello,
    Info,
    Mode,
    MsgType,
    Setpoint,
    Status,
    Telemetry,
    encode,
    rad_to_encoder_counts,
)
from hil.stand_in import last_stats
from tests.hil_support import assert_refusals_once_a_tick

pytestmark = pytest.mark.realtime


@pytest.fixture
def emulator(emulated_firmware, fmu_dir, tmp_path):
    started = []

    def _start(**options):
        e = spawn(log_path=tmp_path / f"emulator{len(started)}.log", firmware=emulated_firmware, **options)
        started.append(e)
        return e

    yield _start
    for e in started:
        e.cleanup()


def stats(log: str) -> dict:
    s = last_stats(log)
    assert s is not None, f"no STATS line in the emulator's log:\n{log[-2000:]}"
    return s


def servo_events(log: str) -> list[tuple[float, str, int]]:
    """(emulated time, register, value) of every write the emulated servo applied, in order."""
    out = []
    for m in re.finditer(r"^t=([0-9.]+) SERVO (Goal Position|Torque Enable|Torque Limit) (\d+)$", log, re.M):
        out.append((float(m.group(1)), m.group(2), int(m.group(3))))
    return out


def host_frames(log: str) -> list[float]:
    """Emulated times at which host frames' last bytes entered the emulated UART0 (--log-frames; not
    the frames dropped on the wire or lost to a full queue, which never enter)."""
    return [float(m.group(1)) for m in re.finditer(r"^t=([0-9.]+) HOST frame of \d+ bytes wall [0-9.]+( corrupted)?$", log, re.M)]


def torque_off_delay_ok(log: str, straight: float, limp: float) -> None:
    """Torque off comes 1 s after the later of legs-straight and the last host frame (setpoints in
    flight when the watchdog tripped still count as host frames), within a tick and a frame's bytes.
    A host frame in the tick of the torque-off write came after the decision: the firmware sends that
    tick's telemetry (torque off) first and writes the servo after it, so a quick host can answer in
    between, a fraction of a millisecond before the torque-off packet ends. No earlier frame can be in
    that tick: it would have put the torque-off 1 s later."""
    last = max([t for t in host_frames(log) if t < limp - 0.002] + [straight])
    # (the log stamps a write when its packet ends: legs straight is 9 bytes, torque off 8, 20 us each)
    assert 1.0 - 1e-4 <= limp - max(straight, last) <= 1.0 + 0.003, (straight, last, limp)


def answer(client: BenchClient, seconds: float, goal: int) -> list[Telemetry]:
    """The host loop: answer every telemetry with a setpoint."""
    out = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        _, tel = client.telemetry(0.5)
        out.append(tel)
        client.send(Setpoint(goal_position=goal, answers_tick=tel.tick))
    return out


def test_handshake_version_and_telemetry_every_tick(emulator):
    q_u0 = 0.39
    e = emulator(q_u=q_u0)
    c = BenchClient(e.path)
    info = c.handshake(timeout=3.0)
    assert (info.version, info.fw_major, info.fw_minor, info.encoder_cpr, info.servo_model, info.tick_us, info.watchdog_ticks,
            info.torque_off_ms) == (PROTOCOL_VERSION, 0, 1, 4096, 24, 2000, 5, 1000)
    assert info.boot_id != 0
    # a host of another protocol version is refused by the firmware, naming its own version
    c.serial.write(encode(Hello(version=PROTOCOL_VERSION + 1, seq=99)))
    _, err = c.wait_for(lambda m: isinstance(m, Error), 0.5)
    assert err.code == ErrorCode.VERSION_MISMATCH and err.detail == PROTOCOL_VERSION
    assert (err.ref_type, err.ref_seq) == (Hello.TYPE, 99)  # the refused frame's, read from its header
    c.wait_for(lambda m: isinstance(m, Telemetry) and m.tick >= 60, 2.0)  # the bar has been lifted by then
    tels = [c.telemetry(0.5)[1] for _ in range(400)]
    c.close()
    ticks = [t.tick for t in tels]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), "telemetry skipped or repeated a tick"
    dt = [b.timestamp_us - a.timestamp_us for a, b in pairwise(tels)]
    assert sum(dt) / len(dt) == pytest.approx(2000, abs=5)  # the firmware's Timer1 clock at 16 MHz
    # before ARM: torque off, the bar held at its start; the encoder's edges (INT4/INT5) counted
    # from power-up hanging at rest: the count of the start angle
    assert all(t.encoder == rad_to_encoder_counts(q_u0, 4096) for t in tels)
    assert all(not t.status & Status.TORQUE_ENABLED and t.status & Status.SPEED_VALID and t.servo_position == 512 for t in tels)
    e.stop()
    s = stats(e.log_text())
    assert s["servo"]["bus_contention"] == 0 and s["servo"]["tx_into_receive"] == 0 and s["servo"]["checksum_errors"] == 0
    assert s["encoder"]["edges"] == rad_to_encoder_counts(q_u0, 4096)


def test_host_bytes_reach_the_receive_interrupt_at_their_wire_time(emulator):
    """A HELLO put on UART0's line at a known emulated instant t0 (``inject``): byte i is received
    when its stop bit ends, t0 + (i + 1) x 10 us (10 bit times at 1 Mbaud, 8N1), back to back; the
    firmware's receive interrupt starts for each before the next arrives (none waits in UDR0's
    FIFO, none is overrun), and the firmware answers with INFO. Unthrottled: emulated time only,
    whatever the test machine's speed (simavr alone gave 11 us a byte, and the harness fed a
    byte only when its FIFO was empty: about 22 us a byte)."""
    wire = encode(Hello(seq=7))
    t0 = 0.0503
    e = emulator(no_throttle=True, duration=0.06, inject=[f"{t0}:{wire.hex()}"], log_uart=True, log_frames=True,
                 realtime_priority=0)
    assert e.proc.wait(timeout=120) == 0
    log = e.log_text()
    pattern = r"^t=([0-9.]+) (UART0 byte|UART0 receive interrupt|INJECT)"
    events = [(float(m.group(1)), m.group(2)) for m in re.finditer(pattern, log, re.M)]
    start = events.index((t0, "INJECT"))
    received = [t for t, what in events[start:] if what == "UART0 byte"]
    isr = [t for t, what in events[start:] if what == "UART0 receive interrupt"]
    assert len(received) == len(wire) == len(isr), (len(received), len(isr))
    for i, t in enumerate(received):
        assert t == pytest.approx(t0 + (i + 1) * 10e-6, abs=1.5e-6), (i, t)  # the log prints whole microseconds
    for i, t in enumerate(isr):
        later = received[i + 1] if i + 1 < len(received) else math.inf
        assert received[i] <= t < later, (i, received[i], t)
    info_bytes = FRAME_SIZES[MsgType.INFO] + 2  # its COBS byte and the closing delimiter (the leading one is logged apart)
    reply = [float(m.group(1)) for m in re.finditer(rf"^t=([0-9.]+) DEVICE frame of {info_bytes} bytes", log, re.M)]
    assert any(received[-1] < t < received[-1] + 0.002 for t in reply), reply
    s = stats(log)
    assert s["host_to_device"]["bytes"] == len(wire) and s["host_to_device"]["overrun"] == 0


def test_watchdog_legs_straight_then_torque_off_then_arm_recovers(emulator):
    """The firmware's watchdog, observed where it matters: the Dynamixel packets the servo got."""
    e = emulator(q_u=0.2, log_frames=True)
    c = BenchClient(e.path)
    c.handshake(timeout=3.0)
    for _ in range(3):  # a host starved > 10 ms while commanding trips the watchdog early: retry
        assert isinstance(c.mode(Mode.ARM), Ack)
        tels = answer(c, 0.3, 600)
        last_seq = (c.seq - 1) & 0xFFFF
        _, trip = c.wait_for(lambda m: isinstance(m, Telemetry) and m.status & Status.WATCHDOG, 1.0)
        if trip.last_cmd_seq == last_seq and not any(t.status & Status.WATCHDOG for t in tels):
            break
    else:
        pytest.fail("the host could not keep the watchdog fed for 0.3 s in 3 attempts")
    assert any(t.servo_position > 560 for t in tels), "the servo never moved toward the goal"
    # the firmware's account: the first tick more than 5 periods after the last setpoint
    assert 10_000 < trip.last_cmd_age_us <= 12_000, trip
    assert trip.goal_position == 512 and trip.status & Status.SAFE and trip.status & Status.TORQUE_ENABLED
    _, off = c.wait_for(lambda m: isinstance(m, Telemetry) and not m.status & Status.TORQUE_ENABLED, 2.0)
    assert 1_000_000 <= off.timestamp_us - trip.timestamp_us <= 1_000_000 + 2000
    assert isinstance(c.mode(Mode.ARM), Ack)
    _, tel = c.telemetry()
    assert tel.status & Status.ARMED and not tel.status & Status.WATCHDOG
    c.close()
    e.stop()
    log = e.log_text()
    ev = servo_events(log)
    # what the servo received: goal 600, then legs straight (512), then torque off 1 s later, then on
    last_600 = max(i for i, x in enumerate(ev) if x[1:] == ("Goal Position", 600))
    straight = next(i for i in range(last_600, len(ev)) if ev[i][1:] == ("Goal Position", 512))
    limp = next(i for i in range(straight, len(ev)) if ev[i][1:] == ("Torque Enable", 0))
    torque_off_delay_ok(log, ev[straight][0], ev[limp][0])
    assert ev[-1][1:] == ("Torque Enable", 1)
    s = stats(log)
    assert s["servo"]["bus_contention"] == 0 and s["servo"]["tx_into_receive"] == 0, [l for l in log.splitlines() if "BUS" in l]


def test_refused_setpoints_are_answered_once_a_tick(emulator):
    """In SAFE, 376 of 500 setpoints were answered by NOT_ARMED here, all of them on the virtual
    bench (issue 19): now one a tick on both, and every one when the host sends one a tick."""
    c = BenchClient(emulator().path)
    c.handshake(timeout=3.0)
    assert isinstance(c.mode(Mode.SAFE), Ack)
    assert_refusals_once_a_tick(c)


def test_every_fresh_emulator_boots_with_its_own_boot_id(emulator):
    """The EEPROM's boot counter starts erased in each process; the firmware also hashes its
    uninitialised SRAM, which the harness fills from /dev/urandom at power-up."""
    ids = []
    for _ in range(2):
        c = BenchClient(emulator().path)
        ids.append(c.handshake(timeout=3.0).boot_id)
        c.close()
    assert ids[0] != ids[1], ids


def test_a_burst_at_line_rate_loses_whole_frames_not_the_rest(emulator):
    """200 setpoints back to back (42 ms at 1 Mbaud) to an armed device: more than its loop decodes.
    Its receive buffer drops whole frames when full, so the setpoints that get through keep coming
    through the burst: the watchdog never trips and the last applied is near the burst's end. When
    the buffer dropped single bytes as they found no room, every frame after the first ten was cut
    (last_cmd_seq stayed at 10) and the watchdog tripped 10 ms into the burst."""
    c = BenchClient(emulator().path)
    c.handshake(timeout=3.0)
    assert isinstance(c.mode(Mode.ARM), Ack)
    _, tel = c.telemetry(0.5)
    burst = bytearray()  # encoded first and written at once: a slow or loaded host must not spread the burst
    for i in range(200):
        msg = Setpoint(goal_position=500 + i % 50, answers_tick=tel.tick)
        msg.seq, c.seq = c.seq, (c.seq + 1) & 0xFFFF
        burst += encode(msg)
    view = memoryview(bytes(burst))
    while view:  # the port is non-blocking: the pty takes what fits, the rest when the emulator reads
        select.select([], [c.fd], [], 1.0)
        try:
            view = view[os.write(c.fd, view):]
        except BlockingIOError:
            pass
    last = c.seq - 1
    tels = [c.telemetry(0.5)[1] for _ in range(40)]
    c.close()
    assert not any(t.status & Status.WATCHDOG for t in tels[:25]), [hex(t.status) for t in tels]
    applied = [t.last_cmd_seq for t in tels]
    assert max(applied) >= last - 10, (last, applied)  # the burst's end got through, once the ring drained
    assert len(set(applied[:25])) >= 15, applied  # a new setpoint applied in most ticks of the burst


def test_corrupt_frames_are_rejected_by_the_firmware_decoder(emulator):
    """Every host frame corrupted on the wire (one flipped bit, or a byte replaced): the firmware's
    C decoder accepts none; with a third corrupted, exactly the intact HELLOs are answered."""
    e = emulator(rx_corrupt=1.0)
    c = BenchClient(e.path)
    c.wait_for(lambda m: isinstance(m, Telemetry), 2.0)  # past the INFO the firmware sends at boot
    with pytest.raises(HandshakeError, match="no INFO answer to HELLO"):
        c.handshake(timeout=0.6)
    with pytest.raises(LinkTimeout):
        c.mode(Mode.ARM, timeout=0.3)
    _, tel = c.telemetry(0.5)  # the firmware runs on, unarmed
    assert not tel.status & (Status.ARMED | Status.TORQUE_ENABLED)
    c.close()
    e.stop()
    s = stats(e.log_text())
    assert s["host_to_device"]["corrupted"] == s["host_to_device"]["frames"] >= 6
    assert not [x for x in servo_events(e.log_text()) if x[1:] == ("Torque Enable", 1)]

    e = emulator(rx_corrupt=0.3, seed=3)
    c = BenchClient(e.path)
    c.telemetry(1.0)
    for _ in range(60):
        c.send(Hello())
        time.sleep(0.005)
    time.sleep(0.1)
    infos = 0
    while True:
        got = c.read(0.05)
        if not got:
            break
        infos += sum(isinstance(m, Info) for _, m in got)
    c.close()
    e.stop()
    s = stats(e.log_text())
    assert 0 < s["host_to_device"]["corrupted"] < 60
    assert infos == 60 - s["host_to_device"]["corrupted"]


def test_stall_trips_the_firmware_watchdog(emulator):
    """The device stops sending (the host then stops commanding): the servo gets legs straight
    within 6 periods of the last setpoint and torque off 1 s later.

    The premise is checked, not assumed: the device must still be armed when the stall comes. A host
    starved > 10 ms while commanding trips the watchdog before it, in the 0.3 s before the stall
    comes. Its setpoints then go on into a SAFE device, each refused with a NOT_ARMED, and that
    stream keeps the 16 MHz firmware busy enough that host frames are decoded up to 7 ms after their
    last byte arrived (measured here; its torque-off timer runs from the decode): a different test.
    Such an attempt is repeated, up to 3."""
    for _ in range(3):
        e = emulator(stall_after=0.3, log_frames=True)
        c = BenchClient(e.path)
        c.handshake(timeout=3.0)
        assert isinstance(c.mode(Mode.ARM), Ack)
        with pytest.raises(LinkTimeout):
            answer(c, 5.0, 650)
        time.sleep(1.3)
        c.close()
        e.stop()
        log = e.log_text()
        stall = float(re.search(r"^t=([0-9.]+) FAULT stall", log, re.M).group(1))
        ev = servo_events(log)
        applied = [i for i, x in enumerate(ev) if x[1:] == ("Goal Position", 650)]  # none: tripped before the first
        straight = None
        if applied:
            straight = next((j for j in range(applied[-1], len(ev)) if ev[j][1:] == ("Goal Position", 512)), None)
        if straight is not None and ev[straight][0] > stall:
            break
    else:
        pytest.fail("the watchdog tripped before the stall in 3 attempts: the host could not keep it fed")
    limp = next(j for j in range(straight, len(ev)) if ev[j][1:] == ("Torque Enable", 0))
    last = max(t for t in host_frames(log) if t < ev[straight][0])
    # the watchdog's first tick more than 5 periods after the last setpoint was decoded, then the
    # tick's telemetry, then the 9-byte goal packet
    assert 0.010 <= ev[straight][0] - last <= 0.016, (last, ev[straight][0])
    torque_off_delay_ok(log, ev[straight][0], ev[limp][0])


def test_reboot_sends_a_new_info_and_comes_up_limp(emulator):
    e = emulator(reboot_after=0.3)
    c = BenchClient(e.path)
    first = c.handshake(timeout=3.0)
    assert isinstance(c.mode(Mode.ARM), Ack)
    _, info = c.wait_for(lambda m: isinstance(m, Info), 2.0)
    assert info.boot_id != first.boot_id  # the firmware's EEPROM boot counter moved on
    _, tel = c.telemetry(0.5)
    assert tel.tick < 10 and not tel.status & (Status.ARMED | Status.TORQUE_ENABLED)
    c.close()
    e.stop()
    log = e.log_text()
    assert "FAULT reboot" in log
    ev = servo_events(log)
    assert ev[-1][1:] == ("Torque Enable", 0) and ev[-1][0] > 0.3  # the rebooted firmware's first act


@pytest.mark.parametrize("fault", ["silent", "error"])
def test_servo_fault_is_reported_in_telemetry(emulator, fault):
    options = {"servo_silent_after": 0.2} if fault == "silent" else {"servo_error_after": 0.2, "servo_error_bits": 0x20}
    e = emulator(**options)
    c = BenchClient(e.path)
    c.handshake(timeout=3.0)
    assert isinstance(c.mode(Mode.ARM), Ack)
    _, err = c.wait_for(lambda m: isinstance(m, Error) and m.code == ErrorCode.SERVO_FAULT, 2.0)
    _, tel = c.telemetry(0.5)
    if fault == "silent":
        assert err.detail == 0x100
        assert tel.status & Status.SERVO_TIMEOUT and not tel.status & Status.SPEED_VALID
    else:
        assert err.detail == 0x20  # overload
        assert tel.servo_error == 0x20 and not tel.status & Status.SERVO_TIMEOUT
    c.close()
    e.stop()
    log = e.log_text()
    if fault == "error":
        # the servo's own alarm shutdown (register 18 = overheating | overload) drops the torque
        assert servo_events(log)[-1][1:] == ("Torque Enable", 0)
    else:
        assert stats(log)["servo"]["silenced"] > 0


def test_encoder_edges_follow_the_swinging_bar(emulator):
    """Armed with the legs straight, the bar is a compound pendulum released at 0.39 rad: the
    firmware's count must swing through zero to the other side and back, bounded by the start
    (no friction, energy conserved up to the servo's small hip motion). No setpoints are sent:
    the watchdog's SAFE holds the same legs-straight goal with the torque on, so the swing does
    not depend on this host's timing; a HELLO every 0.1 s keeps SAFE from timing out to limp."""
    q_u0 = 0.39
    e = emulator(q_u=q_u0)
    c = BenchClient(e.path)
    c.handshake(timeout=3.0)
    c.wait_for(lambda m: isinstance(m, Telemetry) and m.tick >= 60, 2.0)
    assert isinstance(c.mode(Mode.ARM), Ack)
    tels = []
    for i in range(750):
        tels.append(c.telemetry(0.5)[1])
        if i % 50 == 0:
            c.send(Hello())
    c.close()
    e.stop()
    assert all(t.status & Status.TORQUE_ENABLED and t.goal_position == 512 for t in tels)
    start = rad_to_encoder_counts(q_u0, 4096)
    enc = [t.encoder for t in tels]
    assert min(enc) < -0.8 * start and max(enc) <= start + 3
    # the period of small swings of this bar is about 0.8 s: within 1.5 s it came back past zero
    first_neg = next(i for i, x in enumerate(enc) if x < 0)
    assert any(x > 0 for x in enc[first_neg:])
    s = stats(e.log_text())
    assert s["encoder"]["late"] <= 3 and s["servo"]["bus_contention"] == 0


def test_profile_names_where_the_firmware_spends_its_cycles(emulator):
    """``profile=True``: the CPU's pc every 97 cycles, mapped to the ELF's functions by
    hil.emulator.profile. Checked against what the emulator counts on its own: the samples span its
    emulated time to within one sample, and each interrupt handler's cycles per event are those of a
    short handler, 40-250: per host byte in USART0's receive ISR (STATS host_to_device.bytes;
    measured 79), per encoder edge in INT4 + INT5 (STATS encoder.edges; 175: INT4's handler pushes
    16 registers and calls INT5's, the compiler merged the two same bodies), per Timer0 overflow (the
    Arduino core's millis, every 1024 us; 93). A wrong address mapping (words for bytes, another
    ELF) puts them far off or on no symbol at all."""
    from hil.emulator import profile

    e = emulator(q_u=0.39, profile=True)
    c = BenchClient(e.path)
    c.handshake(timeout=3.0)
    c.wait_for(lambda m: isinstance(m, Telemetry) and m.tick >= 60, 2.0)
    assert isinstance(c.mode(Mode.ARM), Ack)
    answer(c, 0.6, 512)  # legs straight: the bar swings from its start, the encoder's edges come
    c.close()
    e.stop()
    log = e.log_text()
    s, p = stats(log), profile.parse(log)
    assert p.every_cycles == 97 and p.f_cpu == 16_000_000 and p.elf is not None
    assert abs(p.seconds - s["emulated_s"]) < 97 / 16e6 + 1e-6, (p.seconds, s["emulated_s"])
    shares = profile.by_function(p)
    assert sum(x.samples for x in shares) == p.samples
    assert profile.UNKNOWN not in {x.function for x in shares}
    assert sum(x.us_per_tick for x in shares) == pytest.approx(2000)
    cycles = {x.function: x.samples * p.every_cycles for x in shares}
    per_byte = cycles["__vector_25 (USART0_RX)"] / s["host_to_device"]["bytes"]
    per_edge = (cycles.get("__vector_5 (INT4)", 0) + cycles.get("__vector_6 (INT5)", 0)) / s["encoder"]["edges"]
    per_overflow = cycles["__vector_23 (TIMER0_OVF)"] / (s["emulated_s"] * 16e6 / (64 * 256))
    assert s["host_to_device"]["bytes"] > 1000 and s["encoder"]["edges"] > 100, s
    for what, value in (("USART0_RX per byte", per_byte), ("INT4/5 per edge", per_edge), ("TIMER0_OVF", per_overflow)):
        assert 40 < value < 250, (what, value)
    # the CLI: the table, and a log without the line names the option that makes it
    out = subprocess.run([sys.executable, "-m", "hil.emulator.profile", str(e.log_path), "--top", "60"],
                         capture_output=True, text=True)
    assert out.returncode == 0 and "USART0_RX" in out.stdout and "samples, one per 97 cycles" in out.stdout, out.stderr
    plain = e.log_path.with_name("no_profile.log")
    plain.write_text(log.replace(" PROFILE ", " "))
    out = subprocess.run([sys.executable, "-m", "hil.emulator.profile", str(plain)], capture_output=True, text=True)
    assert out.returncode == 2 and "no PROFILE line" in out.stderr and "--profile" in out.stderr


def test_device_to_host_faults_are_counted_by_the_host_decoder(emulator):
    """Frame by frame (the harness logs each device frame and its fate; the firmware numbers its frames
    from 0 at boot): up to the last frame the host decoded, the host decoded exactly the frames
    neither dropped nor corrupted, and rejected every corrupted one. The count starts at the first
    frame decoded: pyserial's open() flushes what the pty held before it (the frames sent before
    this process got the port open), and a frame cut by that flush leaves a tail for the decoder to
    reject."""
    import serial

    from hil.protocol import Decoder

    e = emulator(tx_corrupt=0.05, tx_drop=0.05, seed=5, duration=1.5, log_frames=True)
    port = serial.Serial(e.path, 1_000_000, timeout=0.2)
    dec, seqs = Decoder(), []
    while True:
        try:
            data = port.read(4096)
        except serial.SerialException:
            break
        if not data and e.proc.poll() is not None:
            break
        seqs += [m.seq for m in dec.feed(data)]
    port.close()
    e.stop()
    fates = re.findall(r"^t=[0-9.]+ DEVICE frame of \d+ bytes wall [0-9.]+( dropped| corrupted)?$", e.log_text(), re.M)
    first, last = seqs[0], seqs[-1]
    assert first < 250  # the port was open within 0.5 s of the boot
    upto = fates[: last + 1]
    assert upto[first:].count(" dropped") > 0 and upto[first:].count(" corrupted") > 0
    assert seqs == [i for i, f in enumerate(upto) if f == "" and i >= first]
    assert upto[first:].count(" corrupted") <= sum(dec.rejected.values()) <= fates.count(" corrupted") + (first > 0)


def test_disconnect_closes_the_port(emulator):
    e = emulator(disconnect_after=0.2)
    c = BenchClient(e.path)
    c.handshake(timeout=3.0)
    assert isinstance(c.mode(Mode.ARM), Ack)
    with pytest.raises((LinkClosed, LinkTimeout)):
        for _ in range(1000):
            c.telemetry(0.2)
    c.close()
    assert e.proc.wait(5) == 0
    assert "FAULT disconnect" in e.log_text() and stats(e.log_text())["exit"] == "disconnect fault"


def test_bad_options_are_named(emulated_firmware, fmu_dir):
    with pytest.raises(ValueError, match=r"rx_drop must lie in \[0, 1\], got 2.*encoder_cpr must be > 0"):
        spawn(firmware=emulated_firmware, rx_drop=2, encoder_cpr=0)
    with pytest.raises(TypeError, match="unknown emulator option.*wobble.*options: inner_step"):
        spawn(firmware=emulated_firmware, wobble=1)
