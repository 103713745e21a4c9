"""The decoder's robustness claims on 1e5 fuzzed frames (benchmarks/fuzz_protocol.py runs 1e6):
never raises, accepts no frame with 1-3 flipped bits, truncated, with a byte inserted or deleted,
and decodes the next valid frame after any of them or after garbage."""

from __future__ import annotations

import pytest

from hil.protocol import FRAME_SIZES, fuzz


@pytest.mark.slow
def test_fuzz_1e5():
    report = fuzz.run(100_000, seed=7)
    assert report["crashes"] == 0
    assert report["resync_failed"] == 0
    for kind, counts in report["per_kind"].items():
        assert counts["trials"] >= 100_000 // 7
        assert counts["accepted"] == 0, (kind, counts)
    # the sentinel frame after every trial decoded, and the mutations were really rejected
    assert report["decoder"]["frames_ok"] == 100_000
    assert sum(report["decoder"]["rejected"].values()) >= 6 * 100_000 // 7


def test_crc32_detects_every_1_to_3_bit_error_at_every_frame_size():
    """Exhaustive over all C(8L, <=3) patterns, by the CRC's linearity (see fuzz.undetected_bit_errors)."""
    for size in set(FRAME_SIZES.values()):
        assert fuzz.undetected_bit_errors(size) == 0, size


@pytest.mark.slow
def test_every_1_to_3_bit_error_in_a_frame_is_rejected_by_the_decoder():
    """Exhaustive and end to end, independent of the linearity argument: every pattern of 1, 2 or 3
    flipped bits in a HELLO frame (12 bytes unstuffed, C(96,3) + C(96,2) + 96 patterns), re-stuffed
    so that only the frame's content is wrong, is refused by the real Decoder."""
    from itertools import combinations

    from cobs import cobs

    from hil.protocol import Decoder, Hello, frame_body

    body = frame_body(Hello(seq=0x1234, timestamp_us=0xDEADBEEF))
    dec = Decoder()
    patterns = 0
    for k in (1, 2, 3):
        for bits in combinations(range(8 * len(body)), k):
            b = bytearray(body)
            for bit in bits:
                b[bit // 8] ^= 1 << (bit % 8)
            assert dec.feed(b"\x00" + cobs.encode(bytes(b)) + b"\x00") == [], bits
            patterns += 1
    assert patterns == 96 + 4560 + 142880
    assert dec.rejected_total == patterns and dec.frames_ok == 0
