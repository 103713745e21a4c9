"""Fuzzing the decoder: random and mutated frames, counted by outcome (benchmarks/fuzz_protocol.py
runs 1e6, tests/test_protocol_fuzz.py 1e5).

What is claimed, and checked per trial:
- the decoder never raises, whatever bytes it is fed;
- a valid frame with 1, 2 or 3 flipped bits, truncated, with a byte inserted or deleted, is
  never accepted (the decoder returns no message for it);
- after any garbage the next valid frame is decoded (the sender's leading 0x00 ends the garbage).
``crc_bits=16`` replays the same mutations against a CRC-16/CCITT-FALSE framing (same header,
payload and COBS, 2-byte CRC) to measure what the choice of CRC-32 buys.
"""

from __future__ import annotations

import binascii
import random
import zlib
from collections import Counter
from itertools import combinations

from cobs import cobs

from .decoder import Decoder
from .frame import encode
from .messages import CRC_SIZE, FRAME_SIZES, HEADER, MAX_FRAME, MESSAGE_CLASSES
from .vectors import random_message

MUTATIONS = ("flip1", "flip2", "flip3", "truncate", "insert", "delete")


def mutate(wire: bytes, kind: str, rng: random.Random) -> bytes:
    """One mutation of a wire frame (0x00 COBS 0x00). Bit flips may hit any byte, the delimiters
    included; truncation, insertion and deletion act on the stuffed part between them."""
    if kind.startswith("flip"):
        b = bytearray(wire)
        for bit in rng.sample(range(8 * len(b)), int(kind[-1])):
            b[bit // 8] ^= 1 << (bit % 8)
        return bytes(b)
    inner = wire[1:-1]
    if kind == "truncate":
        return b"\x00" + inner[: rng.randrange(len(inner))] + b"\x00"
    if kind == "insert":  # a 0x00 next to a delimiter would leave the frame intact: not an insertion
        i = rng.randrange(len(inner) + 1)
        byte = rng.randrange(256) if 0 < i < len(inner) else rng.randrange(1, 256)
        return b"\x00" + inner[:i] + bytes([byte]) + inner[i:] + b"\x00"
    if kind == "delete":
        i = rng.randrange(len(inner))
        return b"\x00" + inner[:i] + inner[i + 1 :] + b"\x00"
    raise ValueError(f"unknown mutation {kind!r}; known: {', '.join(MUTATIONS)}")


def _wire16(body32: bytes) -> bytes:
    body = body32[:-CRC_SIZE]
    return b"\x00" + cobs.encode(body + binascii.crc_hqx(body, 0xFFFF).to_bytes(2, "little")) + b"\x00"


def _accepts16(data: bytes) -> int:
    """How many frames a CRC-16 framing would accept in ``data`` (the same checks as Decoder)."""
    n = 0
    for part in data.split(b"\x00"):
        if not part or len(part) > MAX_FRAME + 1:
            continue
        try:
            body = cobs.decode(part)
        except cobs.DecodeError:
            continue
        if len(body) < HEADER.size + 2 or binascii.crc_hqx(body[:-2], 0xFFFF) != int.from_bytes(body[-2:], "little"):
            continue
        if body[1] in FRAME_SIZES and len(body) == FRAME_SIZES[body[1]] - 2:
            n += 1
    return n


def run(n: int, seed: int = 1, crc_bits: int = 32) -> dict:
    """``n`` trials, cycling through the mutations and pure garbage; returns the counts."""
    rng = random.Random(seed)
    classes = list(MESSAGE_CLASSES.values())
    dec = Decoder()
    trials: Counter[str] = Counter()
    accepted: Counter[str] = Counter()
    resync_failed = 0
    crashes = 0
    kinds = MUTATIONS + ("garbage",)
    for i in range(n):
        kind = kinds[i % len(kinds)]
        msg = random_message(rng.choice(classes), rng)
        wire = encode(msg)
        if kind == "garbage":
            bad = bytes(rng.randrange(256) if rng.random() < 0.9 else 0 for _ in range(rng.randrange(1, 120)))
        elif crc_bits == 16:
            bad = mutate(_wire16(cobs.decode(wire[1:-1])), kind, rng)
        else:
            bad = mutate(wire, kind, rng)
        trials[kind] += 1
        try:
            if crc_bits == 16:
                got = _accepts16(bad)
            else:
                got = len(dec.feed(bad))
                after = dec.feed(wire)
                if after != [msg]:
                    resync_failed += 1
        except Exception:  # counting crashes is the point
            crashes += 1
            dec = Decoder()
            continue
        if kind != "garbage" and got:
            accepted[kind] += 1
        elif kind == "garbage" and got:
            accepted["garbage"] += 1  # random bytes that form a valid frame: expected ~n * 2^-32
    return {
        "trials": n,
        "crc_bits": crc_bits,
        "per_kind": {k: {"trials": trials[k], "accepted": accepted[k]} for k in kinds},
        "resync_failed": resync_failed,
        "crashes": crashes,
        "decoder": {"frames_ok": dec.frames_ok, "rejected": dict(dec.rejected), "bytes_discarded": dec.bytes_discarded},
    }


def undetected_bit_errors(frame_len: int, max_bits: int = 3, crc_bits: int = 32) -> int:
    """Exhaustively count error patterns of 1..max_bits (<= 3) flipped bits in an unstuffed frame of
    ``frame_len`` bytes (CRC included) that the CRC does not detect. A CRC is linear: a pattern
    goes undetected iff the XOR of its bits' syndromes is zero, so single syndromes, their pairwise
    XORs and a set lookup cover all C(8L, 3) patterns."""
    data_len = frame_len - crc_bits // 8
    crcf = (lambda b: zlib.crc32(b)) if crc_bits == 32 else (lambda b: binascii.crc_hqx(b, 0xFFFF))
    zero = bytes(data_len)
    base = crcf(zero)
    syndromes = []
    for bit in range(8 * data_len):
        e = bytearray(data_len)
        e[bit // 8] = 1 << (bit % 8)
        syndromes.append(crcf(bytes(e)) ^ base)
    syndromes += [1 << k for k in range(crc_bits)]  # a flipped bit in the CRC field itself
    index = {s: k for k, s in enumerate(syndromes)}
    undetected = sum(1 for s in syndromes if s == 0)
    if max_bits >= 2:
        for a, b in combinations(range(len(syndromes)), 2):
            x = syndromes[a] ^ syndromes[b]
            if x == 0:
                undetected += 1
            elif max_bits >= 3 and index.get(x, -1) > b:
                undetected += 1
    return undetected
