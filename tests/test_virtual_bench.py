"""The virtual bench over a real pseudo-terminal, with the real FMUs, driven by a host client on
pyserial: handshake, encoder zero, arm, setpoint tracking, the watchdog and each fault's outcome.

Timing in these tests is read from the device's own tick counter and timestamps, never from
assertions on the test machine's speed; the bench runs SCHED_FIFO where permitted."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path

import pytest

from hil.client import BenchClient, LinkClosed, LinkTimeout, ProtocolVersionError
from hil.protocol import (
    PROTOCOL_VERSION,
    Ack,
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
    rad_to_encoder_counts,
)
from hil.virtual_bench import spawn
from tests.hil_support import assert_refusals_once_a_tick
from tests.realtime import realtime

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parent.parent


class BenchFactory:
    """``bench_factory(**options)`` starts a virtual bench logging to ``tmp_path/bench<n>.log``;
    every bench still running is stopped at the end (and by ``stop_all()``, for tests/realtime.py)."""

    def __init__(self, tmp_path: Path) -> None:
        self.tmp_path = tmp_path
        self.started: list = []

    def __call__(self, **options):
        b = spawn(log_path=self.tmp_path / f"bench{len(self.started)}.log", **options)
        self.started.append(b)
        return b

    def stop_all(self) -> None:
        for b in self.started:
            b.stop()


@pytest.fixture
def bench_factory(fmu_dir, tmp_path):
    factory = BenchFactory(tmp_path)
    yield factory
    factory.stop_all()


def answer(client: BenchClient, seconds: float, goal) -> list[Telemetry]:
    """The host loop: answer every telemetry with a setpoint (``goal(t) -> counts``)."""
    out = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        _, tel = client.telemetry(0.5)
        out.append(tel)
        client.send(Setpoint(goal_position=goal(time.monotonic() - t0), answers_tick=tel.tick))
    return out


def telemetries_into(out: list[Telemetry]):
    """A ``wait_for`` ``other`` that keeps the telemetries passed over: the device's ticks before the one waited for."""
    return lambda _t, m: out.append(m) if isinstance(m, Telemetry) else None


@realtime(stall_ms=10)
def test_handshake_zero_arm_and_track_a_step(bench_factory):
    """The watchdog is relaxed to 50 periods here: the host is this test process at normal
    priority on a shared machine, and this test is about tracking, not about its deadlines."""
    q_u0 = 0.3
    b = bench_factory(q_u=q_u0, watchdog_ticks=50)
    c = BenchClient(b.path)
    info = c.handshake()
    assert (info.version, info.encoder_cpr, info.servo_model, info.servo_center, info.servo_min, info.servo_max, info.tick_us,
            info.watchdog_ticks, info.torque_off_ms) == (PROTOCOL_VERSION, 4096, 24, 512, 204, 820, 2000, 50, 1000)
    # before arming: torque off, the bar held at its start; encoder zero moves the count to 0
    _, tel = c.telemetry()
    assert tel.encoder == rad_to_encoder_counts(q_u0, 4096) and not tel.status & Status.TORQUE_ENABLED
    assert isinstance(c.mode(Mode.SET_ENCODER_ZERO), Ack)
    _, tel = c.telemetry()
    assert tel.encoder == 0 and tel.status & Status.ENCODER_ZEROED
    assert isinstance(c.mode(Mode.ARM), Ack)
    # 2 s of setpoints: legs straight for 0.3 s, then a step of +150 counts (44 deg)
    tels = answer(c, 2.0, lambda t: 512 if t < 0.3 else 662)
    ticks = [t.tick for t in tels]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), "telemetry skipped or repeated a tick"
    # for the whole 2 s, less the ~0.1 s before the first, on the device's clock: a count of ticks
    # would fall short by each overrun's ticks, which the clock re-anchors past (a bench 11 ms
    # late loses 5 ticks of 2 ms)
    assert tels[-1].timestamp_us - tels[0].timestamp_us >= 1.8e6, (len(tels), tels[0], tels[-1])
    dt = [(b2.timestamp_us - a.timestamp_us) for a, b2 in pairwise(tels)]
    # the device's own clock: the median period, as a tick later than a whole period re-anchors the
    # clock instead of catching up (hil/virtual_bench/pacing.py), so that machine stalls
    # lengthen the mean, not the clock
    assert sorted(dt)[len(dt) // 2] == pytest.approx(2000, abs=20)
    assert all(t.status & Status.ARMED and t.status & Status.TORQUE_ENABLED and not t.status & Status.WATCHDOG for t in tels)
    step = next(i for i, t in enumerate(tels) if t.goal_position == 662)
    assert abs(tels[step - 1].servo_position - 512) <= 2
    after_1s = [t for t in tels[step:] if t.tick - tels[step].tick >= 500]
    assert after_1s and all(abs(t.servo_position - 662) <= 5 for t in after_1s), [t.servo_position for t in after_1s[:5]]
    # the bar swings in reaction to the leg: plausible, bounded angles
    q = [2 * math.pi * t.encoder / 4096 for t in tels]
    assert max(q) - min(q) > 0.05 and max(abs(x + q_u0) for x in q) < math.pi
    # armed (again: this process, at normal priority, once took over 100 ms to get through the checks
    # above, and the watchdog rightly tripped meanwhile; ARM is accepted from every state), zeroing is refused
    assert isinstance(c.mode(Mode.ARM), Ack)
    err = c.mode(Mode.SET_ENCODER_ZERO)
    assert isinstance(err, Error) and err.code == ErrorCode.BAD_STATE
    assert isinstance(c.mode(Mode.SAFE), Ack)
    _, tel = c.telemetry()
    assert tel.status & Status.SAFE and tel.goal_position == 512 and not tel.status & Status.ARMED
    c.send(Setpoint(goal_position=600, answers_tick=tel.tick))
    _, err = c.wait_for(lambda m: isinstance(m, Error), 0.5)
    assert err.code == ErrorCode.NOT_ARMED
    assert isinstance(c.mode(Mode.TORQUE_OFF), Ack)
    _, tel = c.telemetry()
    assert not tel.status & (Status.TORQUE_ENABLED | Status.SAFE | Status.ARMED)
    c.close()
    assert b.stop() == 0
    log = b.log_text()
    for line in ("MODE SET_ENCODER_ZERO (raw count 196 reads 0)", "MODE ARM", "SET_ENCODER_ZERO refused", "MODE SAFE (command)",
                 "MODE TORQUE_OFF (command)", "STATS"):
        assert line in log, line


def test_watchdog_trips_after_5_periods_then_torque_off_and_arm_recovers(bench_factory):
    b = bench_factory(torque_off_delay=0.3)
    c = BenchClient(b.path)
    c.handshake()
    # a host starved, or a stop of the machine, of 10 ms or more while commanding trips the watchdog
    # early: re-arm and try again. 0.05 s of setpoints (25 ticks) and up to 10 tries: under
    # tests/machine_stops.py's 5-12 ms stops every 0.1 s, 0.2 s and 3 tries failed 2 runs in 4
    for attempt in range(10):  # noqa: B007  (read after the loop: the ARMs sent)
        assert isinstance(c.mode(Mode.ARM), Ack)
        tels = answer(c, 0.05, lambda t: 512)
        last_seq = (c.seq - 1) & 0xFFFF  # the last setpoint sent
        before_trip: list[Telemetry] = []
        _, trip = c.wait_for(lambda m: isinstance(m, Telemetry) and m.status & Status.WATCHDOG, 1.0,
                             telemetries_into(before_trip))
        # retried: a host starved while commanding, or a stop right after the last setpoint (no tick between)
        if trip.last_cmd_seq == last_seq and not any(t.status & Status.WATCHDOG for t in tels) and before_trip:
            break
    else:
        pytest.fail("the host could not keep the watchdog fed for 0.05 s in 10 attempts")
    # the device's own account, on its own clock: the trip came at the first tick more than 5
    # periods after the last setpoint arrived, so the tick before it was within them. Why the tick
    # before and not "at most 12.5 ms": a stop of the machine makes the trip's tick late by the stop
    # (and so the torque-off's: seen under tests/machine_stops.py, 308.5 ms for 300 + 4); the ticks'
    # own ages and stamps say what the device decided, stop or not. (Ages are whole us, cut down;
    # a difference of two stamps cut down is cut down too, within 1 us: the bounds below hold.)
    prev = before_trip[-1]
    assert prev.tick == trip.tick - 1 and prev.last_cmd_seq == trip.last_cmd_seq, (prev, trip)
    assert prev.last_cmd_age_us <= 10_000 <= trip.last_cmd_age_us, (prev, trip)
    assert trip.status & Status.SAFE and trip.goal_position == 512 and trip.status & Status.TORQUE_ENABLED
    in_safe: list[Telemetry] = []
    _, off = c.wait_for(lambda m: isinstance(m, Telemetry) and not m.status & Status.TORQUE_ENABLED, 2.0,
                        telemetries_into(in_safe))
    # torque off at the first tick 0.3 s or more after the trip (no host frame came since)
    assert in_safe[-1].tick == off.tick - 1, (in_safe[-1], off)
    assert in_safe[-1].timestamp_us - trip.timestamp_us <= 300_000 <= off.timestamp_us - trip.timestamp_us, (in_safe[-1], off)
    assert off.status & Status.WATCHDOG  # stays set until the next ARM
    assert isinstance(c.mode(Mode.ARM), Ack)
    _, tel = c.telemetry()
    assert tel.status & Status.ARMED and tel.status & Status.TORQUE_ENABLED and not tel.status & Status.WATCHDOG
    c.close()
    b.stop()
    log = b.log_text()
    assert log.index("WATCHDOG tripped") < log.index("MODE SAFE (watchdog)") \
        < log.index("MODE TORQUE_OFF (no host frame for 0.3 s in SAFE)")
    assert log.count("MODE ARM") == attempt + 2


@realtime(stall_ms=5)
def test_drops_and_corruption_are_counted_not_accepted(bench_factory):
    b = bench_factory(drop=0.05, corrupt=0.05, seed=3)
    c = BenchClient(b.path)
    c.handshake()
    assert isinstance(c.mode(Mode.ARM), Ack)
    tels = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.5:
        try:
            _, tel = c.telemetry(0.05)
        except LinkTimeout:
            continue
        tels.append(tel)
        c.send(Setpoint(goal_position=512, answers_tick=tel.tick))
    span = tels[-1].tick - tels[0].tick + 1
    missing = span - len(tels)
    assert [t.tick for t in tels] == sorted({t.tick for t in tels})  # no duplicates, in order
    assert 0.04 * span < missing < 0.18 * span, (missing, span)  # ~10% lost: 5% dropped + 5% corrupted
    rejected = c.decoder.rejected_total
    assert 0.02 * span < rejected < 0.15 * span, dict(c.decoder.rejected)
    assert c.decoder.rejected["crc"] + c.decoder.rejected["cobs"] + c.decoder.rejected["length"] == rejected
    assert all(t.servo_position <= 1023 for t in tels)


def test_disconnect_closes_the_pty_and_removes_the_link(bench_factory, tmp_path):
    link = tmp_path / "ttyBENCH"
    b = bench_factory(link=link, disconnect_after=0.3)
    assert link.is_symlink() and os.readlink(link) == b.path
    c = BenchClient(str(link))
    c.handshake()
    c.mode(Mode.ARM)
    with pytest.raises(LinkClosed, match="the port was closed"):
        answer(c, 3.0, lambda t: 512)
    b.proc.wait(5)
    assert b.proc.returncode == 0 and not link.exists()
    assert "FAULT disconnect" in b.log_text()


@realtime(stall_ms=5)
def test_reboot_sends_a_new_info_and_comes_up_limp(bench_factory):
    b = bench_factory(reboot_after=0.3)
    c = BenchClient(b.path)
    first = c.handshake()
    c.mode(Mode.ARM)
    t0 = time.monotonic()
    new = after = None  # the new INFO, and the first telemetry after it (from the same stream)
    while time.monotonic() - t0 < 2.0 and after is None:
        for _, m in c.read(0.1):
            if isinstance(m, Info):
                new = m
            elif isinstance(m, Telemetry) and new is None:
                c.send(Setpoint(goal_position=512, answers_tick=m.tick))
            elif isinstance(m, Telemetry) and after is None:
                after = m
    assert new is not None and new.boot_id != first.boot_id
    assert after is not None and after.tick == 0 and not after.status & (Status.TORQUE_ENABLED | Status.ARMED)
    assert "FAULT reboot" in b.log_text()


@realtime(stall_ms=5)
def test_stall_stops_telemetry_and_the_device_watchdog_trips(bench_factory):
    b = bench_factory(stall_after=0.3)
    c = BenchClient(b.path)
    c.handshake()
    c.mode(Mode.ARM)
    with pytest.raises(LinkTimeout):
        while True:
            _, tel = c.telemetry(0.5)
            if tel.status & Status.WATCHDOG:  # this host was starved > 10 ms before the stall: re-arm
                c.mode(Mode.ARM)
            else:
                c.send(Setpoint(goal_position=512, answers_tick=tel.tick))
    time.sleep(0.05)
    log = b.log_text()
    after_stall = log[log.index("FAULT stall"):]
    ms = float(after_stall.split("WATCHDOG tripped: no valid command for ")[1].split(" ms")[0])
    assert 10.0 < ms <= 12.0 + 0.5  # 5 periods, seen at the next tick


@realtime(stall_ms=5)
def test_out_of_range_servo_reply_is_flagged(bench_factory):
    b = bench_factory(bad_servo_after=0.2)
    c = BenchClient(b.path)
    c.handshake()
    c.mode(Mode.ARM)
    tels = answer(c, 0.5, lambda t: 512)
    bad = [t for t in tels if t.status & Status.SERVO_RANGE]
    assert bad and all(t.servo_position > 1023 for t in bad)
    assert all(t.servo_position <= 1023 for t in tels if not t.status & Status.SERVO_RANGE)


@realtime(stall_ms=5)
def test_latency_fault_delays_replies(bench_factory):
    def rtt(client):
        """Round trips of MODE TORQUE_OFF -> its ACK (matched by seq, so no stale reply counts),
        timed from before the write: send() returns after it, and on a slow machine the bench had
        sometimes read the frame by then (r3 = 1.08 ms < the 1.36 ms of wire time, seen)."""
        t = []
        for _ in range(5):
            cmd = ModeCommand(mode=Mode.TORQUE_OFF)
            sent = time.perf_counter()  # the link stamps arrivals on perf_counter
            client.send(cmd)
            arrived, _ = client.wait_for(lambda m, cmd=cmd: isinstance(m, Ack) and m.acked_seq == cmd.seq, 1.0)
            t.append(arrived - sent)
        return min(t)

    plain = bench_factory()
    slow = bench_factory(latency=0.004, jitter=0.002)
    wire = bench_factory(baud=250_000)  # MODE 16 B + ACK 18 B at 25 kB/s: at least 1.36 ms
    c1, c2, c3 = BenchClient(plain.path), BenchClient(slow.path), BenchClient(wire.path)
    r1, r2, r3 = rtt(c1), rtt(c2), rtt(c3)
    assert r2 >= 0.004 and r2 - r1 > 0.003, (r1, r2)
    assert r3 >= (16 + 18) * 10 / 250_000 and r3 - r1 > 0.001, (r1, r3)


def test_version_mismatch_is_refused_at_handshake(bench_factory):
    b = bench_factory(protocol_version=PROTOCOL_VERSION + 1)
    c = BenchClient(b.path)
    with pytest.raises(ProtocolVersionError,
                       match=f"the device speaks version {PROTOCOL_VERSION + 1}, this host version {PROTOCOL_VERSION}"):
        c.handshake()
    assert c.decoder.frames_ok == 0 and c.decoder.rejected["version"] > 0
    time.sleep(0.05)
    assert "VERSION_MISMATCH" in b.log_text()


def test_a_host_frame_of_another_version_is_answered_naming_it(bench_factory):
    b = bench_factory()
    c = BenchClient(b.path)
    c.handshake()
    c.serial.write(encode(Hello(version=PROTOCOL_VERSION + 1, seq=99)))
    _, err = c.wait_for(lambda m: isinstance(m, Error), 0.5)
    assert (err.code, err.detail, err.ref_type, err.ref_seq) == (ErrorCode.VERSION_MISMATCH, PROTOCOL_VERSION, Hello.TYPE, 99)
    c.close()


def test_refused_setpoints_are_answered_once_a_tick(bench_factory):
    """The rate limit, over the pty: as the firmware (tests/test_emulator.py), the same script."""
    c = BenchClient(bench_factory().path)
    c.handshake()
    assert isinstance(c.mode(Mode.SAFE), Ack)
    assert_refusals_once_a_tick(c)


def test_every_fresh_bench_boots_with_its_own_boot_id(bench_factory):
    """boot_id is from the OS's entropy, not from --seed (the same seed, two processes)."""
    ids = []
    for _ in range(2):
        c = BenchClient(bench_factory(seed=0).path)
        ids.append(c.handshake().boot_id)
        c.close()
    assert ids[0] != ids[1], ids


def test_bad_options_are_named():
    options = ["--drop", "2", "--period", "0.002", "--inner-step", "0.0007"]
    out = subprocess.run([sys.executable, "-m", "hil.virtual_bench", *options],
                         capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=30)
    assert out.returncode != 0
    assert "--drop must be <= 1, got 2.0" in out.stderr
    assert "--period 0.002 must be a whole multiple of --inner-step 0.0007" in out.stderr


def test_missing_fmus_fail_the_start_with_the_fix(tmp_path, monkeypatch):
    monkeypatch.setenv("PYSIM_FMU_DIR", str(tmp_path))
    with pytest.raises(RuntimeError, match=r"did not start \(exit 2\)[\s\S]*no FMU .*Acrobot.fmu "
                                           r"\(build the project's FMUs with: python -m fmus build"):
        spawn(log_path=tmp_path / "bench.log")
