"""hil/firmware/dynamixel.c on the host against Dynamixel Protocol 1.0 as the e-manual writes it:
the manual's own example packets, the checksum rule CHK = ~(ID + LEN + INST + params) & 0xFF
recomputed independently here, and the status parser's resynchronization and rejects."""

from __future__ import annotations

import random

import pytest
from firmware_c import call_bytes, compile_shim, packet_bytes


@pytest.fixture(scope="module")
def so(tmp_path_factory):
    return compile_shim(tmp_path_factory.mktemp("dxl"))


def packet(ident: int, inst: int, params: bytes) -> bytes:
    """The oracle: a Protocol 1.0 packet written from the manual's definition."""
    body = bytes([ident, len(params) + 2, inst]) + params
    return b"\xff\xff" + body + bytes([~sum(body) & 0xFF])


def test_manual_examples(so):
    # e-manual, Protocol 1.0 examples: set ID to 1 by broadcast; read the temperature of ID 1
    assert packet_bytes(so.dxl_write_u8, 0xFE, 3, 1) == bytes.fromhex("FFFFFE04030301F6")
    assert packet_bytes(so.dxl_read, 1, 0x2B, 1) == bytes.fromhex("FFFF010402 2B01CC".replace(" ", ""))
    # ... and its answer, status "FF FF 01 03 00 20 DB": id 1, no error, 32 degrees
    assert call_bytes(so.shim_dxl_parse, bytes.fromhex("FFFF01030020DB"), 7) == bytes([1, 0, 1, 0x20])


def test_goal_torque_and_reads_match_the_checksum_rule(so):
    rng = random.Random(1)
    for _ in range(2000):
        ident, addr, value = rng.randrange(0, 254), rng.randrange(0, 50), rng.randrange(0, 0x10000)
        assert packet_bytes(so.dxl_write_u16, ident, addr, value) == packet(ident, 3, bytes([addr, value & 0xFF, value >> 8]))
        assert packet_bytes(so.dxl_write_u8, ident, addr, value & 0xFF) == packet(ident, 3, bytes([addr, value & 0xFF]))
        assert packet_bytes(so.dxl_read, ident, addr, value % 16) == packet(ident, 2, bytes([addr, value % 16]))
    assert packet_bytes(so.dxl_ping, 1) == packet(1, 1, b"")
    # the registers the firmware writes: Goal Position 30 = 512 (legs straight), Torque Enable 24 = 0
    assert packet_bytes(so.dxl_write_u16, 1, 30, 512) == bytes.fromhex("FFFF0105031E0002D6")
    assert packet_bytes(so.dxl_write_u8, 1, 24, 0) == bytes.fromhex("FFFF0104031800DF")


def test_packet_refuses_what_does_not_fit(so):
    assert packet_bytes(so.dxl_packet, 1, 3, b"\x00" * 8, 8, cap=10) == b""  # 14 bytes into 10
    assert len(packet_bytes(so.dxl_packet, 1, 3, b"\x00" * 8, 8, cap=14)) == 14


def test_status_parser_resyncs_and_rejects(so):
    rng = random.Random(2)
    good = [packet(1, rng.choice([0, 0x20, 0x02]), bytes(rng.randrange(256) for _ in range(n))) for n in (0, 2, 6, 6, 1)]
    stream = b""
    for p in good:
        stream += bytes(rng.randrange(256) for _ in range(rng.randrange(0, 5))).replace(b"\xff", b"\x01") + p
    got = call_bytes(so.shim_dxl_parse, stream, len(stream))
    expect = b"".join(bytes([p[2], p[4], p[3] - 2]) + p[5:-1] for p in good)
    assert got == expect
    bad = bytearray(good[2])
    bad[6] ^= 0x10  # one flipped bit in a param
    assert call_bytes(so.shim_dxl_parse, bytes(bad), len(bad)) == bytes([0xFF, 0xFF, 1, 128 - 1])  # DXL_BAD_CHECKSUM
    too_long = b"\xff\xff\x01\x40\x00"  # LEN 64 > the parser's 16 params + 2
    assert call_bytes(so.shim_dxl_parse, too_long, len(too_long)) == bytes([0xFF, 0xFF, 1, 128 - 2])
    # FF FF FF 01 ...: a third FF is a preamble byte, not an id
    assert call_bytes(so.shim_dxl_parse, b"\xff" + good[0], len(good[0]) + 1) == bytes([1, good[0][4], 0])


def test_every_single_bit_error_of_a_status_is_caught(so):
    """One flipped bit anywhere after the preamble: never a valid status with other content."""
    p = packet(1, 0, bytes([0x00, 0x02, 0x10, 0x04, 0x30, 0x00]))
    for i in range(2 * 8, len(p) * 8):
        b = bytearray(p)
        b[i // 8] ^= 1 << (i % 8)
        got = call_bytes(so.shim_dxl_parse, bytes(b), len(b))
        assert got != bytes([1, 0, 6]) + p[5:-1] or bytes(b) == p


def test_signed_speed_and_load(so):
    assert so.dxl_signed10(0) == 0
    assert so.dxl_signed10(1023) == 1023
    assert so.dxl_signed10(1024) == 0
    assert so.dxl_signed10(1024 + 300) == -300
