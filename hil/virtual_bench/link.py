"""The device's side of the serial link: a pseudo-terminal, with the faults a real link has.

Why a pty and not a socket: the bridge opens it with pyserial exactly as it opens /dev/ttyACM0,
so the host code under test is the code that runs against hardware.
"""

from __future__ import annotations

import errno
import logging
import os
import random
import select
import time
import tty
from pathlib import Path

from .config import Faults

log = logging.getLogger("virtual_bench")


class PtyLink:
    """Owns the pty pair. Keeps the slave side open itself, so the master never sees EIO between
    host connections; writes are non-blocking and a full buffer (no host reading) drops frames."""

    def __init__(self, faults: Faults, rng: random.Random, link: Path | None = None, baud: int = 0) -> None:
        self.master, self._slave = os.openpty()
        self._closed = False
        tty.setraw(self._slave)
        tty.setraw(self.master)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self.link = link
        if link is not None:
            link.unlink(missing_ok=True)
            link.symlink_to(self.path)
        self.faults = faults
        self.rng = rng
        self.baud = baud  # > 0: emulate the UART's wire time (10 bits per byte) on top of the pty
        self._line_free = 0.0  # when the emulated line has sent its last queued byte
        self.queue: list[tuple[float, bytes]] = []  # (release time, frame) under latency faults
        self.sending = True  # False after a stall fault
        self.counts = {"sent": 0, "dropped": 0, "corrupted": 0, "overflow": 0}

    def send(self, frame: bytes, now: float) -> None:
        if not self.sending:
            return
        f = self.faults
        if f.drop and self.rng.random() < f.drop:
            self.counts["dropped"] += 1
            return
        if f.corrupt and self.rng.random() < f.corrupt:
            b = bytearray(frame)
            i = self.rng.randrange(1, len(b) - 1)  # inside the frame: the delimiters stay
            b[i] = (b[i] + self.rng.randrange(1, 256)) % 256
            frame = bytes(b)
            self.counts["corrupted"] += 1
        if f.latency or f.jitter or self.baud:
            release = now + f.latency + (self.rng.uniform(0.0, f.jitter) if f.jitter else 0.0)
            if self.queue:
                release = max(release, self.queue[-1][0])  # a serial line does not reorder
            if self.baud:  # the frame is there when its last byte is: after the bytes queued before it
                release = max(release, self._line_free) + self.wire_time(len(frame))
                self._line_free = release
            self.queue.append((release, frame))
            return
        self._write(frame)

    def wire_time(self, nbytes: int) -> float:
        """Seconds that ``nbytes`` take on the emulated UART (8N1: 10 bits per byte); 0 without ``baud``."""
        return nbytes * 10.0 / self.baud if self.baud else 0.0

    def flush_due(self, now: float) -> float | None:
        """Writes the delayed frames that are due; returns the next release time, if any."""
        while self.queue and self.queue[0][0] <= now:
            self._write(self.queue.pop(0)[1])
        return self.queue[0][0] if self.queue else None

    def _write(self, frame: bytes) -> None:
        try:
            os.write(self.master, frame)
            self.counts["sent"] += 1
        except BlockingIOError:
            self.counts["overflow"] += 1
        except OSError as e:
            if e.errno not in (errno.EIO, errno.EAGAIN):
                raise
            self.counts["overflow"] += 1

    def receive(self, timeout: float) -> tuple[bytes, float]:
        """Bytes from the host within ``timeout`` [s] (b"" if none), and their arrival time."""
        r, _, _ = select.select([self.master], [], [], max(0.0, timeout))
        if not r:
            return b"", time.monotonic()
        try:
            data = os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            data = b""
        return data, time.monotonic()

    def close(self) -> None:
        """Closes the pair once (a disconnect fault closes it before the bench's exit does: a
        second os.close could close an fd number reused since)."""
        if self._closed:
            return
        self._closed = True
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.link is not None and self.link.is_symlink():
            self.link.unlink(missing_ok=True)
