"""benchmarks/bench_ecos.py keeps working, and Ecos agrees with this master on the same FMUs.

Not a test of speed (no timing is asserted): it checks that each case ran and printed a
positive figure, and that the two engines, stepping the same FMUs, end in the same plant state.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.bench

ROOT = Path(__file__).resolve().parent.parent


def test_bench_ecos_prints_every_case_and_both_engines_agree(fmu_dir):
    proc = subprocess.run([sys.executable, "benchmarks/bench_ecos.py", "--repeat", "1"], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = {m.group(1): float(m.group(2)) for m in re.finditer(r"^\((e0|a0|e3|c3)\).{30,}?\s(\d+\.\d+)\s", proc.stdout, re.M)}
    assert set(rows) == {"e0", "a0", "e3", "c3"}, proc.stdout
    assert all(v > 0 for v in rows.values())
    ends = {m.group(1): dict(re.findall(r"(\S+) = (\S+?)(?:,|$)", m.group(2)))
            for m in re.finditer(r"^end state \((\w+)\)[^:]*: (.*)$", proc.stdout, re.M)}
    for ecos, ours in (("e0", "a0"), ("e3", "c3")):
        for name in ("plant.q_u", "plant.q_a") + (("washout.dq_u",) if ecos == "e3" else ()):
            assert abs(float(ends[ecos][name]) - float(ends[ours][name])) < 1e-12, (name, ends)
