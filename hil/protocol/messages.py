"""The protocol's messages as dataclasses, and their fixed little-endian payload layouts.

Why fixed layouts with no length byte: every message type has exactly one size, so the decoder
rejects any truncated or padded frame by its length alone, before trusting the CRC. The layouts
here are the single source of truth; docs/hil-protocol.md tables and hil/firmware/protocol.c
mirror them, and hil/protocol/vectors.json pins both to the same bytes.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, fields
from typing import ClassVar

PROTOCOL_VERSION = 2
"""Bumped on any change of a layout, a message type or a rule; sides refuse any other version."""

HEADER = struct.Struct("<BBHI")  # version, type, seq, timestamp_us
CRC_SIZE = 4


class MsgType(enum.IntEnum):
    HELLO = 0x01
    INFO = 0x02
    TELEMETRY = 0x10
    SETPOINT = 0x20
    MODE = 0x30
    ACK = 0x40
    ERROR = 0x41


class Mode(enum.IntEnum):
    """MODE command argument."""

    ARM = 1  # torque on, follow setpoints; clears the watchdog flag
    SAFE = 2  # torque on, legs straight (goal = servo centre), setpoints refused
    TORQUE_OFF = 3  # servo limp
    SET_ENCODER_ZERO = 4  # the encoder reads 0 here from now on (refused while armed)


class Status(enum.IntFlag):
    """TELEMETRY status bits."""

    WATCHDOG = 1 << 0  # the device watchdog tripped since the last ARM
    TORQUE_ENABLED = 1 << 1
    ARMED = 1 << 2  # following setpoints
    SAFE = 1 << 3  # holding legs straight
    SPEED_VALID = 1 << 4
    LOAD_VALID = 1 << 5
    SERVO_TIMEOUT = 1 << 6  # the servo did not answer this tick; position is the last good one
    SERVO_RANGE = 1 << 7  # the servo answered a position outside 0..1023 (raw value reported)
    GOAL_CLAMPED = 1 << 8  # the last setpoint lay outside the servo limits and was clamped
    ENCODER_ZEROED = 1 << 9  # SET_ENCODER_ZERO was applied since boot


class ErrorCode(enum.IntEnum):
    VERSION_MISMATCH = 1  # detail: the sender's own protocol version
    NOT_ARMED = 2  # a SETPOINT while not armed; detail: the state bits (0-3, 8, 9), never the servo bits 4-7
    BAD_STATE = 3  # a MODE not allowed now (e.g. SET_ENCODER_ZERO while armed); detail: the mode
    BAD_ARGUMENT = 4  # unknown mode, a type the device does not take, a SETPOINT answering a future tick; detail: the value
    SERVO_FAULT = 5  # detail: servo error bits


@dataclass(kw_only=True)
class Message:
    """Header fields every frame carries. ``seq`` counts the sender's frames (wraps at 2^16);
    ``timestamp_us`` is the sender's microsecond clock (wraps at 2^32, ~71 min)."""

    seq: int = 0
    timestamp_us: int = 0
    version: int = PROTOCOL_VERSION

    TYPE: ClassVar[MsgType]
    LAYOUT: ClassVar[struct.Struct]

    @classmethod
    def payload_names(cls) -> tuple[str, ...]:
        """The payload fields in wire order (the dataclass field order is the layout order)."""
        return tuple(f.name for f in fields(cls) if f.name not in HEADER_FIELDS)

    def payload_values(self) -> tuple[int, ...]:
        return tuple(int(getattr(self, name)) for name in self.payload_names())

    @classmethod
    def field_ranges(cls) -> dict[str, tuple[str, int, int]]:
        """Every field (header included) -> (C type, min, max), from the struct codes."""
        codes = dict(zip(HEADER_FIELDS_WIRE, "HI", strict=True))
        codes.update(zip(cls.payload_names(), cls.LAYOUT.format.lstrip("<"), strict=True))
        return {name: _CODE_RANGES[code] for name, code in codes.items()}

    def out_of_range(self) -> list[str]:
        """Each field that does not fit its wire type, named with its value and range."""
        return [f"{type(self).__name__}.{name} = {getattr(self, name)!r} does not fit {ctype} ({lo}..{hi})"
                for name, (ctype, lo, hi) in self.field_ranges().items()
                if not (isinstance(getattr(self, name), int) and lo <= getattr(self, name) <= hi)]


HEADER_FIELDS = ("seq", "timestamp_us", "version")
HEADER_FIELDS_WIRE = ("seq", "timestamp_us")  # range-checked; version is a byte the sender sets
_CODE_RANGES = {"B": ("uint8", 0, 0xFF), "H": ("uint16", 0, 0xFFFF), "I": ("uint32", 0, 0xFFFFFFFF),
                "h": ("int16", -0x8000, 0x7FFF), "i": ("int32", -0x80000000, 0x7FFFFFFF)}


@dataclass(kw_only=True)
class Hello(Message):
    """Host -> device at connect: asks for INFO. No payload."""

    TYPE: ClassVar[MsgType] = MsgType.HELLO
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<")


@dataclass(kw_only=True)
class Info(Message):
    """Device -> host: answers HELLO (ref_type HELLO, ref_seq its seq), and is sent unsolicited at
    boot (ref_type 0; a new boot_id = a reboot). Why the reference: a host that sends HELLO just as
    the device boots could otherwise take the boot INFO for its answer."""

    fw_major: int = 0
    fw_minor: int = 0
    fw_patch: int = 0
    encoder_cpr: int = 4096
    servo_model: int = 24  # Dynamixel model number; RX-24F = 24
    servo_center: int = 512
    servo_min: int = 204
    servo_max: int = 820
    servo_max_count: int = 1023
    servo_range_cdeg: int = 30000  # servo_max_count spans this many 1/100 degrees
    tick_us: int = 2000
    watchdog_ticks: int = 5
    torque_off_ms: int = 1000
    boot_id: int = 0
    ref_type: int = 0  # HELLO (0x01) when this INFO answers one, 0 when unsolicited (at boot)
    ref_seq: int = 0  # that HELLO's header seq (0 when unsolicited)

    TYPE: ClassVar[MsgType] = MsgType.INFO
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BBBIHHHHHHIBHIBH")


@dataclass(kw_only=True)
class Telemetry(Message):
    """Device -> host, every tick, in every state."""

    tick: int = 0
    encoder: int = 0  # int32, counts from the zero
    servo_position: int = 512  # raw Present Position
    servo_speed: int = 0  # int16, Dynamixel units (0.111 rpm), valid if SPEED_VALID
    servo_load: int = 0  # int16, 1/1023 of max torque, valid if LOAD_VALID
    goal_position: int = 512  # the goal the servo holds now
    status: int = 0  # Status bits
    servo_error: int = 0  # Dynamixel error byte
    last_cmd_seq: int = 0  # header seq of the last SETPOINT applied
    last_cmd_age_us: int = 0xFFFF  # saturates at 65535 (also: none yet)

    TYPE: ClassVar[MsgType] = MsgType.TELEMETRY
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IiHhhHHBHH")


@dataclass(kw_only=True)
class Setpoint(Message):
    """Host -> device: the servo goal, answering telemetry ``answers_tick``."""

    goal_position: int = 512
    answers_tick: int = 0

    TYPE: ClassVar[MsgType] = MsgType.SETPOINT
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HI")


@dataclass(kw_only=True)
class ModeCommand(Message):
    """Host -> device: ARM, SAFE, TORQUE_OFF or SET_ENCODER_ZERO (``Mode``); answered by ACK or ERROR."""

    mode: int = Mode.SAFE

    TYPE: ClassVar[MsgType] = MsgType.MODE
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<B")


@dataclass(kw_only=True)
class Ack(Message):
    """Device -> host: the frame (type, seq) was accepted."""

    acked_type: int = 0
    acked_seq: int = 0

    TYPE: ClassVar[MsgType] = MsgType.ACK
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BH")


@dataclass(kw_only=True)
class Error(Message):
    """Either way: the frame (type, seq) was refused, with an ``ErrorCode`` and a detail value."""

    code: int = 0
    ref_type: int = 0
    ref_seq: int = 0
    detail: int = 0  # int32

    TYPE: ClassVar[MsgType] = MsgType.ERROR
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BBHi")


MESSAGE_CLASSES: dict[int, type[Message]] = {cls.TYPE: cls for cls in (Hello, Info, Telemetry, Setpoint, ModeCommand, Ack, Error)}
FRAME_SIZES: dict[int, int] = {t: HEADER.size + cls.LAYOUT.size + CRC_SIZE for t, cls in MESSAGE_CLASSES.items()}
MAX_FRAME = max(FRAME_SIZES.values())
MAX_ENCODED = MAX_FRAME + 1  # COBS adds one byte per started 254; the delimiter is not counted
