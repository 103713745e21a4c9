"""The virtual bench's main loop: device clock, physics, sensors, link and faults tied together.

Per tick k (deadline t_k): the watchdog is checked; the physics advances over [t_(k-1), t_k] in
inner steps, each with the goal that was in force at its start (a command takes effect at the inner
step after it arrived), and is told the goal and torque switch in force at t_k (the engine sets the
next tick's first inner step from them, see plant.py); the sensors are quantized; telemetry k is
sent. Between ticks the loop waits on the pty, handling host frames as they arrive (replies go out
at once, as the firmware's receive loop does).
"""

from __future__ import annotations

import json
import logging
import math
import os
import random
import signal
import time
from pathlib import Path

from hil.protocol import (
    FRAME_SIZES,
    SERVO_CENTER,
    SERVO_DEG_PER_COUNT,
    SERVO_MAX_COUNT,
    Decoder,
    encode,
    rad_to_encoder_counts,
    servo_counts_to_rad,
)

from .config import BenchConfig
from .device import Device, new_boot_id
from .link import PtyLink
from .pacing import Pacer, summary_us
from .plant import BenchPhysics, PhysicsEnded, PhysicsStopped

log = logging.getLogger("virtual_bench")

DXL_SPEED_UNIT = 0.111 * 2 * math.pi / 60  # rad/s per Present Speed unit (0.111 rpm)
SERVO_TAU_MAX = 2.6  # ServoPID's default torque limit [N m]: Present Load 1023


class VirtualBench:
    def __init__(self, cfg: BenchConfig, link: Path | None = None) -> None:
        self.cfg = cfg
        self.rng = random.Random(cfg.seed)
        # the first inner step's registers: the device's goal at power-up and, when the plant is
        # held until ARM, the torque that ARM turns on (the plant does not move before that)
        horizon = {} if cfg.duration is None else {"stop_time": cfg.duration + 1.0}
        self.physics = BenchPhysics(
            inner_step=cfg.inner_step, start=cfg.start, dead_time=cfg.servo_dead_time,
            plant_parameters={"b_u": cfg.pivot_viscous, "c_u": cfg.pivot_coulomb},
            goal=servo_counts_to_rad(SERVO_CENTER), torque_on=cfg.hold_until_arm, **horizon,
        )
        self.link = PtyLink(cfg.faults, self.rng, link, baud=cfg.baud)
        self._rx_pending: list[tuple[float, object]] = []  # (due, message) under wire-time emulation
        self.decoder = Decoder(version=cfg.faults.version)
        self.device = self._boot(time.monotonic())
        self.armed_once: float | None = None
        self.running = True
        self.fault_done: set[str] = set()
        self.exit_reason = "stopped"

    @property
    def path(self) -> str:
        return self.link.path

    def _boot(self, now: float) -> Device:
        c = self.cfg
        dev = Device(now, c.period, c.encoder_cpr, c.watchdog_ticks, c.torque_off_delay, c.faults.version, new_boot_id())
        dev.last_raw_encoder = self._sensors(False)[0]  # the firmware reads the encoder from power-up
        log.info("BOOT boot_id=%08x protocol version %d", dev.boot_id, dev.version)
        return dev

    def _send(self, msg, now: float) -> None:
        self.link.send(encode(msg), now)

    # ------------------------------------------------------------------ host bytes
    def _idle(self, timeout: float) -> None:
        nxt = self.link.flush_due(time.monotonic())
        for due in (nxt, self._rx_pending[0][0] if self._rx_pending else None):
            if due is not None:
                timeout = min(timeout, max(0.0, due - time.monotonic()))
        data, now = self.link.receive(timeout)
        rejected_version = self.decoder.rejected["version"]
        if data:
            due = now
            for msg in self.decoder.feed(data):  # with --baud: each frame is in when its last byte is
                due += self.link.wire_time(FRAME_SIZES[msg.TYPE] + 3)
                self._rx_pending.append((due, msg))
        while self._rx_pending and self._rx_pending[0][0] <= time.monotonic():
            at, msg = self._rx_pending.pop(0)
            was_armed = self.device.armed
            for reply in self.device.handle(msg, at):
                self._send(reply, at)
            if self.device.armed and not was_armed and self.armed_once is None:
                self.armed_once = at
        if self.decoder.rejected["version"] > rejected_version:
            log.info("VERSION_MISMATCH: host frame of version %s, device speaks %d",
                     self.decoder.last_foreign_version, self.device.version)
            d = self.decoder
            self._send(self.device.version_mismatch(d.last_foreign_type or 0, d.last_foreign_seq or 0, now), now)

    # ------------------------------------------------------------------ one tick
    def _goals(self, t0: float) -> list[float]:
        """The servo goal [rad] for each inner step of the tick that started at t0: a goal change
        applies from the first inner step starting at or after its arrival (those of the last
        inner step carry over to the next tick)."""
        n = round(self.cfg.period / self.cfg.inner_step)
        changes = self.device.goal_changes
        out = []
        for i in range(n):
            while changes and changes[0][0] <= t0 + i * self.cfg.inner_step:
                self._goal_now = changes.pop(0)[1]
            out.append(servo_counts_to_rad(self._goal_now))
        return out

    def _goal_at(self, t: float) -> float:
        """The goal [rad] in force at t as far as the device knows now, without consuming the
        changes (the next tick's first goal, which _goals will give then)."""
        goal = self._goal_now
        for at, g in self.device.goal_changes:
            if at > t:
                break
            goal = g
        return servo_counts_to_rad(goal)

    def _sensors(self, bad_servo: bool) -> tuple[int, int, int, int]:
        s = self.physics.state
        c = self.cfg
        q_u = s.q_u + (self.rng.gauss(0.0, c.encoder_noise) * 2 * math.pi / c.encoder_cpr if c.encoder_noise else 0.0)
        raw = rad_to_encoder_counts(q_u, c.encoder_cpr, c.encoder_offset)
        pos = SERVO_CENTER + math.degrees(s.q_a) / SERVO_DEG_PER_COUNT
        pos += self.rng.gauss(0.0, c.servo_noise) if c.servo_noise else 0.0
        pos = max(0, min(SERVO_MAX_COUNT, round(pos)))
        if bad_servo:
            pos = 0x0FFF
        speed = max(-1023, min(1023, round(s.dq_a / DXL_SPEED_UNIT)))
        load = max(-1023, min(1023, round(s.tau / SERVO_TAU_MAX * 1023)))
        return raw, pos, speed, load

    def _faults(self, now: float) -> bool:
        """Applies the timed faults; False when the bench must exit (disconnect)."""
        f = self.cfg.faults
        if self.armed_once is None:
            return True
        t = now - self.armed_once
        if f.stall_after is not None and t >= f.stall_after and "stall" not in self.fault_done:
            self.fault_done.add("stall")
            self.link.sending = False
            log.info("FAULT stall: the device stops sending (it keeps running)")
        if f.reboot_after is not None and t >= f.reboot_after and "reboot" not in self.fault_done:
            self.fault_done.add("reboot")
            log.info("FAULT reboot")
            self.device = self._boot(now)
            self._goal_now = self.device.goal
            self._send(self.device.info(now), now)
        if f.disconnect_after is not None and t >= f.disconnect_after:
            # the pty closes first, as a cable pulled does: the stats and the log come after (they
            # took 18 ms once, which the host saw as a silent link, not a closed port)
            self.link.close()
            log.info("FAULT disconnect: the pty is closed")
            self.exit_reason = "disconnect fault"
            return False
        return True

    # ------------------------------------------------------------------ main loop
    def run(self) -> dict:
        cfg = self.cfg
        self._goal_now = self.device.goal
        pacer = Pacer(cfg.period, cfg.spin)
        t_prev = time.monotonic()
        self._send(self.device.info(t_prev), t_prev)  # unsolicited at boot, as after a reboot
        started = t_prev
        physics: list[float] = []
        work: list[float] = []  # deadline -> telemetry written: what the host sees as the device's send delay
        try:
            while self.running:
                now = pacer.wait(self._idle)
                if cfg.duration is not None and now - started >= cfg.duration:
                    self.exit_reason = "duration reached"
                    break
                if not self._faults(now):
                    break
                goals = self._goals(t_prev)
                torque_on = self.device.torque_on  # this tick's, before the watchdog's decision at t_k
                self.device.check_watchdog(now)
                then = (self._goal_at(now), self.device.torque_on)
                try:
                    self.physics.step(goals, torque_on, hold=cfg.hold_until_arm and self.armed_once is None, then=then)
                except PhysicsStopped as e:
                    log.info("%s", e)  # the exit reason stays "stopped", as by the bench's own handler
                    break
                except PhysicsEnded as e:
                    self.exit_reason = str(e)
                    break
                physics.append(time.monotonic() - now)
                t_prev = now
                bad_after = self.cfg.faults.bad_servo_after
                bad = bad_after is not None and self.armed_once is not None and now - self.armed_once >= bad_after
                raw, pos, speed, load = self._sensors(bad)
                self._send(self.device.telemetry(now, raw, pos, speed, load, servo_range=bad), now)
                work.append(time.monotonic() - now)
        finally:
            stats = {"exit": self.exit_reason, "period_error": pacer.stats(), "link": self.link.counts,
                     "rx": {"frames_ok": self.decoder.frames_ok, "rejected": dict(self.decoder.rejected)},
                     "physics": summary_us(physics), "tick_work": summary_us(work)}
            log.info("STATS %s", json.dumps(stats))
            self.link.close()
            self.physics.close()
        return stats

    def stop(self, *_args) -> None:
        self.running = False


def use_realtime_priority(priority: int) -> None:
    """SCHED_FIFO for the bench's process, if permitted: a device has a CPU of its own, and on a
    shared 2-core machine the 2 ms clock otherwise slips by several ms under load (measured: p99
    5.9 ms, 31 overruns in 1 s at load 2.6). Linux's RT throttling (95% by default) keeps the
    machine usable even if the loop misbehaved. Logged either way."""
    if priority <= 0:
        log.info("realtime priority off")
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        log.info("realtime priority SCHED_FIFO %d", priority)
    except (PermissionError, OSError, AttributeError) as e:
        log.info("realtime priority not available (%s): period errors will follow the machine's load", e)


def install_signal_handlers(bench: VirtualBench) -> None:
    """SIGTERM and SIGINT end the loop cleanly (stats logged, pty closed, link removed)."""
    signal.signal(signal.SIGTERM, bench.stop)
    signal.signal(signal.SIGINT, bench.stop)
