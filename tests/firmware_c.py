"""The firmware's plain C modules compiled for the host as one shared library (tests/c/firmware_shim.c)
and opened with ctypes: shared by the Dynamixel and state-machine tests."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE = ROOT / "hil" / "firmware"
SOURCES = [ROOT / "tests" / "c" / "firmware_shim.c", *(FIRMWARE / n for n in ("device.c", "dynamixel.c", "protocol.c"))]


def compile_shim(out_dir: Path) -> ctypes.CDLL:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler: install gcc (apt-get install gcc)")
    lib = out_dir / "firmware_shim.so"
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2", "-shared", "-fPIC", f"-I{FIRMWARE}",
                    *map(str, SOURCES), "-o", str(lib)], check=True)
    so = ctypes.CDLL(str(lib))
    u8, u16, u32, i16, i32 = ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32, ctypes.c_int16, ctypes.c_int32
    sz, buf = ctypes.c_size_t, ctypes.c_char_p
    sigs = {
        "shim_new": ([u32, u32, u8, u16], ctypes.c_void_p),
        "shim_free": ([ctypes.c_void_p], None),
        "shim_feed": ([ctypes.c_void_p, buf, sz, u32, i32, ctypes.c_void_p, sz], sz),
        "shim_tick": ([ctypes.c_void_p, u32, i32, u8, u16, i16, i16, u8, ctypes.c_void_p, sz], sz),
        "shim_info": ([ctypes.c_void_p, u32, ctypes.c_void_p, sz], sz),
        "shim_take_dirty": ([ctypes.c_void_p], u8),
        "shim_goal": ([ctypes.c_void_p], u16),
        "shim_torque": ([ctypes.c_void_p], u8),
        "shim_rejected": ([ctypes.c_void_p], u32),
        "shim_dxl_parse": ([buf, sz, ctypes.c_void_p, sz], sz),
        "dxl_checksum": ([buf, sz], u8),
        "dxl_packet": ([ctypes.c_void_p, sz, u8, u8, buf, u8], sz),
        "dxl_write_u8": ([ctypes.c_void_p, sz, u8, u8, u8], sz),
        "dxl_write_u16": ([ctypes.c_void_p, sz, u8, u8, u16], sz),
        "dxl_read": ([ctypes.c_void_p, sz, u8, u8, u8], sz),
        "dxl_ping": ([ctypes.c_void_p, sz, u8], sz),
        "dxl_signed10": ([u16], i16),
    }
    for name, (args, res) in sigs.items():
        f = getattr(so, name)
        f.argtypes, f.restype = args, res
    return so


def call_bytes(fn, *args, cap: int = 512) -> bytes:
    """Call a C function that writes into (out, cap) as its last two arguments; returns what it wrote."""
    out = ctypes.create_string_buffer(cap)
    n = fn(*args, out, cap)
    return out.raw[:n]


def packet_bytes(fn, *args, cap: int = 64) -> bytes:
    """Call a dynamixel.c builder, which takes (out, cap) first; returns the packet."""
    out = ctypes.create_string_buffer(cap)
    n = fn(out, cap, *args)
    return out.raw[:n]
