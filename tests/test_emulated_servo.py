"""The emulator's Dynamixel RX-24F (hil/emulator/servo.c) compiled on the host and driven byte by
byte: its status packets against Protocol 1.0 as the e-manual defines it (checksum recomputed
here, error bits, status return level, broadcast silence, the angle limits, read-only registers).
The emulator is only as faithful as this servo, and it was written apart from the firmware's
dynamixel.c so that the two cannot share a misreading."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SERVO_C = ROOT / "hil" / "emulator" / "servo.c"


class Servo(ctypes.Structure):
    """Opaque storage for emu_servo_t (sized generously; accessed only through the C functions)."""

    _fields_ = [("raw", ctypes.c_uint8 * 1024)]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.fail("no C compiler: install gcc (apt-get install gcc)")
    so = tmp_path_factory.mktemp("servo") / "servo.so"
    shim = so.with_suffix(".c")
    shim.write_text('#include "servo.h"\n#include <stddef.h>\nsize_t servo_size(void) { return sizeof(emu_servo_t); }\n'
                    "uint8_t servo_reply(const emu_servo_t *s, uint8_t *out) { "
                    "for (int i = 0; i < s->reply_len; ++i) out[i] = s->reply[i]; return s->reply_len; }\n"
                    "void servo_fault(emu_servo_t *s, uint8_t bits, uint8_t silent) { "
                    "s->injected_error = bits; s->silent = silent; }\n"
                    "uint8_t servo_reg(const emu_servo_t *s, uint8_t a) { return s->table[a]; }\n")
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-shared", "-fPIC", f"-I{SERVO_C.parent}",
                    str(shim), str(SERVO_C), "-o", str(so)], check=True)
    lib = ctypes.CDLL(str(so))
    assert lib.servo_size() <= ctypes.sizeof(Servo)
    lib.emu_servo_rx.restype = ctypes.c_int
    lib.emu_servo_u16.restype = ctypes.c_uint16
    lib.servo_reply.restype = ctypes.c_uint8
    lib.servo_reg.restype = ctypes.c_uint8
    return lib


def packet(ident: int, inst: int, params: bytes) -> bytes:
    body = bytes([ident, len(params) + 2, inst]) + params
    return b"\xff\xff" + body + bytes([~sum(body) & 0xFF])


class Bus:
    def __init__(self, lib) -> None:
        self.lib = lib
        self.s = Servo()
        lib.emu_servo_init(ctypes.byref(self.s), 1, 204, 820)

    def send(self, data: bytes) -> bytes | None:
        """The status the servo answers (None: no answer)."""
        result = 0
        for b in data:
            result = self.lib.emu_servo_rx(ctypes.byref(self.s), b)
        if result != 1:
            return None
        out = (ctypes.c_uint8 * 64)()
        n = self.lib.servo_reply(ctypes.byref(self.s), out)
        return bytes(out[:n])

    def reg(self, a: int) -> int:
        return self.lib.servo_reg(ctypes.byref(self.s), a)

    def u16(self, a: int) -> int:
        return self.lib.emu_servo_u16(ctypes.byref(self.s), a)


def status(error: int, params: bytes = b"") -> bytes:
    return packet(1, error, params)  # a status has the instruction's shape, ERR in its place


def test_ping_read_write_and_the_control_table(lib):
    bus = Bus(lib)
    assert bus.send(packet(1, 0x01, b"")) == status(0)
    assert bus.send(packet(1, 0x02, bytes([0, 3]))) == status(0, bytes([24, 0, 0x1B]))  # model 24, firmware
    assert bus.send(packet(1, 0x03, bytes([30, 0x58, 0x02]))) == status(0)  # Goal Position 600
    assert bus.u16(30) == 600
    assert bus.send(packet(1, 0x03, bytes([24, 1]))) == status(0) and bus.reg(24) == 1
    # the firmware's own packets, byte for byte as dynamixel.c builds them (tests/test_dynamixel_c.py)
    assert bus.send(bytes.fromhex("FFFF0105031E0002D6")) == status(0) and bus.u16(30) == 512


def test_errors(lib):
    bus = Bus(lib)
    bad = bytearray(packet(1, 0x03, bytes([30, 0x58, 0x02])))
    bad[-1] ^= 0xFF
    assert bus.send(bytes(bad)) == status(0x10) and bus.u16(30) == 512  # checksum error, not applied
    assert bus.send(packet(1, 0x03, bytes([30, 100, 0]))) == status(0x02) and bus.u16(30) == 512  # below CW limit 204
    assert bus.send(packet(1, 0x03, bytes([36, 0, 0]))) == status(0x08)  # Present Position is read-only
    assert bus.send(packet(1, 0x02, bytes([48, 5]))) == status(0x08)  # beyond the table
    assert bus.send(packet(1, 0x77, b"")) == status(0x40)  # unknown instruction


def test_addressing_status_return_level_and_injected_faults(lib):
    bus = Bus(lib)
    assert bus.send(packet(2, 0x01, b"")) is None  # another id
    assert bus.send(packet(0xFE, 0x03, bytes([25, 1]))) is None and bus.reg(25) == 1  # broadcast: applied, silent
    assert bus.send(b"\x00\x13" + packet(1, 0x01, b"")) == status(0)  # resyncs on FF FF after noise
    # Status Return Level 1 (READ and PING only) applies at once, to the WRITE that sets it too
    assert bus.send(packet(1, 0x03, bytes([16, 1]))) is None and bus.reg(16) == 1
    assert bus.send(packet(1, 0x03, bytes([30, 0, 2]))) is None and bus.u16(30) == 512
    assert bus.send(packet(1, 0x02, bytes([36, 2]))) is not None
    lib.servo_fault(ctypes.byref(bus.s), 0x20, 0)
    bus.send(packet(1, 0x03, bytes([16, 2])))
    assert bus.send(packet(1, 0x03, bytes([24, 1]))) == status(0x20)  # overload in every status ...
    assert bus.reg(24) == 0  # ... and the alarm shutdown (register 18) drops the torque
    lib.servo_fault(ctypes.byref(bus.s), 0, 1)
    assert bus.send(packet(1, 0x01, b"")) is None  # silent
