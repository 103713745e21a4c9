"""The bridge's host link over a real pty: what one read holds is given out whole and in order."""

from __future__ import annotations

import os
import tty

import pytest

from hil.host_link import HostLink
from hil.protocol import Ack, Decoder, Mode, ModeCommand, MsgType, Status, Telemetry, encode


@pytest.fixture
def pty_link():
    """A HostLink on a pty's device end, and the fd of its other end (the device's side)."""
    device, host = os.openpty()
    tty.setraw(host)
    link = HostLink(os.ttyname(host), 1_000_000)
    yield link, device
    link.close()
    os.close(device)
    os.close(host)


def test_telemetry_read_with_the_ack_is_not_lost(pty_link):
    """The device answered ARM and went on ticking before the host read: the ACK and three armed
    telemetries come in one read. The host's wait for the first armed telemetry gets tick 238, the
    first one, not the next to arrive; the ones after it follow in order, with nothing dropped."""
    link, device = pty_link
    armed = [Telemetry(tick=k, status=int(Status.ARMED)) for k in (238, 239, 240)]
    os.write(device, encode(Ack(acked_type=MsgType.MODE, acked_seq=0)) + b"".join(encode(m) for m in armed))
    dropped = []
    reply = link.mode(Mode.ARM, 0.5, other=lambda t, m: dropped.append(m))
    assert isinstance(reply, Ack) and reply.acked_seq == 0
    sent = Decoder().feed(os.read(device, 4096))
    assert [type(m) for m in sent] == [ModeCommand] and sent[0].mode == Mode.ARM
    got = link.first(lambda m: isinstance(m, Telemetry) and bool(m.status & Status.ARMED), 0.1, lambda t, m: dropped.append(m))
    assert got is not None and got[1].tick == 238
    assert [m.tick for _, m in link.read(0.0)] == [239, 240]
    assert dropped == [] and link.read(0.01) == []
