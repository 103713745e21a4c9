"""The bench as a co-simulation component: the device is the clock.

Life cycle against the component protocol (pysim.cosim.component):

    instantiate()          [port = "virtual" / "emulated": start the virtual bench / the emulated
                           firmware as a child (hil.bridge.child)] open the port,
                           flush stale bytes, HELLO -> INFO (protocol version checked),
                           SET_ENCODER_ZERO if asked
    setup()                the model parameters; wait for a telemetry frame (values at t_0)
    exit_initialization()  ARM; the first armed telemetry is tick 0 (the master's t_0)
    per tick k:
      do_step(t_(k-1), h)  block until telemetry k (device tick k0 + k); if tick k+1 comes
                           first, k was lost (outputs hold, ``gap``; k+1 serves the next tick)
      read_outputs(t_k)    q_u, q_a, counts and flags into the signal vector
      write_inputs(t_k)    SETPOINT k if within ``deadline`` of telemetry k's arrival, else not
                           sent (``late`` at k+1; the device holds its goal)
    close()                legs straight (SAFE), wait until straight, torque off; on every path

Why the tick numbers alone decide what was lost, not a timeout: the device is the clock. A
device that is late (a slow tick) makes the master late too, as it should; a frame lost on
the wire shows as a skipped tick number one period later. Only silence is timed (the link).

Why misses are counted, not fatal: a bench loses a frame now and then and the controller copes;
what must end a run is a pattern (``max_consecutive_misses`` in a row, which is also when the
device watchdog would trip), a silent link (no byte for ``link_timeout`` = 3 periods), a device
that left ARMED, rebooted or reports a broken servo (error bits at once; no answer for
``max_consecutive_misses`` ticks in a row, as the position is then stale). Each ends the run with a ComponentError
whose detail says which, so run.json says why and the partial trace is on disk; when frames had waited for
this process to read them, the detail also says that the host stalled, and what the device did meanwhile
(hil.bridge.stall).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hil.host_link import HandshakeError, HostLink, LinkClosed
from hil.protocol import MAX_ENCODED, Error, ErrorCode, Info, Message, Mode, Setpoint, Status, Telemetry
from hil.protocol.messages import PROTOCOL_VERSION
from hil.stand_in import clock_lateness, last_stats
from pysim.cosim.errors import ComponentError

from . import realtime
from .child import VIRTUAL, ChildDevice, ChildStartError, Kind, emulated_missing
from .interface import MODEL_ROLES, variables
from .port import why_it_would_not_open
from .settings import BenchSettings, parse_settings
from .stall import host_stall
from .timing import FLAG_GAP, FLAG_LATE, FLAG_NOT_APPLIED, FLAG_STALE, ArrivalClock, TimingLog

HP_MAX_WIRE = MAX_ENCODED + 2  # the longest frame on the wire (INFO, COBS and both delimiters; hil/firmware/protocol.h)
MAX_EVENTS = 200  # misses beyond this are counted in timing.json, not listed in events.json
SERVO_NO_ANSWER = 0x100  # ERROR SERVO_FAULT detail: the servo stopped answering (docs/hil-protocol.md)
DYNAMIXEL_ERRORS = ("input voltage", "angle limit", "overheating", "range", "checksum", "overload", "instruction")


def servo_error_text(bits: int) -> str:
    """Dynamixel Protocol 1.0 status error bits by name (e-manual: bit 0 input voltage ... bit 6 instruction)."""
    if bits & SERVO_NO_ANSWER:
        return "no answer"
    names = [n for i, n in enumerate(DYNAMIXEL_ERRORS) if bits >> i & 1]
    return ", ".join(names) or "none"


class BenchComponent:
    """``[components.bench] component = "hil.bridge:BenchComponent"`` (see module docstring)."""

    direct_feedthrough = False
    clock = "device"  # do_step waits for the bench's telemetry: the bench clocks the run
    flush_seconds = 0.02  # trace.csv appended every 10 ticks, each flush well inside the idle time between ticks

    def __init__(self, name: str, port: str, baud: int = 1_000_000, calibration: dict | None = None,
                 timing: dict | None = None, zero_encoder: bool = False, virtual: dict | None = None,
                 realtime_priority: int = 5, emulated: dict | None = None) -> None:
        self.name = name
        self.settings: BenchSettings = parse_settings(port, baud, calibration, timing, zero_encoder, virtual,
                                                      realtime_priority, emulated)
        self.variables = variables()
        self.params = {r: float(self.variables[r].start) for r in MODEL_ROLES}
        self._fresh()

    # ------------------------------------------------------------------ state
    def _fresh(self) -> None:
        self.link: HostLink | None = None
        self.child: ChildDevice | None = None
        self.info: Info | None = None
        self.log: list[str] = []
        self._events: list[dict] = []
        self._running = False
        self._closed = False
        self._scheduler: tuple[int, int] | None = None
        self._realtime = False
        self._await_seq: int | None = None
        self._t = 0.0
        self._k = 0
        self._k0 = 0
        self._armed_us = 0  # the device's stamp of the first armed telemetry (t = 0 on its clock)
        self._tel: Telemetry | None = None
        self._arrival = 0.0
        self._stash: list[tuple[float, Telemetry]] = []
        self._row = -1
        self._gap = False
        self._late_prev = False
        self._misses = 0
        self._servo_silent = 0  # consecutive telemetry with SERVO_TIMEOUT
        self._servo_fault: int | None = None  # the detail of the device's last ERROR SERVO_FAULT
        self._q_a_ref = 0.0
        self._values: dict[str, float] = {n: 0.0 for n, v in self.variables.items() if v.causality == "output"}
        self._period = 0.002
        self.timing_log = TimingLog(self._period)
        self._clock = ArrivalClock()
        self.shutdown: dict[str, Any] = {}
        self.link_lost: dict[str, Any] | None = None
        self._child_log = ""
        self._child_kind: Kind | None = None  # the stand-in's kind, once one was started (its log's name)
        self._out_idx: list[tuple[int, str]] = []
        self._in_slot: int | None = None
        self._signals: np.ndarray | None = None

    def _error(self, function: str, detail: str, status: int = 3) -> ComponentError:
        self.log.append(detail)
        return ComponentError(self.name, self._t, function, status, self.log[-20:], detail)

    def _event(self, kind: str, **more: Any) -> None:
        if len(self._events) < MAX_EVENTS:
            self._events.append({"t": self._t, "event": kind, **more})

    # ------------------------------------------------------------------ set-up
    def instantiate(self) -> None:
        s = self.settings
        port = s.port
        if s.child:
            what = "virtual bench" if s.child == "virtual" else "emulated firmware"
            why = emulated_missing(s.child_options) if s.child == "emulated" else None
            if why:
                raise self._error("instantiate", why)
            try:
                # the stand-in plant is Acrobot.fmu at its defaults (Table I), whatever the model parameters say
                self.child = ChildDevice(s.child, s.child_options, {r: float(self.variables[r].start) for r in MODEL_ROLES})
            except ChildStartError as exc:
                self._child_kind, self._child_log = exc.kind, exc.log  # written into the run folder by write_artifacts
                raise self._error("instantiate", str(exc)) from None
            except Exception as exc:
                raise self._error("instantiate", f"the {what} did not start: {exc}") from None
            self._child_kind = self.child.kind
            port = self.child.path
            self.log.append(f"{what} started (pid {self.child.process.proc.pid}) on {port}, options {self.child.options}")
        try:
            self.link = HostLink(port, s.baud)
        except LinkClosed as exc:
            found = why_it_would_not_open(port)
            raise self._error("instantiate", found or f"{exc} (is the bench plugged in? "
                                                      "list ports with: python -m serial.tools.list_ports)") from None
        try:
            dropped = self.link.flush_stale()
        except LinkClosed as exc:
            raise self._error("instantiate", f"link lost right after opening {port}: {exc}") from None
        self.log.append(f"opened {port} at {s.baud} baud; flushed {dropped} stale bytes")
        try:
            self.info = self.link.handshake(s.timing.handshake_timeout)
        except (HandshakeError, LinkClosed) as exc:
            raise self._error("handshake", str(exc)) from None
        info = self.info
        self._period = info.tick_us * 1e-6
        self.timing_log = TimingLog(self._period)
        self.log.append(f"INFO firmware {info.fw_major}.{info.fw_minor}.{info.fw_patch} protocol {PROTOCOL_VERSION}, "
                        f"encoder {info.encoder_cpr} counts/rev, servo model {info.servo_model} centre {info.servo_center} "
                        f"limits {info.servo_min}..{info.servo_max}, tick {info.tick_us} us, watchdog {info.watchdog_ticks} "
                        f"ticks, boot_id {info.boot_id:08x}")
        cal = s.calibration
        problems = []
        if info.encoder_cpr != cal.encoder_cpr:
            problems.append(f"the calibration says {cal.encoder_cpr} encoder counts per revolution, the device reports "
                            f"{info.encoder_cpr}: set calibration.encoder_cpr = {info.encoder_cpr} (or fix the firmware)")
        if cal.servo_min < info.servo_min or cal.servo_max > info.servo_max:
            problems.append(f"the calibration's servo limits {cal.servo_min}..{cal.servo_max} exceed the device's "
                            f"{info.servo_min}..{info.servo_max}")
        if problems:
            raise self._error("handshake", "; ".join(problems))
        if s.zero_encoder:
            reply = self.link.mode(Mode.SET_ENCODER_ZERO, s.timing.mode_timeout)
            if not _acked(reply):
                raise self._error("zero_encoder", f"SET_ENCODER_ZERO was not accepted ({_describe(reply)})")
            self.log.append("encoder zeroed on the device: the bar's present position reads q_u = 0")
            self._event("encoder zeroed")

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        self.set(values)
        self._t = start_time
        got = self._wait_telemetry_any(self.settings.timing.handshake_timeout)
        if got is None:
            raise self._error("setup", "no telemetry from the device after the handshake")
        start = self.child.start_encoder() if self.child is not None else None
        if start is not None and got[1].encoder != start:
            got = self._wait_telemetry_any(self.settings.timing.handshake_timeout, lambda m: m.encoder == start)
            if got is None:
                raise self._error("setup", f"the emulated bar did not reach its start (encoder count {start}) within "
                                           f"{self.settings.timing.handshake_timeout:g} s: is lift_at later than that?")
            self.log.append(f"the emulated bar was lifted to its start (encoder count {start}) at device tick {got[1].tick}")
        self._take(got[1])
        self.timing_log = TimingLog(self._period, capacity=int(math.ceil((stop_time - start_time) / self._period)) + 8)

    def _wait_telemetry_any(self, timeout: float, more=lambda m: True) -> tuple[float, Message] | None:
        assert self.link is not None
        try:
            return self.link.first(lambda m: isinstance(m, Telemetry) and more(m), timeout, self._other)
        except LinkClosed as exc:
            raise self._error("setup", f"link lost: {exc}") from None

    def get(self, names: Sequence[str]) -> list[Any]:
        out = []
        for n in names:
            if n in self.params:
                out.append(self.params[n])
            elif n == "q_a_ref":
                out.append(self._q_a_ref)
            elif n in self._values:
                v = self.variables[n]
                x = self._values[n]
                out.append(bool(x) if v.type == "Boolean" else int(x) if v.type == "Integer" else float(x))
            else:
                raise KeyError(f"component '{self.name}': no variable '{n}'; it has: {', '.join(self.variables)}")
        return out

    def set(self, values: Mapping[str, Any]) -> None:
        for n, x in values.items():
            if n in self.params:
                if self._running:
                    raise self._error("set", f"parameter '{n}' cannot change during a run")
                self.params[n] = float(x)
            elif n == "q_a_ref":
                self._q_a_ref = float(x)
            else:
                raise KeyError(f"component '{self.name}': '{n}' cannot be set; settable: q_a_ref, {', '.join(MODEL_ROLES)}")

    def bind(self, signals: np.ndarray, outputs: Sequence[str], out_start: int,
             inputs: Sequence[str], in_slots: Sequence[int]) -> None:
        self._signals = signals
        self._out_idx = [(out_start + j, n) for j, n in enumerate(outputs)]
        unknown = [n for n in inputs if n != "q_a_ref"]
        if unknown:
            raise ValueError(f"component '{self.name}': no input {unknown}; its input is q_a_ref")
        self._in_slot = in_slots[0] if inputs else None

    def exit_initialization(self) -> None:
        assert self.link is not None
        self._scheduler = realtime.enter(self.settings.realtime_priority, self.log)  # before ARM: it collects garbage
        self._realtime = True
        reply = self.link.mode(Mode.ARM, self.settings.timing.mode_timeout, other=self._other_checked)
        if not _acked(reply):
            raise self._error("arm", f"ARM was not accepted ({_describe(reply)})")
        got = self.link.first(lambda m: isinstance(m, Telemetry) and bool(m.status & Status.ARMED), 0.1, self._other_checked)
        if got is None:
            raise self._error("arm", "no armed telemetry within 100 ms of the ARM acknowledgement")
        arrival, tel = got
        self._running = True
        self._k0 = tel.tick
        self._armed_us = tel.timestamp_us
        self._k = 0
        self._record(arrival, tel)
        self.log.append(f"armed at device tick {tel.tick}: the run's t = 0")
        self._event("armed", device_tick=tel.tick)

    # ------------------------------------------------------------------ messages besides telemetry
    def _other(self, t: float, m: Message) -> None:
        if isinstance(m, Error):
            self.log.append(f"device ERROR {ErrorCode(m.code).name if m.code in ErrorCode._value2member_map_ else m.code} "
                            f"for frame type {m.ref_type} seq {m.ref_seq} (detail {m.detail})")
            if m.code == ErrorCode.SERVO_FAULT:
                # the run ends on the telemetry that shows it (error bits, or SERVO_TIMEOUT for a pattern
                # of ticks): one late servo answer is a miss, not a broken servo
                self._servo_fault = m.detail
                self._event("servo fault", detail=m.detail, meaning=servo_error_text(m.detail))

    def _other_checked(self, t: float, m: Message) -> None:
        if isinstance(m, Info) and self.info is not None and m.boot_id != self.info.boot_id:
            raise self._error("telemetry", f"the device rebooted (new boot_id {m.boot_id:08x}, was "
                                           f"{self.info.boot_id:08x}): its state and encoder zero are gone")
        self._other(t, m)

    # ------------------------------------------------------------------ the tick
    def do_step(self, t: float, h: float) -> None:
        if self._k == 0 and abs(h - self._period) > 1e-9:
            raise self._error("do_step", f"the system's step is {h:g} s but the device ticks every {self._period:g} s: "
                                         f"set [simulation] step = {self._period:g}")
        self._t = t + h
        self._k += 1
        expected = self._k0 + self._k
        tm = self.settings.timing
        link = self.link
        got: tuple[float, Telemetry] | None = None
        stale = 0
        lost = False
        while got is None and not lost:
            while self._stash and got is None and not lost:
                a, m = self._stash[0]
                if m.tick == expected:
                    got = self._stash.pop(0)
                elif m.tick > expected:
                    lost = True  # a later tick came first: this one was lost (kept for the next tick)
                else:
                    self._stash.pop(0)
                    stale += 1
            if got is not None or lost:
                break
            now = time.perf_counter()
            try:
                # Read first, judge after: bytes already waiting (the host was busy) are not a lost link.
                msgs = link.read(link.last_frame + tm.link_timeout - now)
            except LinkClosed as exc:
                now = time.perf_counter()
                self.link_lost = {"cause": "closed", "ms_since_last_byte": (now - link.last_byte) * 1e3}
                raise self._error("telemetry", f"link lost: {exc} "
                                               f"({(now - link.last_byte) * 1e3:.1f} ms after the last byte)") from None
            if not msgs:
                now = time.perf_counter()
                if now >= link.last_byte + tm.link_timeout:
                    self.link_lost = {"cause": "silent", "ms_since_last_byte": (now - link.last_byte) * 1e3}
                    raise self._error("telemetry", f"link lost: no bytes for {(now - link.last_byte) * 1e3:.1f} ms "
                                                   f"({tm.link_timeout / self._period:g} periods); the device is stalled, "
                                                   "unplugged or powered off" + self._stall_note())
                if now >= link.last_frame + tm.link_timeout:
                    # bytes that make no frame: less than a frame's worth is a device that stopped mid-way
                    # (a stall cuts a frame after its delimiter); more is noise on the line
                    n = link.bytes_since_frame
                    noise = n >= HP_MAX_WIRE
                    self.link_lost = {"cause": "noise" if noise else "silent",
                                      "ms_since_last_frame": (now - link.last_frame) * 1e3,
                                      "ms_since_last_byte": (now - link.last_byte) * 1e3, "bytes_since_last_frame": n}
                    why = (f"{n} bytes but no valid frame (decoder rejected {dict(link.decoder.rejected)}): check the baud "
                           "rate, the cable and that the device runs the bench firmware") if noise else \
                        f"only {n} byte(s) since, no frame; the device is stalled, unplugged or powered off"
                    raise self._error("telemetry", f"link lost: no frame for {(now - link.last_frame) * 1e3:.1f} ms "
                                                   f"({tm.link_timeout / self._period:g} periods): {why}" + self._stall_note())
                continue
            for a, m in msgs:
                if isinstance(m, Telemetry):
                    if m.tick < self._k0:
                        raise self._error("telemetry", f"the device's tick went back from {expected - 1} to {m.tick}: "
                                                       "it rebooted")
                    self._stash.append((a, m))
                else:
                    self._other_checked(a, m)
        if got is None:
            self._row = self.timing_log.new_tick(self._k)
            self.timing_log.flag(self._row, FLAG_GAP)
            self.timing_log.counts["lost_telemetry"] += 1
            self._gap = True
            self._miss("telemetry lost", expected)
        else:
            self._gap = False
            self._record(*got)
            if self._late_prev:
                self.timing_log.flag(self._row, FLAG_LATE)
        if stale:
            self.timing_log.counts["stale_telemetry"] += stale
            self.timing_log.flag(self._row, FLAG_STALE)
        self._values["gap"] = float(self._gap)
        self._values["late"] = float(self._late_prev)

    def _record(self, read_at: float, tel: Telemetry) -> None:
        earliest = self._clock.arrival(read_at, tel.timestamp_us)
        self._row = self.timing_log.new_tick(self._k)
        self.timing_log.set(self._row, device_tick=tel.tick, device_time_us=tel.timestamp_us, arrival_s=read_at - self.link.t0,
                            earliest_arrival_s=earliest - self.link.t0, device_command_age_us=tel.last_cmd_age_us,
                            status=tel.status)
        self._arrival = read_at
        if self._await_seq is not None:  # the device's own word: was our last command applied before this tick?
            if tel.last_cmd_seq != self._await_seq:
                self.timing_log.counts["commands_not_applied_by_next_tick"] += 1
                self.timing_log.flag(self._row, FLAG_NOT_APPLIED)
            self._await_seq = None
        self._take(tel)
        st = tel.status
        if not st & Status.ARMED:
            why = f"its watchdog tripped (no valid command for {self.info.watchdog_ticks} periods)" if st & Status.WATCHDOG else \
                "it is in SAFE (legs straight)" if st & Status.SAFE else "its torque is off"
            raise self._error("telemetry", f"the device left ARMED at tick {tel.tick}: {why}" + self._stall_note([tel]))
        if st & Status.SERVO_RANGE:
            raise self._error("telemetry", f"the servo reported position {tel.servo_position}, outside 0..1023: check the "
                                           "servo bus wiring and the servo ID")
        if tel.servo_error:
            raise self._error("telemetry", f"servo fault: the servo reported error bits 0x{tel.servo_error:02x} "
                                           f"({servo_error_text(tel.servo_error)}) at tick {tel.tick}; an overload or "
                                           "overheating alarm drops its torque: check the load, the supply and its temperature")
        if st & Status.SERVO_TIMEOUT:
            self._servo_silent += 1
            n = self.settings.timing.max_consecutive_misses
            if self._servo_silent >= n:
                device = f"; the device reported ERROR SERVO_FAULT ({servo_error_text(self._servo_fault)})" \
                    if self._servo_fault is not None else ""
                raise self._error("telemetry", f"servo fault: the servo did not answer for {self._servo_silent} ticks in a row "
                                               f"(SERVO_TIMEOUT, limit {n}; q_a is stale){device}: check the servo's power "
                                               "supply, the bus wiring and the servo ID")
        else:
            self._servo_silent = 0

    def _take(self, tel: Telemetry) -> None:
        self._tel = tel
        cal = self.settings.calibration
        v = self._values
        v["q_u"] = cal.q_u(tel.encoder)
        v["q_a"] = cal.q_a(tel.servo_position)
        v["q_a_goal"] = cal.q_a(tel.goal_position)
        v["encoder"] = tel.encoder
        v["servo_position"] = tel.servo_position
        v["goal_position"] = tel.goal_position
        v["status"] = tel.status
        v["device_tick"] = tel.tick
        v["command_age_us"] = tel.last_cmd_age_us
        v["armed"] = float(bool(tel.status & Status.ARMED))
        v["watchdog"] = float(bool(tel.status & Status.WATCHDOG))

    def _miss(self, what: str, tick: int) -> None:
        self._misses += 1
        c = self.timing_log.counts
        c["misses"] += 1
        c["max_consecutive_misses"] = max(c["max_consecutive_misses"], self._misses)
        self._values["misses"] = self._misses
        self._event(what, device_tick=tick, consecutive=self._misses)
        n = self.settings.timing.max_consecutive_misses
        if self._misses >= n:
            raise self._error("telemetry" if what == "telemetry lost" else "write_inputs",
                              f"{self._misses} consecutive missed ticks (limit {n}; the last: {what} at device tick {tick})"
                              + self._stall_note())

    def _stall_note(self, later: list[Telemetry] | None = None) -> str:
        """"; the host stalled ..." when the recent rows show frames that waited for this process
        (hil.bridge.stall), with the device's view from the telemetry read after them: ``later``,
        else what is stashed and what the port holds now (read without waiting; the run is ending)."""
        if self.info is None:
            return ""
        if later is None:
            later = [m for _, m in self._stash]
            for _ in range(64):  # the port's backlog, a read at a time (a 100 ms stall: ~50 frames)
                try:
                    got = self.link.read(0.0)
                except LinkClosed:
                    break
                if not got:
                    break
                later += [m for _, m in got if isinstance(m, Telemetry)]
        note = host_stall(self.timing_log, self.settings.timing.max_consecutive_misses + 2, self._period,
                          self._armed_us, self.info.watchdog_ticks, later)
        return f"; {note}" if note else ""

    def read_outputs(self, t: float) -> None:
        s = self._signals
        v = self._values
        for i, n in self._out_idx:
            s[i] = v[n]

    def write_inputs(self, t: float) -> None:
        if self._in_slot is not None:
            self._q_a_ref = float(self._signals[self._in_slot])
        if not self._running:
            return
        if self._gap:
            self._late_prev = False
            return  # no fresh telemetry: nothing to answer; the device holds its goal
        now = time.perf_counter()
        if now - self._arrival > self.settings.timing.deadline:
            self._late_prev = True
            self.timing_log.counts["late_commands"] += 1
            self.timing_log.set(self._row, latency_us=(now - self._arrival) * 1e6)
            self.timing_log.flag(self._row, FLAG_LATE)
            self._miss("command late", self._tel.tick)
            return
        if not math.isfinite(self._q_a_ref):
            raise self._error("write_inputs", f"q_a_ref is {self._q_a_ref}: the controller produced no finite setpoint")
        goal = self.settings.calibration.goal(self._q_a_ref)
        try:
            sent = self.link.send(Setpoint(goal_position=goal, answers_tick=self._tel.tick))
        except LinkClosed as exc:
            self.link_lost = {"cause": "closed on write", "ms_since_last_byte": (time.perf_counter() - self.link.last_byte) * 1e3}
            raise self._error("write_inputs", f"link lost: {exc}") from None
        self._await_seq = (self.link.seq - 1) & 0xFFFF
        self.timing_log.set(self._row, command_sent_s=sent - self.link.t0, latency_us=(sent - self._arrival) * 1e6)
        self._late_prev = False
        self._misses = 0
        self._values["misses"] = 0

    # ------------------------------------------------------------------ the end
    def close(self) -> None:
        """Legs straight, then torque off, whatever ended the run; safe to call twice. Ctrl-C and
        SIGTERM are held off meanwhile (at most ~1.3 s), so a second Ctrl-C cannot cut the shutdown."""
        if self._closed:
            return
        self._closed = True
        if self._realtime:
            realtime.leave(self._scheduler, self.log)
        blocked = threading.current_thread() is threading.main_thread()
        sigs = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
        if blocked:
            signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
        try:
            self._shutdown()
        finally:
            if self.link is not None:
                self.link.close()
            if self.child is not None:
                code = self.child.stop()
                self._child_log = self.child.log_text()
                self.child.remove()
                self.log.append(f"{self.child.kind.what} stopped (exit code {code})")
            if blocked:
                try:
                    signal.pthread_sigmask(signal.SIG_UNBLOCK, sigs)
                except BaseException:  # an interrupt held off during shutdown: the run is ending anyway
                    self.log.append("an interrupt arrived during the safe shutdown; it was held until the end")

    def _shutdown(self) -> None:
        link = self.link
        if link is None or link.closed or self.info is None:
            return
        tm = self.settings.timing
        t0 = time.perf_counter()
        sd = self.shutdown
        try:
            reply = link.mode(Mode.SAFE, tm.mode_timeout)
            sd["safe_acknowledged"] = _acked(reply)
            # Wait until the legs are straight before the torque goes off (a limp servo would let them swing).
            centre = self.settings.calibration.servo_center
            straight = link.first(lambda m: isinstance(m, Telemetry)
                                     and abs(m.servo_position - centre) <= tm.settle_tolerance, tm.settle_timeout)
            sd["legs_straight_after_s"] = (time.perf_counter() - t0) if straight else None
            reply = link.mode(Mode.TORQUE_OFF, tm.mode_timeout)
            sd["torque_off_acknowledged"] = _acked(reply)
        except LinkClosed as exc:
            sd["error"] = str(exc)
        sd["duration_s"] = time.perf_counter() - t0
        self.log.append(f"shutdown: {sd}")
        self._event("shutdown", **sd)

    def events(self) -> list[dict]:
        return list(self._events)

    # ------------------------------------------------------------------ files
    def timing_summary(self) -> dict[str, Any]:
        dec = self.link.decoder if self.link is not None else None
        extra: dict[str, Any] = {
            "deadline_s": self.settings.timing.deadline,
            "link": {"port": self.settings.port, "baud": self.settings.baud,
                     "frames_ok": dec.frames_ok if dec else 0,
                     "rejected": dict(dec.rejected) if dec else {},
                     "crc_errors": dec.rejected["crc"] if dec else 0,
                     "resyncs": dec.rejected_total if dec else 0,
                     "bytes_discarded": dec.bytes_discarded if dec else 0},
            "link_lost": self.link_lost,
            "shutdown": self.shutdown,
        }
        if self.info is not None:
            extra["device"] = {"firmware": f"{self.info.fw_major}.{self.info.fw_minor}.{self.info.fw_patch}",
                               "boot_id": f"{self.info.boot_id:08x}", "tick_us": self.info.tick_us}
        stats = last_stats(self._child_log)
        if stats is not None and self._child_kind is not None:
            extra[self._child_kind.stats_key] = stats
        return self.timing_log.summary(extra)

    def run_warnings(self) -> list[str]:
        """A stand-in device (virtual, emulated) shares this machine: when its own clock ran a period
        or more late, the machine did not run it on time, and this run's misses, a link loss or a
        watchdog trip may be the machine's rather than the link's or the device's. Known only from
        the STATS line it logs on exit, so it is said after the run, as a warning (and in run.json)."""
        stats = last_stats(self._child_log) if self.child is not None else None
        late = clock_lateness(stats) if stats is not None else None
        if late is None or late[0] < self._period * 1e3:
            return []
        x, n = late
        if self.child.kind.name == VIRTUAL:  # type: ignore[union-attr]
            said = (f"the virtual bench's own clock woke up to {x:.1f} ms late in this run ({n} overrun{'s' if n != 1 else ''}): "
                    "it shares this machine, which did not run it on time")
        else:
            said = (f"the emulator fell up to {x:.1f} ms behind real time in this run ({n} slip{'s' if n != 1 else ''}): "
                    "it shares this machine, which stopped it or is too slow for it")
        return [said + ", so this run's misses, a link loss or a watchdog trip may be the machine's, not the link's "
                "or the device's (a real bench has a CPU of its own); see timing.json"]

    def write_artifacts(self, out_dir: Path, plots: bool) -> list[Path]:
        """timing.csv, timing.json, timing_histogram.png (every HIL run); virtual_bench.log (port = "virtual"),
        emulator.log (port = "emulated")."""
        out = Path(out_dir)
        paths = [self.timing_log.write_csv(out / "timing.csv"),
                 self.timing_log.write_json(out / "timing.json", self.timing_summary())]
        if self.timing_log.n > 1:
            paths.append(self.timing_log.write_histogram(out / "timing_histogram.png", f"{self.name}: HIL timing"))
        if self._child_log and self._child_kind is not None:
            p = out / self._child_kind.log_name
            p.write_text(self._child_log)
            paths.append(p)
        return paths


def _acked(reply: Message | None) -> bool:
    from hil.protocol import Ack

    return isinstance(reply, Ack)


def _describe(reply: Message | None) -> str:
    if reply is None:
        return "no answer"
    if isinstance(reply, Error):
        name = ErrorCode(reply.code).name if reply.code in ErrorCode._value2member_map_ else str(reply.code)
        return f"device ERROR {name}, detail {reply.detail}"
    return type(reply).__name__

