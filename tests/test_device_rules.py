"""The rules of docs/hil-protocol.md that an independent host found unwritten or unchecked (issue 19),
checked against both devices the same way: the firmware's state machine (hil/firmware/device.c,
compiled for the host) and the virtual bench's (hil/virtual_bench/device.py). Each test runs once
per device with the same script, so the two stand-ins cannot drift apart on these rules.

Frames go in as wire bytes through each device's own decoder (the C one, hil.protocol.Decoder)
and replies are read back with the Python decoder, as a host reads them."""

from __future__ import annotations

import logging

import pytest
from firmware_c import call_bytes, compile_shim

from hil.protocol import (
    PROTOCOL_VERSION,
    Decoder,
    Error,
    ErrorCode,
    Hello,
    Mode,
    ModeCommand,
    Setpoint,
    Status,
    Telemetry,
    encode,
)
from hil.virtual_bench.device import Device

TICK = 2000  # us
SERVO_BITS = Status.SPEED_VALID | Status.LOAD_VALID | Status.SERVO_TIMEOUT | Status.SERVO_RANGE


@pytest.fixture(scope="module")
def so(tmp_path_factory):
    return compile_shim(tmp_path_factory.mktemp("rules"))


class CDev:
    """device.c behind tests/c/firmware_shim.c: the firmware's decoder and state machine."""

    def __init__(self, so) -> None:
        self.so = so
        self.h = so.shim_new(0xC0FFEE, 0, 5, 1000)
        self.dec = Decoder()

    def feed(self, wire: bytes, now_us: int) -> list:
        return self.dec.feed(call_bytes(self.so.shim_feed, self.h, wire, len(wire), now_us, 0))

    def tick(self, now_us: int, servo_bad: bool = False) -> Telemetry:
        # servo_bad: a tick whose servo reading sets a per-tick bit (no answer: SERVO_TIMEOUT)
        (t,) = self.dec.feed(call_bytes(self.so.shim_tick, self.h, now_us, 0, 0 if servo_bad else 1, 512, 0, 0, 0))
        return t

    def close(self) -> None:
        self.so.shim_free(self.h)


class PyDev:
    """The virtual bench's Device, fed as its main loop feeds it (hil/virtual_bench/bench.py)."""

    def __init__(self) -> None:
        logging.getLogger("virtual_bench").setLevel(logging.WARNING)
        # 1 s less half a microsecond: Python's float tick times land 1e-16 either side of 1 s
        self.dev = Device(0.0, 0.002, 4096, 5, 1.0 - 0.5e-6, PROTOCOL_VERSION, 0xC0FFEE)
        self.rx = Decoder()
        self.dec = Decoder()

    def feed(self, wire: bytes, now_us: int) -> list:
        now = now_us * 1e-6
        version_rejects = self.rx.rejected["version"]
        out = []
        for msg in self.rx.feed(wire):
            out += self.dev.handle(msg, now)
        if self.rx.rejected["version"] > version_rejects:
            out.append(self.dev.version_mismatch(self.rx.last_foreign_type or 0, self.rx.last_foreign_seq or 0, now))
        return self.dec.feed(b"".join(encode(m) for m in out))

    def tick(self, now_us: int, servo_bad: bool = False) -> Telemetry:
        # servo_bad: a tick whose servo reading sets a per-tick bit (out of range: SERVO_RANGE)
        now = now_us * 1e-6
        self.dev.check_watchdog(now)
        (t,) = self.dec.feed(encode(self.dev.telemetry(now, 0, 0x0FFF if servo_bad else 512, 0, 0, servo_bad)))
        return t

    def close(self) -> None:
        pass


@pytest.fixture(params=["firmware", "virtual_bench"])
def dev(request, so):
    d = CDev(so) if request.param == "firmware" else PyDev()
    d.seq = 0
    yield d
    d.close()


def send(d, msg, now_us: int) -> list:
    msg.seq, d.seq = d.seq, d.seq + 1
    return d.feed(encode(msg), now_us)


def safe_at(d, now_us: int) -> None:
    send(d, ModeCommand(mode=Mode.SAFE), now_us)


def torque_off_tick(d, first_k: int, last_k: int) -> int | None:
    """The first tick in first_k..last_k whose telemetry shows the torque off."""
    for k in range(first_k, last_k + 1):
        if not d.tick(k * TICK).status & Status.TORQUE_ENABLED:
            return k
    return None


# ---------------------------------------------------------------- the SAFE -> TORQUE_OFF timer
@pytest.mark.parametrize("frame", ["refused setpoint", "hello", "host error", "refused mode"])
def test_every_valid_host_frame_restarts_the_torque_off_timer(dev, frame):
    """A valid host frame is one the decoder accepts, whatever the device then does with it."""
    safe_at(dev, 0)
    msg = {"refused setpoint": Setpoint(goal_position=600), "hello": Hello(),
           "host error": Error(code=ErrorCode.BAD_ARGUMENT), "refused mode": ModeCommand(mode=9)}[frame]
    for k in range(1, 250):  # 0.5 s in SAFE
        dev.tick(k * TICK)
    send(dev, msg, 250 * TICK + 300)
    assert torque_off_tick(dev, 250, 750) is None  # 1 s after SAFE (tick 500): still on
    assert torque_off_tick(dev, 751, 1200) == 751  # the first tick at or after 1 s from the frame's arrival


@pytest.mark.parametrize("damage", ["crc", "version", "type", "length"])
def test_frames_the_decoder_rejects_do_not_restart_the_torque_off_timer(dev, damage):
    safe_at(dev, 0)
    for k in range(1, 250):
        dev.tick(k * TICK)
    msg = Setpoint(goal_position=600, seq=dev.seq, version=PROTOCOL_VERSION + (damage == "version"))
    wire = bytearray(encode(msg))
    if damage == "crc":
        wire[5] ^= 0x04
    elif damage in ("type", "length"):
        from cobs import cobs

        from hil.protocol import crc32

        body = bytearray(cobs.decode(bytes(wire[1:-1])))
        if damage == "type":
            body[1] = 0x7F  # no such type
        else:
            body = body[:-5] + body[-4:]  # a byte short of a SETPOINT
        body[-4:] = crc32(bytes(body[:-4])).to_bytes(4, "little")
        wire = bytearray(b"\x00" + cobs.encode(bytes(body)) + b"\x00")
    dev.feed(bytes(wire), 250 * TICK + 300)
    assert torque_off_tick(dev, 250, 1200) == 500  # 1 s after SAFE, as if nothing came


# ---------------------------------------------------------------- NOT_ARMED's detail
def test_not_armed_detail_is_the_state_bits_without_the_servo_reading_bits(dev):
    send(dev, ModeCommand(mode=Mode.SET_ENCODER_ZERO), 10)
    safe_at(dev, 20)
    t = dev.tick(TICK, servo_bad=True)
    assert t.status & SERVO_BITS & ~(Status.SPEED_VALID | Status.LOAD_VALID)  # that tick's reading was bad
    (err,) = send(dev, Setpoint(goal_position=600), TICK + 100)
    assert err.code == ErrorCode.NOT_ARMED
    assert err.detail == Status.SAFE | Status.TORQUE_ENABLED | Status.ENCODER_ZEROED
    assert err.detail == t.status & ~SERVO_BITS


# ---------------------------------------------------------------- an ERROR from the host
def test_a_host_error_is_never_answered_and_changes_nothing(dev):
    send(dev, ModeCommand(mode=Mode.ARM), 10)
    send(dev, Setpoint(goal_position=600), 20)
    before = dev.tick(TICK)
    assert send(dev, Error(code=ErrorCode.BAD_ARGUMENT, ref_type=0x10, ref_seq=before.seq, detail=7), TICK + 100) == []
    after = dev.tick(2 * TICK)
    assert (after.status, after.goal_position, after.last_cmd_seq) == (before.status, before.goal_position, before.last_cmd_seq)
    # nor is it a command: the watchdog runs from the last setpoint
    send(dev, Error(code=ErrorCode.NOT_ARMED), 4 * TICK + 100)
    for k in range(3, 6):
        assert dev.tick(k * TICK).status & Status.ARMED
    assert dev.tick(6 * TICK).status & Status.WATCHDOG  # more than 5 periods after the setpoint at 20 us


# ---------------------------------------------------------------- VERSION_MISMATCH's reference
@pytest.mark.parametrize("msg", [Hello(seq=99), ModeCommand(mode=Mode.ARM, seq=0xBEEF)])
def test_version_mismatch_names_the_refused_frames_type_and_seq(dev, msg):
    msg.version = PROTOCOL_VERSION + 1
    (err,) = dev.feed(encode(msg), 100)
    assert (err.code, err.detail) == (ErrorCode.VERSION_MISMATCH, PROTOCOL_VERSION)
    assert (err.ref_type, err.ref_seq) == (int(msg.TYPE), msg.seq)
    assert not dev.tick(TICK).status & Status.ARMED  # and it was not applied


# ---------------------------------------------------------------- SETPOINT's answers_tick
def test_a_setpoint_answering_a_tick_not_sent_yet_is_refused(dev):
    send(dev, ModeCommand(mode=Mode.ARM), 10)
    t = dev.tick(TICK)  # tick 0 sent: the next is 1
    (err,) = send(dev, Setpoint(goal_position=600, answers_tick=t.tick + 1), TICK + 100)
    assert (err.code, err.detail, err.ref_type) == (ErrorCode.BAD_ARGUMENT, t.tick + 1, int(Setpoint.TYPE))
    far = send(dev, Setpoint(goal_position=600, answers_tick=0xFFFF_FFF0), TICK + 200)  # 2^31 ahead or more: the past
    assert far == []
    t = dev.tick(2 * TICK)
    assert (t.goal_position, t.last_cmd_seq) == (600, dev.seq - 1)  # the second, not the first
    (err,) = send(dev, Setpoint(goal_position=700, answers_tick=0x7FFF_FFFF), 2 * TICK + 100)  # ahead by 2^31 - 2
    assert err.code == ErrorCode.BAD_ARGUMENT and err.detail == 0x7FFF_FFFF
    assert send(dev, Setpoint(goal_position=650, answers_tick=0), 2 * TICK + 200) == []  # an old tick: applied
    assert dev.tick(3 * TICK).goal_position == 650


def test_a_refused_answers_tick_is_no_command_for_the_watchdog(dev):
    send(dev, ModeCommand(mode=Mode.ARM), 10)
    for k in range(1, 6):
        t = dev.tick(k * TICK)
        assert t.status & Status.ARMED
        assert send(dev, Setpoint(goal_position=600, answers_tick=t.tick + 5), k * TICK + 100)[0].code == ErrorCode.BAD_ARGUMENT
    assert dev.tick(6 * TICK).status & Status.WATCHDOG  # more than 5 periods since ARM at 10 us


# ---------------------------------------------------------------- refusals answered once a tick
def test_at_most_one_refused_setpoint_is_answered_per_tick(dev):
    safe_at(dev, 10)
    answered = []
    for k in range(1, 6):
        t = dev.tick(k * TICK)
        replies = [send(dev, Setpoint(goal_position=600, answers_tick=t.tick), k * TICK + 100 * i) for i in range(1, 4)]
        answered.append([len(r) for r in replies])
    assert answered == [[1, 0, 0]] * 5  # the first after each telemetry
    send(dev, ModeCommand(mode=Mode.ARM), 6 * TICK)
    t = dev.tick(7 * TICK)  # NOT_ARMED and BAD_ARGUMENT share the one answer a tick
    (err,) = send(dev, Setpoint(goal_position=600, answers_tick=t.tick + 1), 7 * TICK + 100)
    assert err.code == ErrorCode.BAD_ARGUMENT
    assert send(dev, Setpoint(goal_position=600, answers_tick=t.tick + 2), 7 * TICK + 200) == []
    assert send(dev, Setpoint(goal_position=610, answers_tick=t.tick), 7 * TICK + 300) == []  # accepted: no answer anyway
    assert dev.tick(8 * TICK).goal_position == 610


# ---------------------------------------------------------------- INFO names the HELLO it answers
def test_info_names_the_hello_it_answers_and_the_boot_info_none(dev, so):
    (info,) = send(dev, Hello(), 100)
    (again,) = send(dev, Hello(), 200)
    assert (info.ref_type, info.ref_seq, again.ref_type, again.ref_seq) == (Hello.TYPE, 0, Hello.TYPE, 1)
    if isinstance(dev, CDev):
        (boot,) = dev.dec.feed(call_bytes(so.shim_info, dev.h, 300))
    else:
        (boot,) = dev.dec.feed(encode(dev.dev.info(300e-6)))  # what the bench sends at boot and after a reboot
    assert (boot.ref_type, boot.ref_seq, boot.boot_id) == (0, 0, info.boot_id)
