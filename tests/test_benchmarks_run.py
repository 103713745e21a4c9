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
    # native blocks beside the Python blocks, with the opt-in RK6 too, and the C floors
    for case in ("(a-nb)", "(c-nb)", "(a-nb6)", "(c-nb4)", "(f)", "(f-c)"):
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


def test_bench_accuracy_prints_the_trade_of_each_setting(fmu_dir):
    """Each integrator setting reaches the FMUs: RK4's error grows ~16x per doubling of the sub-step
    (4th order) on the free swing and on the chain, RK6 at 2 ms beats RK4 at 0.5 ms on both, and
    the chain with RK4 in its servo and washout is much further off than with their exact step; were
    a setting lost, its rows would repeat another's error."""
    proc = subprocess.run([sys.executable, "benchmarks/bench_accuracy.py", "--repeat", "1"], capture_output=True,
                          text=True, cwd=ROOT, env=dict(os.environ), timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = {}
    for line in proc.stdout.splitlines():
        if m := re.match(r"(RK[46] [\d.]+(?: / [\d.]+)? ms)", line):
            rows[m.group(1)] = [float(x) for x in re.findall(r"\d+\.\d+(?:e[-+]\d+)?", line[m.end():])]
    expected = ["RK4 0.25 ms", "RK4 0.5 ms", "RK4 1 ms", "RK4 2 ms", "RK6 1 ms", "RK6 2 ms", "RK4 0.5 / 0.5 ms"]
    assert list(rows) == expected, proc.stdout
    swing = {k: v[2] for k, v in rows.items()}  # q_u error of the free swing
    chain = {k: v[6] for k, v in rows.items()}  # the chain's largest |dq_u|
    rk4 = ["RK4 0.25 ms", "RK4 0.5 ms", "RK4 1 ms", "RK4 2 ms"]
    for errors in ([swing[k] for k in rk4], [chain[k] for k in rk4]):
        assert all(8 < b / a < 40 for a, b in zip(errors, errors[1:], strict=False)), proc.stdout
    assert chain["RK4 0.5 / 0.5 ms"] > 30 * chain["RK4 0.5 ms"], proc.stdout
    assert swing["RK6 2 ms"] < swing["RK4 0.5 ms"] / 3 and chain["RK6 2 ms"] < chain["RK4 0.5 ms"] / 30, proc.stdout
