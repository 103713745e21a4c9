"""hil/firmware/device.c (the firmware's state machine) on the host: the watchdog timing to the
microsecond, the torque-off timeout, recovery on ARM, and tick-by-tick agreement with the virtual
bench's Python Device (hil/virtual_bench/device.py) on random command scripts. Every frame is read
back with the Python decoder."""

from __future__ import annotations

import random

import pytest
from firmware_c import call_bytes, compile_shim

from hil.protocol import (
    PROTOCOL_VERSION,
    Ack,
    Decoder,
    Error,
    ErrorCode,
    Hello,
    Info,
    Mode,
    ModeCommand,
    Setpoint,
    Status,
    Telemetry,
    encode,
)
from hil.virtual_bench.device import Device

TICK = 2000  # us
DIRTY_GOAL, DIRTY_TORQUE = 1, 2


@pytest.fixture(scope="module")
def so(tmp_path_factory):
    return compile_shim(tmp_path_factory.mktemp("dev"))


class CDevice:
    def __init__(self, so, now_us: int = 0, watchdog_ticks: int = 5, torque_off_ms: int = 1000) -> None:
        self.so = so
        self.h = so.shim_new(0xC0FFEE, now_us, watchdog_ticks, torque_off_ms)
        self.dec = Decoder()
        self.seq = 0

    def send(self, msg, now_us: int, raw: int = 0) -> list:
        msg.seq, self.seq = self.seq, self.seq + 1
        wire = encode(msg)
        return self.dec.feed(call_bytes(self.so.shim_feed, self.h, wire, len(wire), now_us, raw))

    def tick(self, now_us: int, raw: int = 0, answered: int = 1, pos: int = 512, err: int = 0) -> Telemetry:
        (t,) = self.dec.feed(call_bytes(self.so.shim_tick, self.h, now_us, raw, answered, pos, 0, 0, err))
        return t

    def dirty(self) -> int:
        return self.so.shim_take_dirty(self.h)

    def close(self) -> None:
        self.so.shim_free(self.h)


@pytest.fixture
def dev(so):
    d = CDevice(so)
    yield d
    d.close()


def test_hello_info_and_refusals(dev):
    (info,) = dev.send(Hello(), 100)
    assert isinstance(info, Info)
    assert (info.tick_us, info.watchdog_ticks, info.torque_off_ms, info.encoder_cpr) == (2000, 5, 1000, 4096)
    assert (info.servo_center, info.servo_min, info.servo_max, info.boot_id) == (512, 204, 820, 0xC0FFEE)
    (err,) = dev.send(Setpoint(goal_position=600), 200)
    assert isinstance(err, Error) and err.code == ErrorCode.NOT_ARMED
    (err,) = dev.send(ModeCommand(mode=9), 300)
    assert isinstance(err, Error) and err.code == ErrorCode.BAD_ARGUMENT and err.detail == 9
    assert dev.send(Error(code=ErrorCode.BAD_ARGUMENT), 350) == []  # a host ERROR is never answered
    (err,) = dev.send(Ack(acked_type=1), 360)  # a type the host must not send
    assert isinstance(err, Error) and err.code == ErrorCode.BAD_ARGUMENT and err.detail == int(Ack.TYPE)
    wire = bytearray(encode(Hello(version=PROTOCOL_VERSION + 1)))
    (err,) = dev.dec.feed(call_bytes(dev.so.shim_feed, dev.h, bytes(wire), len(wire), 400, 0))
    assert isinstance(err, Error) and err.code == ErrorCode.VERSION_MISMATCH and err.detail == PROTOCOL_VERSION
    wire = bytearray(encode(ModeCommand(mode=Mode.ARM)))
    wire[5] ^= 0x04  # corrupted on the wire: the C decoder rejects it, nothing happens
    assert dev.dec.feed(call_bytes(dev.so.shim_feed, dev.h, bytes(wire), len(wire), 500, 0)) == []
    assert dev.so.shim_rejected(dev.h) == 2 and dev.so.shim_torque(dev.h) == 0


def test_arm_setpoints_clamp_and_encoder_zero(dev):
    assert dev.dirty() == DIRTY_GOAL | DIRTY_TORQUE  # boot: torque off and goal centred are written
    (ack,) = dev.send(ModeCommand(mode=Mode.SET_ENCODER_ZERO), 10, raw=77)
    assert isinstance(ack, Ack)
    assert dev.tick(TICK, raw=80).encoder == 3
    (ack,) = dev.send(ModeCommand(mode=Mode.ARM), TICK + 10)
    assert isinstance(ack, Ack) and dev.dirty() == DIRTY_TORQUE and dev.so.shim_torque(dev.h) == 1
    assert dev.send(Setpoint(goal_position=900), TICK + 20) == []
    t = dev.tick(2 * TICK)
    assert t.goal_position == 820 and t.status & Status.GOAL_CLAMPED and t.status & Status.ARMED
    assert t.last_cmd_age_us == 2 * TICK - TICK - 20
    assert dev.dirty() == DIRTY_GOAL
    (err,) = dev.send(ModeCommand(mode=Mode.SET_ENCODER_ZERO), 2 * TICK + 5)
    assert isinstance(err, Error) and err.code == ErrorCode.BAD_STATE


@pytest.mark.parametrize("last_cmd_offset", [1, 700, 1999])
def test_watchdog_trips_within_five_periods_then_torque_off_after_one_second(dev, last_cmd_offset):
    dev.send(ModeCommand(mode=Mode.ARM), 0)
    last = 0
    for k in range(1, 50):  # commands each tick until tick 49, then silence
        last = k * TICK + last_cmd_offset
        dev.tick(k * TICK)
        dev.send(Setpoint(goal_position=700), last)
    dev.dirty()
    tripped_at = None
    for k in range(50, 60):
        t = dev.tick(k * TICK)
        if t.status & Status.WATCHDOG:
            tripped_at = k * TICK
            break
    assert tripped_at is not None
    assert 5 * TICK < tripped_at - last <= 6 * TICK  # "no valid command for 5 periods", seen at the next tick
    assert t.goal_position == 512 and t.status & Status.SAFE and t.status & Status.TORQUE_ENABLED and not t.status & Status.ARMED
    assert dev.dirty() == DIRTY_GOAL  # legs straight is written to the servo in that tick
    k = tripped_at // TICK
    while True:
        k += 1
        t = dev.tick(k * TICK)
        if not t.status & Status.TORQUE_ENABLED:
            break
    assert k * TICK - tripped_at == 1_000_000  # the first tick at or after 1 s in SAFE
    assert dev.dirty() == DIRTY_TORQUE and not t.status & Status.SAFE
    dev.send(ModeCommand(mode=Mode.ARM), k * TICK + 5)
    t = dev.tick((k + 1) * TICK)
    assert t.status & Status.ARMED and t.status & Status.TORQUE_ENABLED and not t.status & Status.WATCHDOG


def test_a_tick_served_late_reports_the_sample_of_its_timer_match(dev):
    """The firmware latches the encoder and the instant at Timer1's match (in the interrupt) and
    serves the tick when its loop gets to it. A setpoint decoded in between belongs to the next
    tick: telemetry k carries the match's instant and count and the setpoint before, and the
    watchdog does not read the later setpoint as a negative (wrapped, huge) age."""
    dev.tick(0)  # telemetry 0, which the setpoints answer (one answering a tick not sent yet is refused)
    dev.send(ModeCommand(mode=Mode.ARM), 0)
    dev.send(Setpoint(goal_position=600), 1000)  # seq 1
    t = dev.tick(2000, raw=4)
    assert (t.timestamp_us, t.encoder, t.last_cmd_seq, t.last_cmd_age_us) == (2000, 4, 1, 1000)
    for k in range(2, 6):  # every setpoint decoded 700 us after its tick's match, before that tick is served
        dev.send(Setpoint(goal_position=600 + k), k * TICK + 700)  # seq k
        t = dev.tick(k * TICK, raw=4 + k)  # the sample of the match at k * TICK
        assert (t.timestamp_us, t.encoder, t.last_cmd_seq) == (k * TICK, 4 + k, k - 1)
        assert t.last_cmd_age_us == (TICK - 700 if k > 2 else 3000)
        assert t.status & Status.ARMED and not t.status & Status.WATCHDOG
    t = dev.tick(6 * TICK)
    assert (t.last_cmd_seq, t.last_cmd_age_us) == (5, TICK - 700)
    # the same late decode, of the only command since ARM: no command yet at the sample instant
    dev.send(ModeCommand(mode=Mode.SAFE), 7 * TICK)
    dev.send(ModeCommand(mode=Mode.ARM), 8 * TICK + 500)
    t = dev.tick(8 * TICK)
    assert not t.status & Status.WATCHDOG


def test_host_frames_in_safe_keep_the_torque_on(dev):
    dev.send(ModeCommand(mode=Mode.SAFE), 0)
    for k in range(1, 1000):
        dev.tick(k * TICK)
        if k % 100 == 0:
            dev.send(Hello(), k * TICK + 3)
    assert dev.tick(1000 * TICK).status & Status.TORQUE_ENABLED
    assert not dev.tick(1000 * TICK + 900_000).status & Status.TORQUE_ENABLED  # 1 s after the last HELLO (at 0.9 s)


def test_servo_reading_bits(dev):
    assert dev.tick(TICK, answered=0).status & Status.SERVO_TIMEOUT
    t = dev.tick(2 * TICK, pos=0x0FFF, err=0x20)
    assert t.status & Status.SERVO_RANGE and t.servo_error == 0x20 and t.status & Status.SPEED_VALID


@pytest.mark.slow
def test_agrees_with_the_virtual_bench_device(so):
    """The same random script (commands, gaps, modes) into both devices: tick by tick the same
    status bits, goal, encoder and last command, and replies of the same types and codes."""
    import logging

    logging.getLogger("virtual_bench").setLevel(logging.WARNING)
    rng = random.Random(7)
    seen = set()
    for trial in range(5):
        c = CDevice(so)
        # 1 s less half a microsecond: the C device counts whole microseconds, while Python's float
        # differences of tick times land 1e-16 either side of exactly 1 s (1.142 - 0.142 < 1.0)
        py = Device(0.0, 0.002, 4096, 5, 1.0 - 0.5e-6, PROTOCOL_VERSION, 0xC0FFEE)
        raw = 0
        silent_until = 0
        for k in range(1, 1500):
            t_us = k * TICK
            if k >= silent_until and rng.random() < 0.01:
                silent_until = k + rng.randrange(3, 700)  # the host goes quiet: watchdog, then torque off
            for _ in range(rng.choice([0, 1, 1, 1, 2]) if k >= silent_until else 0):
                at = t_us - TICK + rng.randrange(1, TICK - 1)  # between ticks, never on a boundary
                r = rng.random()
                if r < 0.85:
                    # mostly the last tick sent (k - 2), sometimes an older one or one not sent yet
                    answers = max(0, k - 2 + rng.choice([-3, 0, 0, 0, 0, 1]))
                    msg = Setpoint(goal_position=rng.randrange(100, 950), answers_tick=answers)
                elif r < 0.97:
                    msg = ModeCommand(mode=rng.choice([Mode.ARM, Mode.ARM, Mode.SAFE, Mode.TORQUE_OFF, Mode.SET_ENCODER_ZERO]))
                else:
                    msg = Hello()
                py_msg = type(msg)(**{n: getattr(msg, n) for n in msg.payload_names()})
                py_msg.seq = c.seq
                got_c = c.send(msg, at, raw)
                got_py = py.handle(py_msg, at * 1e-6)
                kinds = [[(type(m), getattr(m, "code", None)) for m in got] for got in (got_c, got_py)]
                assert kinds[0] == kinds[1], (trial, k)
            raw += rng.randrange(-5, 6)
            py.check_watchdog(t_us * 1e-6)
            tp = py.telemetry(t_us * 1e-6, raw, 512, 0, 0, False)
            tc = c.tick(t_us, raw=raw)
            keep = ~int(Status.SPEED_VALID | Status.LOAD_VALID)
            assert (tc.status & keep, tc.goal_position, tc.encoder, tc.last_cmd_seq, tc.tick) == \
                (tp.status & keep, tp.goal_position, tp.encoder, tp.last_cmd_seq, tp.tick), (trial, k)
            seen.add(tc.status & (Status.WATCHDOG | Status.TORQUE_ENABLED | Status.ARMED | Status.SAFE | Status.GOAL_CLAMPED))
        c.close()
    # the script went through every state: armed, clamped, watchdog-safe, watchdog-limp, limp
    assert {Status.ARMED | Status.TORQUE_ENABLED, Status.ARMED | Status.TORQUE_ENABLED | Status.GOAL_CLAMPED,
            Status.WATCHDOG | Status.SAFE | Status.TORQUE_ENABLED, Status.WATCHDOG, 0} <= \
        {s & ~Status.GOAL_CLAMPED if s & Status.WATCHDOG else s for s in seen}
