"""The benchmark scripts keep working (they are not tests of speed: no timing is asserted)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_bench_loops_prints_every_case(fmu_dir):
    proc = subprocess.run([sys.executable, "benchmarks/bench_loops.py", "--repeat", "1"], capture_output=True,
                          text=True, cwd=ROOT, env=dict(os.environ), timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if re.match(r"\((a|a0|b|c)\)", line)]
    assert len(rows) == 4, proc.stdout
    for row in rows:
        us_per_step, rtf = map(float, re.findall(r"\s(\d+\.\d+)", row)[:2])
        assert us_per_step > 0 and rtf > 0
