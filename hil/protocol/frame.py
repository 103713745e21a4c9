"""Frame encoding: header + payload + CRC-32, COBS-stuffed, terminated by 0x00.

Why CRC-32 and not CRC-16/CCITT: a bit flip on the wire that hits a COBS code byte moves the
restored zeros, so the decoded frame differs in many bytes, not in the flipped bits alone; a
CRC-16 then lets 1 in 65536 such frames through (measured by benchmarks/fuzz_protocol.py
--crc16), a CRC-32 1 in 4e9. The 2 extra bytes cost 20 us per frame at 1 Mbaud. See
docs/hil-protocol.md.

Why zlib.crc32 and not the ``crc`` package on this path: they compute the same CRC-32, but
the ``crc`` package (pure Python, table-driven) takes 101 us per 33-byte frame and zlib 0.11 us
(measured on this machine, noisy); at 500 Hz with a 1 ms host deadline that difference is a
fifth of the budget. The ``crc`` package stays the independent oracle: vectors.json's CRCs
come from it (hil/protocol/vectors.py) and the tests check both against it.
"""

from __future__ import annotations

import struct
import zlib

from cobs import cobs

from .messages import CRC_SIZE, HEADER, Message

DELIMITER = b"\x00"

def crc32(data: bytes) -> int:
    """CRC-32 (ISO-HDLC: poly 0x04C11DB7 reflected, init and xorout 0xFFFFFFFF; check 0xCBF43926)."""
    return zlib.crc32(data)


def frame_body(msg: Message) -> bytes:
    """The unstuffed frame: header, payload, CRC-32 little-endian over both. Sequence numbers and
    timestamps wrap (the sender's counters run on); a payload field that does not fit is the
    sender's bug and raises ValueError naming it, never silently wrapped."""
    body = HEADER.pack(msg.version & 0xFF, msg.TYPE, msg.seq & 0xFFFF, msg.timestamp_us & 0xFFFFFFFF)
    try:
        body += msg.LAYOUT.pack(*msg.payload_values())
    except (struct.error, TypeError, ValueError):
        raise ValueError("; ".join(msg.out_of_range()) or f"cannot encode {msg!r}") from None
    return body + crc32(body).to_bytes(CRC_SIZE, "little")


def encode(msg: Message) -> bytes:
    """The bytes to put on the wire for ``msg``: 0x00 + COBS(frame) + 0x00 (ValueError if a
    payload field does not fit its type).

    Why a delimiter in front too: it ends whatever garbage came before, so no good frame is ever
    lost to line noise preceding it (one byte, 10 us at 1 Mbaud); the receiver ignores the empty
    frames this makes between consecutive frames."""
    return DELIMITER + cobs.encode(frame_body(msg)) + DELIMITER
