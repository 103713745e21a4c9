"""Generate hil/protocol/vectors.json: the shared test vectors both implementations must meet.

Run ``python -m hil.protocol.vectors`` after any layout change (and bump PROTOCOL_VERSION).
Why the CRC here comes from the ``crc`` package and the stuffing from ``cobs``, not from
hil.protocol.frame: the vectors are then an independent statement of the wire format, which
frame.py (zlib) and protocol.c (nibble table, own COBS) are both tested against.
"""

from __future__ import annotations

import json
import random
import struct
from dataclasses import asdict
from pathlib import Path

import crc
from cobs import cobs

from .messages import HEADER, MESSAGE_CLASSES, PROTOCOL_VERSION, Message

PATH = Path(__file__).with_name("vectors.json")
_CRC32 = crc.Calculator(crc.Crc32.CRC32, optimized=True)

def field_ranges(cls: type[Message]) -> dict[str, tuple[int, int]]:
    """Each payload field's (min, max)."""
    ranges = cls.field_ranges()
    return {name: ranges[name][1:] for name in cls.payload_names()}


def random_message(cls: type[Message], rng: random.Random, version: int = PROTOCOL_VERSION) -> Message:
    """A message with every field drawn uniformly from its full range (edges included often)."""

    def draw(lo: int, hi: int) -> int:
        r = rng.random()
        return lo if r < 0.1 else hi if r < 0.2 else rng.randint(lo, hi)

    values = {name: draw(lo, hi) for name, (lo, hi) in field_ranges(cls).items()}
    return cls(seq=draw(0, 0xFFFF), timestamp_us=draw(0, 0xFFFFFFFF), version=version, **values)


def wire_of(msg: Message) -> bytes:
    body = HEADER.pack(msg.version, msg.TYPE, msg.seq, msg.timestamp_us) + msg.LAYOUT.pack(*msg.payload_values())
    body += struct.pack("<I", _CRC32.checksum(body))
    return b"\x00" + cobs.encode(body) + b"\x00"


def vector(msg: Message) -> dict:
    return {"type": msg.TYPE.name, "fields": asdict(msg), "wire": wire_of(msg).hex()}


def generate(seed: int = 20261214) -> dict:
    rng = random.Random(seed)
    valid = []
    for cls in MESSAGE_CLASSES.values():
        valid.append(vector(cls()))  # the defaults
        lo = {n: r[0] for n, r in field_ranges(cls).items()}
        hi = {n: r[1] for n, r in field_ranges(cls).items()}
        valid.append(vector(cls(seq=0, timestamp_us=0, **lo)))
        valid.append(vector(cls(seq=0xFFFF, timestamp_us=0xFFFFFFFF, **hi)))
        valid += [vector(random_message(cls, rng)) for _ in range(6)]
    # frames every decoder must refuse, one per reason; "wire" is fed after the valid ones
    good = bytes.fromhex(valid[-1]["wire"])
    body = cobs.decode(good[1:-1])

    def reb(b: bytes) -> str:
        return (b"\x00" + cobs.encode(b + struct.pack("<I", _CRC32.checksum(b))) + b"\x00").hex()

    invalid = [
        {"reason": "crc", "wire": (good[:5] + bytes([good[5] ^ 0x01]) + good[6:]).hex()},
        {"reason": "cobs", "wire": "00" + "09" + "0102" + "00"},
        {"reason": "length", "wire": "00" + "0201" + "00"},
        {"reason": "length", "wire": "00" + "ff" * 60 + "00"},
        {"reason": "length", "wire": reb(body[:-4] + b"\x07")},
        {"reason": "version", "wire": reb(bytes([PROTOCOL_VERSION + 1]) + body[1:-4])},
        {"reason": "type", "wire": reb(body[:1] + b"\x7f" + body[2:-4])},
    ]
    return {"protocol_version": PROTOCOL_VERSION, "crc": "CRC-32/ISO-HDLC", "valid": valid, "invalid": invalid}


def main() -> None:
    PATH.write_text(json.dumps(generate(), indent=1) + "\n")
    print(f"wrote {PATH}")


if __name__ == "__main__":
    main()
