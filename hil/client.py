"""The host end of the link for scripts, tests and benchmarks: the bridge's own link
(``hil.host_link.HostLink``) with a timeout raised as ``LinkTimeout`` instead of returned as None,
so that a script's session reads as a list of steps, and the defaults a person at a bench uses.

Why not a link of its own: there was one (pyserial reads), and a fix made in one of the two did
not reach the other; the tests of the stand-ins now drive the same code the bridge runs.
"""

from __future__ import annotations

from collections.abc import Callable

from hil.host_link import HandshakeError, HostLink, LinkClosed, ProtocolVersionError
from hil.protocol import Info, Message, Mode, Telemetry

__all__ = ["BenchClient", "HandshakeError", "LinkClosed", "LinkTimeout", "ProtocolVersionError"]


class LinkTimeout(TimeoutError):
    """No message of the kind waited for came within the timeout."""


class BenchClient(HostLink):
    """A HostLink that drops what the device sent before it listened, and raises on timeouts.
    A port that hangs up raises ``LinkClosed``."""

    def __init__(self, port: str, baud: int = 1_000_000) -> None:
        super().__init__(port, baud)
        self.serial.reset_input_buffer()  # stale frames from before we connected

    def wait_for(self, pred: Callable[[Message], bool], timeout: float, other=None) -> tuple[float, Message]:
        """The first message satisfying ``pred`` within ``timeout``; those before it are dropped (or given to ``other``)."""
        got = self.first(pred, timeout, other)
        if got is None:
            raise LinkTimeout(f"no matching frame within {timeout:g} s (decoder: ok {self.decoder.frames_ok}, "
                              f"rejected {dict(self.decoder.rejected)})")
        return got

    def handshake(self, timeout: float = 1.0, retries: int = 3) -> Info:
        """HELLO -> INFO; ``ProtocolVersionError`` for a device of another version, ``HandshakeError`` for no answer."""
        return super().handshake(timeout, retries)

    def mode(self, mode: Mode, timeout: float = 0.5, retries: int = 3, other=None) -> Message:
        """A MODE command; the ACK or ERROR that answers it (retried if lost)."""
        reply = super().mode(mode, timeout, retries, other)
        if reply is None:
            raise LinkTimeout(f"no answer to MODE {Mode(mode).name} within {timeout:g} s")
        return reply

    def telemetry(self, timeout: float = 0.1) -> tuple[float, Telemetry]:
        return self.wait_for(lambda m: isinstance(m, Telemetry), timeout)  # type: ignore[return-value]
