"""The bridge's host link over a real pty: what one read holds is given out whole and in order."""

from __future__ import annotations

import os
import tty

import pytest

from hil.host_link import HostLink
from hil.protocol import Ack, Decoder, Hello, Info, Mode, ModeCommand, MsgType, Status, Telemetry, encode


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


def test_handshake_takes_the_info_answering_its_hello_not_the_boot_info(pty_link):
    """The device booted just as the host said HELLO: its unsolicited boot INFO (ref_type 0) comes
    first, in the same read as the answer (ref_type HELLO, ref_seq the HELLO's seq), and an INFO
    answering some other HELLO before them. The handshake returns the answer."""
    link, device = pty_link
    link.seq = 41
    boot = Info(boot_id=0xB007, ref_type=0, ref_seq=0)
    other = Info(boot_id=0x0DD, ref_type=Hello.TYPE, ref_seq=7)
    answer = Info(boot_id=0xA115, ref_type=Hello.TYPE, ref_seq=41)
    os.write(device, b"".join(encode(m) for m in (boot, other, answer)))
    info = link.handshake(0.5, retries=1)
    assert info.boot_id == 0xA115
    (hello,) = Decoder().feed(os.read(device, 4096))
    assert isinstance(hello, Hello) and hello.seq == 41
