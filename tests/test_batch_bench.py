"""bench_batch.py keeps working (no timing asserted: speed is the benchmark's business)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.bench


def test_bench_batch_prints_every_case(fmu_dir):
    proc = subprocess.run([sys.executable, "benchmarks/bench_batch.py", "--runs", "4", "--cli-runs", "1",
                           "--fmpy-runs", "2"], capture_output=True, text=True, cwd=ROOT, env=dict(os.environ),
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = {m.group(1): line for line in proc.stdout.splitlines() if (m := re.match(r"\((a|b|c|d)\)", line))}
    assert sorted(lines) == ["a", "b", "c", "d"], proc.stdout
    assert "tables equal: True" in lines["b"]
    assert "onsets bit-identical" in lines["c"] or "max |d onset|" in lines["c"]
    assert re.search(r"\d+\.\d+ runs/s", lines["d"])


def test_bench_batch_fig6_compares_native_and_python_blocks(fmu_dir):
    proc = subprocess.run([sys.executable, "benchmarks/bench_batch.py", "--fig6", "4"], capture_output=True, text=True,
                          cwd=ROOT, env=dict(os.environ), timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "results tables equal bit for bit: True" in proc.stdout, proc.stdout
    assert re.search(r"native blocks \(1 process, ms, median\): whole \d+\.\d, loop \d+\.\d", proc.stdout), proc.stdout
