"""Unit conversions between the device's counts and the model's radians, as pure functions.

Why here and not in the bridge: the virtual bench (quantizing the plant) and the bridge
(de-quantizing the telemetry) must use the very same calibration, or their errors would add.
Defaults are the RX-24F's (seeds README): 512 = legs straight, 300/1023 deg per count, angle
limits 512 +/- 308 counts.
"""

from __future__ import annotations

import math

SERVO_CENTER = 512
SERVO_MAX_COUNT = 1023
SERVO_DEG_PER_COUNT = 300.0 / 1023.0
SERVO_LIMIT_HALF_RANGE = 308
SERVO_MIN = SERVO_CENTER - SERVO_LIMIT_HALF_RANGE  # 204
SERVO_MAX = SERVO_CENTER + SERVO_LIMIT_HALF_RANGE  # 820
ENCODER_CPR_DEFAULT = 4096


def servo_counts_to_rad(counts: float, center: int = SERVO_CENTER, deg_per_count: float = SERVO_DEG_PER_COUNT) -> float:
    """Hip angle q_a [rad] of a servo position; 0 rad = legs straight."""
    return math.radians((counts - center) * deg_per_count)


def rad_to_servo_counts(
    q_a: float,
    center: int = SERVO_CENTER,
    deg_per_count: float = SERVO_DEG_PER_COUNT,
    lo: int = SERVO_MIN,
    hi: int = SERVO_MAX,
) -> int:
    """The nearest servo position to q_a [rad], clamped to the servo's angle limits [lo, hi]."""
    if not math.isfinite(q_a):
        raise ValueError(f"servo angle must be finite, got {q_a!r}")
    return max(lo, min(hi, center + round(math.degrees(q_a) / deg_per_count)))


def encoder_counts_to_rad(counts: int, counts_per_rev: int = ENCODER_CPR_DEFAULT, zero: int = 0) -> float:
    """Bar angle q_u [rad] of an encoder count; ``zero`` is the count at q_u = 0 (hanging down)."""
    return 2.0 * math.pi * (counts - zero) / counts_per_rev


def rad_to_encoder_counts(q_u: float, counts_per_rev: int = ENCODER_CPR_DEFAULT, zero: int = 0) -> int:
    """The encoder's reading at q_u [rad]: the nearest count (quantization error within +/- half a count)."""
    return zero + round(q_u * counts_per_rev / (2.0 * math.pi))
