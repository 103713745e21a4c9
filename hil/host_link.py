"""The host end of the serial link: pyserial to open the port, then raw reads. It is the bridge's
link; ``hil.client`` wraps it for scripts, tests and benchmarks, so what they exercise is the
bridge's own code.

Why not pyserial's read() in the loop: its timeout is a port setting (changing it per call is a
tcsetattr), and the loop needs a different timeout every tick (until the telemetry deadline,
until the link deadline). So the port is opened and configured by pyserial (the same code for
/dev/ttyACM0 and a pty), and the tick loop waits on its file descriptor with select().
"""

from __future__ import annotations

import os
import select
import time
from collections.abc import Callable

import serial

from hil.protocol import PROTOCOL_VERSION, Ack, Decoder, Error, Hello, Info, Message, Mode, ModeCommand, encode


class LinkClosed(ConnectionError):
    """The port is gone (closed, hung up, USB unplugged)."""


class HandshakeError(RuntimeError):
    """No INFO answered HELLO."""


class ProtocolVersionError(HandshakeError):
    """The device speaks another protocol version: flash the matching firmware, or use the matching host."""


class HostLink:
    def __init__(self, port: str, baud: int) -> None:
        try:
            self.serial = serial.Serial(port, baudrate=baud, timeout=0, write_timeout=0.05)
        except (serial.SerialException, OSError) as exc:
            raise LinkClosed(f"cannot open {port}: {exc}") from None
        self.fd = self.serial.fileno()
        self.decoder = Decoder()
        self.seq = 0
        self.t0 = time.perf_counter()
        self.last_byte = self.t0
        self.last_frame = self.t0  # the last valid frame: bytes that make none (noise) are no sign of a device
        self.bytes_since_frame = 0
        self.bytes_in = 0
        self.closed = False
        self.pending: list[tuple[float, Message]] = []  # read after a first()'s match, in the same read: not yet given out

    def flush_stale(self, quiet: float = 0.01) -> int:
        """Drop what the device sent before we were listening: the OS buffer and whatever arrives
        within ``quiet`` s (a device sends every 2 ms, so the line is never quiet; a partial frame
        left over is resynchronised by the decoder). Returns the number of bytes dropped."""
        self.serial.reset_input_buffer()
        dropped = 0
        end = time.perf_counter() + quiet
        while (left := end - time.perf_counter()) > 0:
            r, _, _ = select.select([self.fd], [], [], left)
            if r:
                dropped += len(self._read_raw())
        self.decoder = Decoder()  # counts start with the run
        self.pending.clear()  # nothing read before is given out after
        return dropped

    def _read_raw(self) -> bytes:
        try:
            data = os.read(self.fd, 4096)
        except BlockingIOError:
            return b""
        except OSError as exc:  # EIO: the other side of a pty closed; ENXIO/ENODEV: USB unplugged
            raise LinkClosed(f"the port was closed ({exc.strerror})") from None
        if not data:
            raise LinkClosed("the port was closed (end of file)")
        return data

    def send(self, msg: Message) -> float:
        msg.seq = self.seq
        msg.timestamp_us = int((time.perf_counter() - self.t0) * 1e6) & 0xFFFFFFFF
        self.seq = (self.seq + 1) & 0xFFFF
        try:
            os.write(self.fd, encode(msg))
        except OSError as exc:
            raise LinkClosed(f"cannot write to the port ({exc.strerror})") from None
        return time.perf_counter()

    def read(self, timeout: float) -> list[tuple[float, Message]]:
        """Messages that arrive within ``timeout`` [s]; returns after the first read that had bytes.
        Those a ``first`` read after its match come first, at once, with the time they were read."""
        if self.pending:
            msgs, self.pending = self.pending, []
            return msgs
        r, _, _ = select.select([self.fd], [], [], max(0.0, timeout))
        if not r:
            return []
        data = self._read_raw()
        if not data:
            # readable but nothing to read (EAGAIN: seen on the emulator's pty while its device was
            # stalled): not a byte, so not a sign of life; counting it kept a stalled link "alive"
            return []
        now = time.perf_counter()
        self.last_byte = now
        self.bytes_in += len(data)
        msgs = [(now, m) for m in self.decoder.feed(data)]
        if msgs:
            self.last_frame = now
            self.bytes_since_frame = 0
        else:
            self.bytes_since_frame += len(data)
        return msgs

    def first(self, pred: Callable[[Message], bool], timeout: float,
                 other: Callable[[float, Message], None] | None = None) -> tuple[float, Message] | None:
        """The first message matching ``pred`` within ``timeout`` (None if none); those before it go to
        ``other``, and those read with it but after it are kept for the next read.

        Why kept: one read can hold the ACK and the telemetries behind it (a host that woke late); given
        to ``other``, which drops telemetry, they were lost, and the run started later after ARM than it
        had to, while the device's watchdog runs from ARM (5 periods, 10 ms, on the firmware): a few ticks
        lost that way bring the first setpoint close to that watchdog."""
        end = time.perf_counter() + timeout
        while (left := end - time.perf_counter()) > 0:
            batch = self.read(left)
            for i, (t, m) in enumerate(batch):
                if pred(m):
                    self.pending = batch[i + 1:] + self.pending
                    return t, m
                if other is not None:
                    other(t, m)
        return None

    def handshake(self, timeout: float, retries: int = 4) -> Info:
        """HELLO -> INFO; a device speaking another protocol version is refused by name."""
        sent: set[int] = set()
        for _ in range(retries):
            hello = Hello()
            self.send(hello)
            sent.add(hello.seq)
            # an INFO answering one of these HELLOs (a late answer to a retried one is as good), never
            # the INFO a device sends unsolicited at boot (ref_type 0), which may come just after a HELLO
            got = self.first(lambda m: isinstance(m, Info) and m.ref_type == Hello.TYPE and m.ref_seq in sent,
                             timeout / retries)
            if got is not None:
                return got[1]  # type: ignore[return-value]
            if self.decoder.last_foreign_version is not None:
                raise ProtocolVersionError(
                    f"protocol version mismatch: the device speaks version {self.decoder.last_foreign_version}, this "
                    f"host version {PROTOCOL_VERSION}; flash the firmware that matches this host (hil/firmware) "
                    "or use the host version that matches the firmware")
        raise HandshakeError(
            f"no INFO answer to HELLO within {timeout:g} s ({self.bytes_in} bytes received, decoder rejected "
            f"{dict(self.decoder.rejected)}): is the device connected, powered and running the bench firmware, "
            "and is the baud rate right?")

    def mode(self, mode: Mode, timeout: float, retries: int = 3,
             other: Callable[[float, Message], None] | None = None) -> Message | None:
        """A MODE command; the ACK or ERROR answering it, or None if none came (retried)."""
        for _ in range(retries):
            cmd = ModeCommand(mode=mode)
            self.send(cmd)
            got = self.first(lambda m, s=cmd.seq: (isinstance(m, Ack) and m.acked_seq == s)
                                or (isinstance(m, Error) and m.ref_seq == s), timeout / retries, other)
            if got is not None:
                return got[1]
        return None

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            try:
                self.serial.close()
            except Exception:  # a port already gone
                pass
