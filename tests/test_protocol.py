"""hil.protocol: encode/decode round trips against the shared vectors, every reject reason,
resynchronization, and the unit conversions against closed forms."""

from __future__ import annotations

import json
import math
import random
import zlib
from pathlib import Path

import crc
import pytest
from cobs import cobs

from hil.protocol import (
    FRAME_SIZES,
    MESSAGE_CLASSES,
    PROTOCOL_VERSION,
    Decoder,
    Hello,
    MsgType,
    Setpoint,
    Telemetry,
    crc32,
    encode,
    encoder_counts_to_rad,
    rad_to_encoder_counts,
    rad_to_servo_counts,
    servo_counts_to_rad,
)
from hil.protocol import vectors as vectors_mod

VECTORS = json.loads((Path(vectors_mod.__file__).with_name("vectors.json")).read_text())


def _msg(v: dict):
    return MESSAGE_CLASSES[MsgType[v["type"]]](**v["fields"])


def test_vectors_file_is_what_the_generator_makes():
    assert vectors_mod.generate() == VECTORS, "vectors.json is stale: run python -m hil.protocol.vectors"


def test_crc_is_crc32_iso_hdlc_by_the_crc_package():
    oracle = crc.Calculator(crc.Crc32.CRC32, optimized=True)
    rng = random.Random(3)
    for n in (0, 1, 9, 33, 42):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert crc32(data) == oracle.checksum(data) == zlib.crc32(data)
    assert crc32(b"123456789") == 0xCBF43926


@pytest.mark.parametrize("v", VECTORS["valid"], ids=lambda v: v["type"])
def test_encode_and_decode_every_vector(v):
    msg = _msg(v)
    wire = encode(msg)
    assert wire.hex() == v["wire"]
    assert wire[0] == 0 and wire[-1] == 0 and 0 not in wire[1:-1]
    assert len(cobs.decode(wire[1:-1])) == FRAME_SIZES[msg.TYPE]
    assert Decoder().feed(wire) == [msg]


def test_every_invalid_vector_is_rejected_for_its_reason():
    for v in VECTORS["invalid"]:
        d = Decoder()
        assert d.feed(bytes.fromhex(v["wire"])) == []
        assert d.rejected[v["reason"]] == 1 and d.rejected_total == 1, (v, d.rejected)


def test_byte_by_byte_feeding_and_resync_after_garbage():
    msgs = [_msg(v) for v in VECTORS["valid"]]
    stream = b"".join(encode(m) for m in msgs)
    d = Decoder()
    got = [m for b in stream for m in d.feed(bytes([b]))]
    assert got == msgs and d.rejected_total == 0
    # garbage without any 0x00, longer than any frame, then a frame: the frame survives
    d = Decoder()
    assert d.feed(bytes(range(1, 256)) * 3 + encode(msgs[5])) == [msgs[5]]
    assert d.rejected["length"] == 1 and d.bytes_discarded == 255 * 3


def test_version_mismatch_is_counted_and_named():
    d = Decoder()
    assert d.feed(encode(Hello(version=PROTOCOL_VERSION + 1, seq=0x1234))) == []
    assert d.rejected["version"] == 1 and d.last_foreign_version == PROTOCOL_VERSION + 1
    assert (d.last_foreign_type, d.last_foreign_seq) == (Hello.TYPE, 0x1234)  # for VERSION_MISMATCH's reference


def test_out_of_range_field_is_an_error_not_a_wrap():
    with pytest.raises(ValueError, match=r"Setpoint.goal_position = 70000 does not fit uint16 \(0..65535\)"):
        encode(Setpoint(goal_position=70000))
    with pytest.raises(ValueError, match=r"Telemetry.encoder = 2147483648 does not fit int32.*"
                                         r"Telemetry.servo_speed = -40000 does not fit int16"):
        encode(Telemetry(encoder=2**31, servo_speed=-40000))
    # counters wrap
    assert Decoder().feed(encode(Hello(seq=70000, timestamp_us=2**32 + 5))) == [Hello(seq=70000 & 0xFFFF, timestamp_us=5)]


def test_servo_conversions():
    assert servo_counts_to_rad(512) == 0.0
    assert servo_counts_to_rad(512 + 1023) == pytest.approx(math.radians(300.0))
    assert servo_counts_to_rad(820) == pytest.approx(math.radians(308 * 300 / 1023))  # ~ +90.3 deg
    assert rad_to_servo_counts(0.0) == 512
    assert rad_to_servo_counts(math.radians(45.0)) == 512 + round(45 * 1023 / 300)
    assert rad_to_servo_counts(10.0) == 820 and rad_to_servo_counts(-10.0) == 204
    for c in range(204, 821):
        assert rad_to_servo_counts(servo_counts_to_rad(c)) == c
    with pytest.raises(ValueError, match="finite"):
        rad_to_servo_counts(float("nan"))


def test_encoder_conversions():
    assert encoder_counts_to_rad(1024, 4096) == pytest.approx(math.pi / 2)
    assert encoder_counts_to_rad(100, 4096, zero=100) == 0.0
    assert rad_to_encoder_counts(-math.pi, 4096, zero=7) == 7 - 2048
    rng = random.Random(5)
    for _ in range(1000):
        q = rng.uniform(-20, 20)
        err = encoder_counts_to_rad(rad_to_encoder_counts(q, 4096, 3), 4096, 3) - q
        assert abs(err) <= math.pi / 4096 + 1e-12  # half a count
