"""The benchmark scripts keep working (they are not tests of speed: no timing is asserted)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.bench


def test_bench_loops_prints_every_case(fmu_dir):
    proc = subprocess.run([sys.executable, "benchmarks/bench_loops.py", "--repeat", "1"], capture_output=True,
                          text=True, cwd=ROOT, env=dict(os.environ), timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if re.match(r"\((a|a0|b|c)\)", line)]
    assert len(rows) == 4, proc.stdout
    for row in rows:
        us_per_step, rtf = map(float, re.findall(r"\s(\d+\.\d+)", row)[:2])
        assert us_per_step > 0 and rtf > 0
    assert re.search(r"the floor: .* (\d+\.\d+)x that", proc.stdout), proc.stdout  # the CLI run beside its floor
    for case in ("(a-nb)", "(c-nb)", "(f)", "(f-c)"):  # native blocks beside the Python blocks, and the C floors
        assert re.search(re.escape(case) + r" .*\s\d+\.\d+\s+\d+\.\d+\s+\d+\.\d+", proc.stdout), proc.stdout


def test_bench_icpm_blocks_prints_both_sides(fmu_dir):
    """The blocks with numpy's algebra and with the tree's own, per block and per run; both compute the same
    control, so both runs end at the same ||e||. No other commit is read: it runs in a shallow clone."""
    proc = subprocess.run([sys.executable, "benchmarks/bench_icpm_blocks.py", "--repeat", "1"], capture_output=True,
                          text=True, cwd=ROOT, env=dict(os.environ, PYSIM_FMU_DIR=str(fmu_dir)), timeout=300)
    assert proc.returncode == 0, proc.stderr
    print(proc.stdout)
    rows = [line for line in proc.stdout.splitlines() if re.match(r"(cart-pendulum|tiptoebot)\s", line)]
    assert len(rows) == 6, proc.stdout
    for row in rows:
        before, after = map(float, re.findall(r"\s(\d+\.\d+)", row)[:2])
        assert before > 0 and after > 0
    for row in [r for r in rows if "whole run" in r]:
        e_before, e_after = map(float, re.search(r"last \|\|e\|\|: (\S+) vs (\S+)\)", row).groups())
        assert abs(e_before - e_after) < 1e-3 * e_before, "the rewrite computes the same control"


def test_bench_accuracy_prints_the_trade_of_each_sub_step(fmu_dir):
    """Each max_internal_step reaches the FMUs: the error grows with the sub-step (RK4 is 4th order, so
    doubling it multiplies the error by ~16) while the cost falls; were the setting lost, the rows would
    show one error."""
    proc = subprocess.run([sys.executable, "benchmarks/bench_accuracy.py", "--repeat", "1"], capture_output=True,
                          text=True, cwd=ROOT, env=dict(os.environ), timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [line.split() for line in proc.stdout.splitlines() if re.match(r"\s*\d[\d.]* ms", line)]
    assert [row[0] for row in rows] == ["0.25", "0.5", "1", "2"], proc.stdout
    numbers = [[float(x) for x in re.findall(r"\d+\.\d+(?:e[-+]\d+)?", " ".join(row[2:]))] for row in rows]
    swing_q_u = [n[2] for n in numbers]
    chain_q_u = [n[6] for n in numbers]
    for errors in (swing_q_u, chain_q_u):
        assert all(8 < b / a < 40 for a, b in zip(errors, errors[1:], strict=False)), proc.stdout
