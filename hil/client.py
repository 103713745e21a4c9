"""The host end of the link, minimal: pyserial + the protocol codec. Used by the virtual bench's
tests and benchmark as the stand-in for the bridge component (which will own the real host loop
with its deadlines and trace); kept free of engine imports so both can use it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import serial

from hil.protocol import PROTOCOL_VERSION, Ack, Decoder, Error, Hello, Info, Message, Mode, ModeCommand, Status, Telemetry, encode


class ProtocolVersionError(RuntimeError):
    """The device speaks another protocol version: upgrade the firmware or the host (see docs/hil-protocol.md)."""


class LinkTimeout(TimeoutError):
    pass


class BenchClient:
    def __init__(self, port: str, baud: int = 1_000_000) -> None:
        self.serial = serial.Serial(port, baudrate=baud, timeout=0)
        self.serial.reset_input_buffer()  # stale frames from before we connected
        self.decoder = Decoder()
        self.seq = 0
        self.t0 = time.monotonic()
        self.pending: list[tuple[float, Message]] = []  # (arrival, message) read but not yet taken

    def send(self, msg: Message) -> float:
        msg.seq = self.seq
        msg.timestamp_us = int((time.monotonic() - self.t0) * 1e6) & 0xFFFFFFFF
        self.seq = (self.seq + 1) & 0xFFFF
        self.serial.write(encode(msg))
        return time.monotonic()

    def poll(self, timeout: float) -> list[tuple[float, Message]]:
        """Messages that arrive within ``timeout`` [s] (returns as soon as at least one did)."""
        if self.pending:
            out, self.pending = self.pending, []
            return out
        self.serial.timeout = timeout
        first = self.serial.read(1)  # blocks up to timeout; raises SerialException on a hung-up port
        if not first:
            return []
        data = first + self.serial.read(self.serial.in_waiting) if self.serial.in_waiting else first
        now = time.monotonic()
        return [(now, m) for m in self.decoder.feed(data)]

    def wait_for(self, pred: Callable[[Message], bool], timeout: float) -> tuple[float, Message]:
        """The first message satisfying ``pred`` within ``timeout``; others that came before are dropped."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            got = self.poll(min(left, 0.05))
            for i, (t, m) in enumerate(got):
                if pred(m):
                    self.pending = got[i + 1 :] + self.pending
                    return t, m
        raise LinkTimeout(f"no matching frame within {timeout:g} s (decoder: ok {self.decoder.frames_ok}, rejected {dict(self.decoder.rejected)})")

    def handshake(self, timeout: float = 1.0, retries: int = 3) -> Info:
        """HELLO -> INFO, retried; a device of another protocol version is a clear error."""
        for _ in range(retries):
            self.send(Hello())
            try:
                return self.wait_for(lambda m: isinstance(m, Info), timeout / retries)[1]
            except LinkTimeout:
                if self.decoder.last_foreign_version is not None:
                    raise ProtocolVersionError(
                        f"the device speaks protocol version {self.decoder.last_foreign_version}, this host {PROTOCOL_VERSION}: "
                        "flash the firmware that matches this host (or use the matching host version)"
                    ) from None
        raise LinkTimeout(f"no INFO answer to HELLO within {timeout:g} s: is the device connected and running? (decoder: {dict(self.decoder.rejected)})")

    def mode(self, mode: Mode, timeout: float = 0.5, retries: int = 3) -> Message:
        """A MODE command; returns the ACK or ERROR that answers it (retried if lost)."""
        for _ in range(retries):
            cmd = ModeCommand(mode=mode)
            self.send(cmd)
            try:
                return self.wait_for(lambda m: isinstance(m, (Ack, Error)) and (getattr(m, "acked_seq", None) == cmd.seq or getattr(m, "ref_seq", None) == cmd.seq), timeout / retries)[1]
            except LinkTimeout:
                continue
        raise LinkTimeout(f"no answer to MODE {Mode(mode).name}")

    def telemetry(self, timeout: float = 0.1) -> tuple[float, Telemetry]:
        return self.wait_for(lambda m: isinstance(m, Telemetry), timeout)

    def close(self) -> None:
        try:
            self.serial.close()
        except Exception:  # noqa: BLE001 - a port already gone
            pass


def armed(t: Telemetry) -> bool:
    return bool(t.status & Status.ARMED)
