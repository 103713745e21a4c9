"""The bench component's settings: port, calibration, timeouts, deadline, stand-in device options.

Why one validated dataclass per concern, checked at load: a wrong calibration or a misspelt
fault option must be refused by ``pysim check`` with every problem listed, before any port opens
and long before a servo moves. Defaults are SUGAR's (seeds README): a 1,000,000 baud link, a
4096-count encoder, the RX-24F's 512 = legs straight, 300/1023 degrees per count, 512 +/- 308.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from hil.protocol import ENCODER_CPR_DEFAULT, SERVO_CENTER, SERVO_DEG_PER_COUNT, SERVO_MAX, SERVO_MIN
from hil.protocol.units import encoder_counts_to_rad, rad_to_servo_counts, servo_counts_to_rad

from .child import EMULATED, START_KEYS, VIRTUAL
from .port import not_a_serial_device


@dataclass(frozen=True)
class Calibration:
    """Counts <-> radians. ``encoder_zero`` is the count that reads q_u = 0 (hanging straight down)
    after any on-device zeroing; ``servo_center`` the servo count at legs straight (q_a = 0)."""

    encoder_cpr: int = ENCODER_CPR_DEFAULT
    encoder_zero: int = 0
    encoder_sign: int = 1  # -1 if the encoder counts against the model's q_u direction
    servo_center: int = SERVO_CENTER
    servo_deg_per_count: float = SERVO_DEG_PER_COUNT
    servo_min: int = SERVO_MIN
    servo_max: int = SERVO_MAX

    def problems(self) -> list[str]:
        out = []
        if self.encoder_cpr <= 0:
            out.append(f"calibration.encoder_cpr must be > 0, got {self.encoder_cpr}")
        if self.encoder_sign not in (1, -1):
            out.append(f"calibration.encoder_sign must be 1 or -1, got {self.encoder_sign}")
        if not self.servo_deg_per_count > 0:
            out.append(f"calibration.servo_deg_per_count must be > 0, got {self.servo_deg_per_count}")
        if not 0 <= self.servo_min <= self.servo_center <= self.servo_max <= 1023:
            out.append(f"calibration needs 0 <= servo_min <= servo_center <= servo_max <= 1023, got "
                       f"{self.servo_min} <= {self.servo_center} <= {self.servo_max}")
        return out

    def q_u(self, encoder: int) -> float:
        return self.encoder_sign * encoder_counts_to_rad(encoder, self.encoder_cpr, self.encoder_zero)

    def q_a(self, servo: int) -> float:
        return servo_counts_to_rad(servo, self.servo_center, self.servo_deg_per_count)

    def goal(self, q_a_ref: float) -> int:
        """The servo goal for q_a_ref [rad], clamped to the limits (the device clamps too and says so)."""
        return rad_to_servo_counts(q_a_ref, self.servo_center, self.servo_deg_per_count, self.servo_min, self.servo_max)


@dataclass(frozen=True)
class Timing:
    """Deadlines and timeouts [s] (fractions of the 2 ms period where it matters).

    ``deadline``: a command later than this after its telemetry's arrival is not sent (the device
    holds its goal) and counts as a miss. ``link_timeout``: no byte at all for this long is a lost
    link (3 periods: the run ends within 10 ms). A lost telemetry frame is known by the next one's
    tick number, not by a timeout (see hil.bridge.component)."""

    deadline: float = 0.001
    link_timeout: float = 0.006
    max_consecutive_misses: int = 5
    handshake_timeout: float = 2.0
    mode_timeout: float = 0.2
    settle_timeout: float = 1.0  # at shutdown: legs straight, wait at most this long before torque off
    settle_tolerance: int = 4  # servo counts from centre that count as straight

    def problems(self) -> list[str]:
        out = [f"timing.{f.name} must be > 0, got {getattr(self, f.name)}" for f in fields(self)
               if not getattr(self, f.name) > 0]
        return out


MANIFOLD_KEYS = ("q_u", "p_u", "I")


def virtual_option_names() -> set[str]:
    """The virtual bench's CLI options (dest names): the keys ``virtual = {...}`` takes, plus
    ``manifold``. Read from its argument parser, so the two cannot drift apart."""
    from hil.virtual_bench.cli import parser

    return {a.dest for a in parser()._actions if a.dest not in ("help", "link", "log_file")}


def emulated_option_names() -> set[str]:
    """The emulator's options (hil.emulator.launcher): the keys ``emulated = {...}`` takes, plus
    ``manifold``. ``link`` and ``duration`` belong to the run, not to the system file."""
    from hil.emulator.launcher import FIRMWARE_OPTIONS, OPTIONS

    return set(OPTIONS + FIRMWARE_OPTIONS) - {"link", "duration"}


def child_problems(kind: str, options: dict[str, Any]) -> list[str]:
    """Every problem of a ``virtual = {...}`` / ``emulated = {...}`` table (unknown names listed
    with what the device takes; the start given once). The virtual bench's values are checked by
    its own rules (type, range: hil.virtual_bench.cli.option_problems), so a bad one is refused by
    ``pysim check`` rather than by the bench's argument parser when the run starts."""
    allowed = virtual_option_names() if kind == VIRTUAL else emulated_option_names()
    what = "the virtual bench" if kind == VIRTUAL else "the emulator"
    out = []
    unknown = sorted(set(options) - allowed - {"manifold"})
    if unknown:
        out.append(f"{kind}: unknown option(s) {unknown}; {what} takes: {', '.join(sorted(allowed | {'manifold'}))}")
    if kind == VIRTUAL:
        from hil.virtual_bench.cli import option_problems

        out += option_problems({k: v for k, v in options.items() if k in allowed}, lambda k: f"{kind}.{k}")
    for k, v in options.items():
        if k == "manifold":
            if not isinstance(v, dict) or set(v) != set(MANIFOLD_KEYS):
                out.append(f"{kind}.manifold must be a table {{ q_u = ..., p_u = ..., I = ... }}, got {v!r}")
            elif any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v.values()):
                out.append(f"{kind}.manifold values must be finite numbers, got {v!r}")
        elif kind != VIRTUAL and isinstance(v, (dict, list)):
            out.append(f"{kind}.{k} must be a number, a string or true/false, got {v!r}")
    if "manifold" in options and any(k in options for k in START_KEYS):
        out.append(f"{kind}: give the start either as manifold = {{q_u, p_u, I}} or as {', '.join(START_KEYS)}, not both")
    return out


@dataclass(frozen=True)
class BenchSettings:
    port: str
    baud: int = 1_000_000
    calibration: Calibration = field(default_factory=Calibration)
    timing: Timing = field(default_factory=Timing)
    zero_encoder: bool = False
    virtual: dict[str, Any] = field(default_factory=dict)
    realtime_priority: int = 5
    emulated: dict[str, Any] = field(default_factory=dict)

    @property
    def child(self) -> str | None:
        """The stand-in device this run starts ("virtual", "emulated"), or None for a port."""
        return self.port if self.port in (VIRTUAL, EMULATED) else None

    @property
    def child_options(self) -> dict[str, Any]:
        return self.virtual if self.port == VIRTUAL else self.emulated


def _table(cls: type, where: str, value: Any, problems: list[str]) -> Any:
    if value is None:
        return cls()
    if not isinstance(value, dict):
        problems.append(f"{where} must be a table, got {value!r}")
        return cls()
    names = {f.name: f for f in fields(cls)}
    unknown = sorted(set(value) - set(names))
    if unknown:
        problems.append(f"{where}: unknown key(s) {unknown}; it takes: {', '.join(names)}")
    kwargs = {}
    for k, v in value.items():
        if k not in names:
            continue
        default = names[k].default
        if isinstance(default, int) and not isinstance(default, bool):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not float(v).is_integer():
                problems.append(f"{where}.{k} must be an integer, got {v!r}")
                continue
            v = int(v)
        elif isinstance(default, float):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                problems.append(f"{where}.{k} must be a number, got {v!r}")
                continue
            v = float(v)
        kwargs[k] = v
    return cls(**kwargs)


def parse_settings(port: Any, baud: Any, calibration: Any, timing: Any, zero_encoder: Any, virtual: Any,
                   realtime_priority: Any = 5, emulated: Any = None) -> BenchSettings:
    """Every problem at once (ValueError listing them), else the settings."""
    problems: list[str] = []
    if not isinstance(port, str) or not port:
        problems.append(f"port must be a device path (e.g. \"/dev/ttyACM0\"), a pty path, \"virtual\" or \"emulated\", "
                        f"got {port!r}")
        port = VIRTUAL
    elif port not in (VIRTUAL, EMULATED) and (found := not_a_serial_device(port)):
        problems.append(found)
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        problems.append(f"baud must be a positive integer (default 1000000), got {baud!r}")
        baud = 1_000_000
    cal = _table(Calibration, "calibration", calibration, problems)
    tim = _table(Timing, "timing", timing, problems)
    problems += cal.problems() + tim.problems()
    if not isinstance(zero_encoder, bool):
        problems.append(f"zero_encoder must be true or false, got {zero_encoder!r}")
    tables = {}
    for kind, value in ((VIRTUAL, virtual), (EMULATED, emulated)):
        table = dict(value or {}) if isinstance(value, dict) or value is None else value
        what = "virtual-bench" if kind == VIRTUAL else "emulator"
        if not isinstance(table, dict):
            problems.append(f"{kind} must be a table of {what} options, got {table!r}")
            table = {}
        if table and port != kind:
            problems.append(f"{kind} = {{...}} options are for port = \"{kind}\" only (port is {port!r})")
        elif table:
            problems += child_problems(kind, table)
        tables[kind] = table
    if isinstance(realtime_priority, bool) or not isinstance(realtime_priority, int) or not 0 <= realtime_priority <= 99:
        problems.append(f"realtime_priority must be an integer 0..99 (0 = off), got {realtime_priority!r}")
        realtime_priority = 0
    if problems:
        raise ValueError("; ".join(problems))
    return BenchSettings(port, baud, cal, tim, bool(zero_encoder), tables[VIRTUAL], realtime_priority, tables[EMULATED])
