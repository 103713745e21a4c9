"""The HIL wire protocol (docs/hil-protocol.md): messages, ``encode``, the incremental ``Decoder``,
and the count <-> radian conversions. Pure functions and classes, no I/O."""

from .decoder import REJECT_REASONS, Decoder
from .frame import crc32, encode, frame_body
from .messages import (
    FRAME_SIZES,
    MAX_ENCODED,
    MAX_FRAME,
    MESSAGE_CLASSES,
    PROTOCOL_VERSION,
    Ack,
    Error,
    ErrorCode,
    Hello,
    Info,
    Message,
    Mode,
    ModeCommand,
    MsgType,
    Setpoint,
    Status,
    Telemetry,
)
from .units import (
    ENCODER_CPR_DEFAULT,
    SERVO_CENTER,
    SERVO_DEG_PER_COUNT,
    SERVO_MAX,
    SERVO_MAX_COUNT,
    SERVO_MIN,
    encoder_counts_to_rad,
    rad_to_encoder_counts,
    rad_to_servo_counts,
    servo_counts_to_rad,
)

__all__ = [
    # decoder
    "REJECT_REASONS", "Decoder",
    # frame
    "crc32", "encode", "frame_body",
    # messages
    "FRAME_SIZES", "MAX_ENCODED", "MAX_FRAME", "MESSAGE_CLASSES", "PROTOCOL_VERSION",
    "Ack", "Error", "ErrorCode", "Hello", "Info", "Message", "Mode", "ModeCommand", "MsgType", "Setpoint", "Status", "Telemetry",
    # units
    "ENCODER_CPR_DEFAULT", "SERVO_CENTER", "SERVO_DEG_PER_COUNT", "SERVO_MAX", "SERVO_MAX_COUNT", "SERVO_MIN",
    "encoder_counts_to_rad", "rad_to_encoder_counts", "rad_to_servo_counts", "servo_counts_to_rad",
]
