"""The incremental frame decoder: bytes in, messages out, no I/O of its own (so it can be fuzzed).

Why it counts rejects by reason: on a real link a frame lost to noise is routine, and the bridge
must report how many and why (timing.json) instead of failing; the reasons also tell a wiring
fault (cobs, crc) from a firmware mismatch (version, type, length).
"""

from __future__ import annotations

from collections import Counter

from cobs import cobs

from .frame import crc32
from .messages import CRC_SIZE, FRAME_SIZES, HEADER, MAX_ENCODED, MESSAGE_CLASSES, PROTOCOL_VERSION, Message

REJECT_REASONS = ("length", "cobs", "crc", "version", "type")
"""In the order they are checked: length (too long to be any frame, too short for header + CRC,
or not the size of its type), cobs (invalid stuffing), crc, version (CRC good, another protocol
version), type (CRC good, unknown message type)."""


class Decoder:
    """``feed(data) -> [Message, ...]``. Frames end at 0x00; after garbage the next 0x00 ends the bad
    frame and decoding resumes there. Empty frames (idle 0x00 bytes) are ignored, not counted."""

    def __init__(self, version: int = PROTOCOL_VERSION) -> None:
        self.version = version
        self._buf = bytearray()
        self._overflow = False
        self.frames_ok = 0
        self.rejected: Counter[str] = Counter({r: 0 for r in REJECT_REASONS})
        self.bytes_discarded = 0
        self.last_foreign_version: int | None = None  # of a CRC-valid frame: what the peer speaks
        # that frame's bytes 1 and 2-3 read as this version's header: ERROR VERSION_MISMATCH's ref_type, ref_seq
        self.last_foreign_type: int | None = None
        self.last_foreign_seq: int | None = None

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def feed(self, data: bytes) -> list[Message]:
        out: list[Message] = []
        start = 0
        while True:
            end = data.find(0, start)
            if end < 0:
                self._accumulate(data[start:])
                return out
            self._accumulate(data[start:end])
            if self._buf or self._overflow:
                msg = self._finish()
                if msg is not None:
                    out.append(msg)
            start = end + 1

    def _accumulate(self, chunk: bytes) -> None:
        if self._overflow:
            self.bytes_discarded += len(chunk)
            return
        self._buf += chunk
        if len(self._buf) > MAX_ENCODED:
            self.bytes_discarded += len(self._buf)
            self._buf.clear()
            self._overflow = True

    def _reject(self, reason: str, size: int) -> None:
        self.rejected[reason] += 1
        self.bytes_discarded += size

    def _finish(self) -> Message | None:
        encoded = bytes(self._buf)
        self._buf.clear()
        if self._overflow:
            self._overflow = False
            self.rejected["length"] += 1
            return None
        try:
            body = cobs.decode(encoded)
        except cobs.DecodeError:
            self._reject("cobs", len(encoded))
            return None
        if len(body) < HEADER.size + CRC_SIZE:
            self._reject("length", len(encoded))
            return None
        if crc32(body[:-CRC_SIZE]) != int.from_bytes(body[-CRC_SIZE:], "little"):
            self._reject("crc", len(encoded))
            return None
        version, mtype, seq, timestamp = HEADER.unpack_from(body)
        if version != self.version:
            self.last_foreign_version, self.last_foreign_type, self.last_foreign_seq = version, mtype, seq
            self._reject("version", len(encoded))
            return None
        cls = MESSAGE_CLASSES.get(mtype)
        if cls is None:
            self._reject("type", len(encoded))
            return None
        if len(body) != FRAME_SIZES[mtype]:
            self._reject("length", len(encoded))
            return None
        values = cls.LAYOUT.unpack_from(body, HEADER.size)
        self.frames_ok += 1
        return cls(seq=seq, timestamp_us=timestamp, version=version, **dict(zip(cls.payload_names(), values, strict=True)))
