"""The HIL benchmark scripts keep working (short runs; no timing is asserted)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.bench


def _run(*args: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_fuzz_script_prints_counts():
    out = _run("benchmarks/fuzz_protocol.py", "-n", "1400")
    assert "crashes 0, resync failures 0" in out
    assert len(re.findall(r"^  (flip1|flip2|flip3|truncate|insert|delete|garbage)\s+200\s+0$", out, re.M)) == 14  # both CRCs


def test_virtual_physics_benchmark_prints_before_and_after(fmu_dir):
    out = _run("benchmarks/bench_virtual_physics.py", "-n", "50", "--rounds", "1")
    for name in (f"{case}: {loop}" for case in ("goal held", "goal changing")
                 for loop in ("fmpy loop (before)", "engine, native core", "engine, Python loop")):
        assert re.search(rf"^{re.escape(name)}\s+[0-9.]+\s+[0-9.]+\s+[0-9.]+\s+[0-9.]+%$", out, re.M), out


@pytest.mark.realtime
def test_virtual_bench_benchmark_prints_timing(fmu_dir):
    out = _run("benchmarks/bench_virtual_bench.py", "-n", "0.5")
    assert out.count("device period error [us]") == 2 and out.count("round trip [us, device]") == 2


@pytest.mark.realtime
def test_emulator_benchmark_prints_both_devices(fmu_dir, emulated_firmware):
    """bench_emulator.py: the unthrottled speed, then the same echo loop against the virtual bench
    and the emulated firmware (0.5 s each)."""
    out = _run("benchmarks/bench_emulator.py", "-n", "0.5")
    assert re.search(r"^emulator unthrottled, no host: 5\.0 s emulated in [0-9.]+ s wall", out, re.M), out
    for name in ("virtual bench", "emulated firmware"):
        n = int(re.search(rf"^{name}: (\d+) telemetry frames", out, re.M).group(1))
        assert 100 < n <= 260, (name, out)  # 2 ms ticks for 0.5 s
    assert out.count("round trip (device) [us] p50") == 2 and "emulator lag: mean" in out, out


def test_avr_cycle_benchmark_runs():
    import shutil

    if shutil.which("avr-gcc") is None or shutil.which("simavr") is None:
        pytest.skip("needs avr-gcc, avr-libc and simavr: apt-get install gcc-avr avr-libc simavr")
    out = _run("benchmarks/bench_protocol_avr.py")
    assert re.search(r"TELEMETRY\s+38\s+\d+ cy", out) and re.search(r"SETPOINT\s+21\s+\d+ cy", out), out


@pytest.mark.realtime
def test_layers_benchmark_prints_every_layer_and_the_round_trip(fmu_dir, emulated_firmware):
    out = _run("benchmarks/bench_layers.py", "--emulated-runs", "1", "--stop-time", "1")
    header = next(line for line in out.splitlines() if "bench_servo" in line)
    assert header.split() == ["bench_servo", "hil_virtual", "hil_emulated", "#1"], out
    assert re.search(r"^run\s+completed\s+completed\s+completed$", out, re.M), out
    assert re.search(r"^  hil_emulated #1\s+round trip [0-9.]+ = wire 0\.590 \+ host [0-9.]+ \+ device and pty -?[0-9.]+$",
                     out, re.M), out
    assert re.search(r"^not applied by the next tick\s+—\s+\d+ \([0-9.]+%\)\s+\d+ \([0-9.]+%\)$", out, re.M), out
