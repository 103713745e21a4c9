"""hil/firmware/protocol.c compiled on the host (with AddressSanitizer and UBSan) agrees with hil.protocol (Python) on
every shared vector and on fuzzed streams, both ways: C encodes what Python decodes and vice versa, and both
decoders return the same frames and the same reject counts for the same mutated bytes."""

from __future__ import annotations

import json
import random
import shutil
import subprocess
from dataclasses import astuple
from itertools import pairwise
from pathlib import Path

import pytest

from hil.protocol import MESSAGE_CLASSES, PROTOCOL_VERSION, Decoder, MsgType, encode, fuzz
from hil.protocol.vectors import random_message

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE = ROOT / "hil" / "firmware"
VECTORS = json.loads((ROOT / "hil" / "protocol" / "vectors.json").read_text())


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.fail("no C compiler: install gcc (apt-get install gcc)")
    exe = tmp_path_factory.mktemp("c") / "protocol_harness"
    sources = [f"-I{FIRMWARE}", str(ROOT / "tests" / "c" / "protocol_harness.c"), str(FIRMWARE / "protocol.c"), "-o", str(exe)]
    warnings = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror"]
    # AddressSanitizer + UBSan: the fuzzed streams then also check the C decoder's memory safety
    # (any out-of-bounds access or undefined behaviour aborts the harness and fails the test)
    sanitizers = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
    sanitized = subprocess.run([cc, *warnings, "-O1", "-g", *sanitizers, *sources], capture_output=True, text=True)
    if sanitized.returncode != 0:
        pytest.fail(f"compiling the harness with sanitizers failed (install libasan/libubsan with gcc):\n{sanitized.stderr}")
    return Harness(exe)


class Harness:
    """The C module behind a pipe: one process, many commands (see tests/c/protocol_harness.c)."""

    def __init__(self, exe: Path) -> None:
        self.exe = exe

    def run(self, script: str) -> list[str]:
        out = subprocess.run([str(self.exe)], input=script, capture_output=True, text=True, check=True)
        return out.stdout.splitlines()


def ints(msg) -> list[int]:
    """version, type, seq, timestamp, payload fields: the harness's line format."""
    return [msg.version, int(msg.TYPE), msg.seq, msg.timestamp_us, *msg.payload_values()]


def from_ints(line: str):
    f = [int(x) for x in line.split()[1:]]
    cls = MESSAGE_CLASSES[f[1]]
    return cls(version=f[0], seq=f[2], timestamp_us=f[3], **dict(zip(cls.payload_names(), f[4:], strict=True)))


def test_c_encodes_every_vector(harness):
    msgs = [MESSAGE_CLASSES[MsgType[v["type"]]](**v["fields"]) for v in VECTORS["valid"]]
    lines = harness.run("".join("E " + " ".join(map(str, ints(m))) + "\n" for m in msgs))
    assert lines == [v["wire"] for v in VECTORS["valid"]]


def test_c_decodes_every_vector_and_rejects_for_the_same_reasons(harness):
    script = "".join(f"D {v['wire']}\n" for v in VECTORS["valid"]) + "S\n"
    script += "".join(f"D {v['wire']}\nS\n" for v in VECTORS["invalid"])
    lines = harness.run(script)
    frames = [from_ints(line) for line in lines if line.startswith("F")]
    assert frames == [MESSAGE_CLASSES[MsgType[v["type"]]](**v["fields"]) for v in VECTORS["valid"]]
    stats = [line.split() for line in lines if line.startswith("S")]
    reasons = ["length", "cobs", "crc", "version", "type"]
    for (prev, cur), v in zip(pairwise(stats), VECTORS["invalid"], strict=True):
        delta = {r: int(cur[2 + k]) - int(prev[2 + k]) for k, r in enumerate(reasons)}
        assert delta == {r: int(r == v["reason"]) for r in reasons}, v


def test_random_messages_both_ways(harness):
    rng = random.Random(11)
    msgs = [random_message(rng.choice(list(MESSAGE_CLASSES.values())), rng) for _ in range(3000)]
    lines = harness.run("".join("E " + " ".join(map(str, ints(m))) + "\n" for m in msgs))
    assert Decoder().feed(bytes.fromhex("".join(lines))) == msgs  # C -> Python
    py_wire = b"".join(encode(m) for m in msgs)
    out = harness.run(f"D {py_wire.hex()}\n")
    assert [from_ints(line) for line in out if line.startswith("F")] == msgs  # Python -> C


@pytest.mark.slow
def test_fuzzed_stream_same_frames_and_counts(harness):
    """1e5 mutated frames, garbage and valid frames in one stream: both decoders must return the
    same frames and count the same rejects by reason (and the same discarded bytes)."""
    rng = random.Random(12)
    classes = list(MESSAGE_CLASSES.values())
    kinds = fuzz.MUTATIONS + ("garbage", "valid")
    chunks = []
    for i in range(100_000):
        kind = kinds[i % len(kinds)]
        wire = encode(random_message(rng.choice(classes), rng, version=PROTOCOL_VERSION + (rng.random() >= 0.95)))
        if kind == "garbage":
            chunks.append(bytes(rng.randrange(256) if rng.random() < 0.95 else 0 for _ in range(rng.randrange(1, 100))))
        elif kind == "valid":
            chunks.append(wire)
        else:
            chunks.append(fuzz.mutate(wire, kind, rng))
    stream = b"".join(chunks)
    py = Decoder()
    py_frames = py.feed(stream)
    lines = harness.run(f"D {stream.hex()}\nS\n")
    c_frames = [from_ints(line) for line in lines if line.startswith("F")]
    assert [astuple(f) for f in c_frames] == [astuple(f) for f in py_frames]
    s = [int(x) for x in lines[-1].split()[1:]]
    assert s == [py.frames_ok, *(py.rejected[r] for r in ("length", "cobs", "crc", "version", "type")),
                 py.bytes_discarded, py.last_foreign_version or 0, py.last_foreign_type or 0, py.last_foreign_seq or 0]
    assert py.frames_ok >= 100_000 // len(kinds) * 0.9  # the valid ones, less those eaten by flipped delimiters
    assert py.rejected["version"] > 0 and py.rejected["crc"] > 0 and py.rejected["cobs"] > 0
