"""The device's state machine, as the firmware runs it: modes, the watchdog, command handling and
the telemetry it reports. No I/O and no clock of its own: every call gets ``now`` [s], so the same
logic serves the real-time bench and can be reasoned about tick by tick.

States: DISARMED (boot, torque off) -> ARM -> ARMED (follows setpoints) -> SAFE (legs straight,
torque on; by command or by the watchdog) -> TORQUE_OFF (limp). ARM is accepted from every state.
"""

from __future__ import annotations

import logging
import os

from hil.protocol import (
    SERVO_CENTER,
    SERVO_MAX,
    SERVO_MIN,
    Ack,
    Error,
    ErrorCode,
    Hello,
    Info,
    Message,
    Mode,
    ModeCommand,
    Setpoint,
    Status,
    Telemetry,
)

log = logging.getLogger("virtual_bench")

FIRMWARE_VERSION = (0, 1, 0)
SERVO_MODEL_RX24F = 24


def new_boot_id() -> int:
    """A boot's id from the OS's entropy, not from the bench's seeded generator: every fresh process
    (and every reboot fault) must give a new one, as INFO's boot_id is how a host sees a reboot,
    while ``--seed`` keeps the noise reproducible."""
    return int.from_bytes(os.urandom(4), "little")


class Device:
    def __init__(self, now: float, period: float, encoder_cpr: int, watchdog_ticks: int, torque_off_delay: float, version: int,
                 boot_id: int) -> None:
        self.boot_time = now
        self.period = period
        self.encoder_cpr = encoder_cpr
        self.watchdog_ticks = watchdog_ticks
        self.torque_off_delay = torque_off_delay
        self.version = version
        self.boot_id = boot_id
        self.seq = 0
        self.tick = 0
        self.torque_on = False
        self.armed = False
        self.safe = False
        self.watchdog = False
        self.goal = SERVO_CENTER
        self.goal_clamped = False
        self.encoder_zero = 0  # raw count that reads 0
        self.encoder_zeroed = False
        self.last_raw_encoder = 0
        self.last_cmd_seq = 0
        self.last_cmd_time: float | None = None
        self.last_host_frame = now
        self.safe_since = now
        self.goal_changes: list[tuple[float, int]] = []  # (arrival time, goal) within this tick
        self.refusal_answered = False  # a refused SETPOINT was answered since the last telemetry: others are not

    # ------------------------------------------------------------------ frames out
    def stamp(self, msg: Message, now: float) -> Message:
        msg.seq = self.seq
        msg.timestamp_us = int((now - self.boot_time) * 1e6) & 0xFFFFFFFF
        msg.version = self.version
        self.seq = (self.seq + 1) & 0xFFFF
        return msg

    def info(self, now: float, hello: Hello | None = None) -> Info:
        """INFO answering ``hello`` (its type and seq as the reference), or unsolicited at boot (None)."""
        ref = {"ref_type": hello.TYPE, "ref_seq": hello.seq} if hello else {}
        return self.stamp(Info(**ref, fw_major=FIRMWARE_VERSION[0], fw_minor=FIRMWARE_VERSION[1], fw_patch=FIRMWARE_VERSION[2],
                               encoder_cpr=self.encoder_cpr, servo_model=SERVO_MODEL_RX24F, servo_center=SERVO_CENTER,
                               servo_min=SERVO_MIN, servo_max=SERVO_MAX, servo_max_count=1023, servo_range_cdeg=30000,
                               tick_us=round(self.period * 1e6), watchdog_ticks=self.watchdog_ticks,
                               torque_off_ms=min(0xFFFF, round(self.torque_off_delay * 1e3)), boot_id=self.boot_id), now)

    def status(self) -> int:
        s = Status(0)
        s |= Status.WATCHDOG if self.watchdog else 0
        s |= Status.TORQUE_ENABLED if self.torque_on else 0
        s |= Status.ARMED if self.armed else 0
        s |= Status.SAFE if self.safe else 0
        s |= Status.GOAL_CLAMPED if self.goal_clamped else 0
        s |= Status.ENCODER_ZEROED if self.encoder_zeroed else 0
        return int(s)

    def telemetry(self, now: float, raw_encoder: int, servo_position: int, speed: int, load: int, servo_range: bool) -> Telemetry:
        self.last_raw_encoder = raw_encoder
        age = 0xFFFF if self.last_cmd_time is None else min(0xFFFF, int((now - self.last_cmd_time) * 1e6))
        status = self.status() | Status.SPEED_VALID | Status.LOAD_VALID | (Status.SERVO_RANGE if servo_range else 0)
        msg = Telemetry(tick=self.tick & 0xFFFFFFFF, encoder=raw_encoder - self.encoder_zero, servo_position=servo_position,
                        servo_speed=speed, servo_load=load, goal_position=self.goal, status=int(status), servo_error=0,
                        last_cmd_seq=self.last_cmd_seq, last_cmd_age_us=age)
        self.tick += 1
        self.refusal_answered = False
        return self.stamp(msg, now)

    # ------------------------------------------------------------------ frames in
    def handle(self, msg: Message, now: float) -> list[Message]:
        """One valid host frame; returns the replies."""
        self.last_host_frame = now
        if isinstance(msg, Setpoint):
            if not self.armed:
                return self._refuse(msg, ErrorCode.NOT_ARMED, self.status(), now)
            if (msg.answers_tick - self.tick) & 0xFFFFFFFF < 0x80000000:  # a tick not sent yet (wrap-safe)
                detail = msg.answers_tick - (1 << 32) if msg.answers_tick >= 1 << 31 else msg.answers_tick  # as int32
                return self._refuse(msg, ErrorCode.BAD_ARGUMENT, detail, now)
            goal = max(SERVO_MIN, min(SERVO_MAX, msg.goal_position))
            self.goal_clamped = goal != msg.goal_position
            self._set_goal(goal, now)
            self.last_cmd_seq = msg.seq
            self.last_cmd_time = now
            return []
        if isinstance(msg, ModeCommand):
            return [self._mode(msg, now)]
        if isinstance(msg, Hello):
            return [self.info(now, msg)]
        if isinstance(msg, Error):  # the host refused something of ours: log it, never answer (no ping-pong)
            log.info("tick=%d host ERROR code %d (ref type %d seq %d, detail %d)",
                     self.tick, msg.code, msg.ref_type, msg.ref_seq, msg.detail)
            return []
        return [self.stamp(Error(code=ErrorCode.BAD_ARGUMENT, ref_type=msg.TYPE, ref_seq=msg.seq, detail=msg.TYPE), now)]

    def _refuse(self, msg: Setpoint, code: ErrorCode, detail: int, now: float) -> list[Message]:
        """A refused SETPOINT, answered by ERROR only if none was since the last telemetry: an ERROR
        is longer than the setpoint it answers, so a host sending faster than one a tick would make
        the answers outgrow the line (and the firmware's CPU)."""
        if self.refusal_answered:
            return []
        self.refusal_answered = True
        return [self.stamp(Error(code=code, ref_type=msg.TYPE, ref_seq=msg.seq, detail=detail), now)]

    def version_mismatch(self, ref_type: int, ref_seq: int, now: float) -> Message:
        """The ERROR answering a frame of another version: ref_type / ref_seq are that frame's
        (the decoder's ``last_foreign_type`` / ``last_foreign_seq``), detail this device's version."""
        return self.stamp(Error(code=ErrorCode.VERSION_MISMATCH, ref_type=ref_type, ref_seq=ref_seq, detail=self.version), now)

    def _set_goal(self, goal: int, now: float) -> None:
        if goal != self.goal:
            self.goal = goal
            self.goal_changes.append((now, goal))

    def _mode(self, msg: ModeCommand, now: float) -> Message:
        ack = Ack(acked_type=msg.TYPE, acked_seq=msg.seq)
        if msg.mode == Mode.ARM:
            self.torque_on, self.armed, self.safe, self.watchdog = True, True, False, False
            self.last_cmd_time = now  # arming is a command: the watchdog runs from here
            log.info("tick=%d MODE ARM (torque on, following setpoints)", self.tick)
        elif msg.mode == Mode.SAFE:
            self._enter_safe(now, "command")
        elif msg.mode == Mode.TORQUE_OFF:
            self._torque_off("command")
        elif msg.mode == Mode.SET_ENCODER_ZERO:
            if self.armed:
                log.info("tick=%d SET_ENCODER_ZERO refused: armed", self.tick)
                return self.stamp(Error(code=ErrorCode.BAD_STATE, ref_type=msg.TYPE, ref_seq=msg.seq, detail=msg.mode), now)
            self.encoder_zero = self.last_raw_encoder
            self.encoder_zeroed = True
            log.info("tick=%d MODE SET_ENCODER_ZERO (raw count %d reads 0)", self.tick, self.encoder_zero)
        else:
            return self.stamp(Error(code=ErrorCode.BAD_ARGUMENT, ref_type=msg.TYPE, ref_seq=msg.seq, detail=msg.mode), now)
        return self.stamp(ack, now)

    def _enter_safe(self, now: float, why: str) -> None:
        self.armed, self.safe, self.torque_on = False, True, True
        self.safe_since = now
        self._set_goal(SERVO_CENTER, now)
        log.info("tick=%d MODE SAFE (%s): legs straight", self.tick, why)

    def _torque_off(self, why: str) -> None:
        self.armed, self.safe, self.torque_on = False, False, False
        log.info("tick=%d MODE TORQUE_OFF (%s)", self.tick, why)

    # ------------------------------------------------------------------ the tick
    def check_watchdog(self, now: float) -> None:
        """Called at every tick before the telemetry."""
        if self.armed and self.last_cmd_time is not None and now - self.last_cmd_time > self.watchdog_ticks * self.period:
            self.watchdog = True
            log.info("tick=%d WATCHDOG tripped: no valid command for %.1f ms", self.tick, (now - self.last_cmd_time) * 1e3)
            self._enter_safe(now, "watchdog")
        if self.safe and now - max(self.safe_since, self.last_host_frame) >= self.torque_off_delay:
            self._torque_off(f"no host frame for {self.torque_off_delay:g} s in SAFE")
