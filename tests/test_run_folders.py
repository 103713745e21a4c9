"""Run folders never mix runs, never lose results, and always say what happened.

Why real processes and real file systems: the failures this guards against (a SIGKILL mid-run,
a SIGTERM from a scheduler, a full disk) only show their damage on a real disk with a real
process dying, so that is what these tests do.  The small file systems are tmpfs mounts (root
only; skipped with the reason otherwise).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pysim
from pysim.cosim import toml_writer

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(HERE)])}


class Slow:
    """Sleeps a little each tick, so a child run lasts long enough to be killed mid-way."""

    inputs = ()
    outputs = ("y",)
    units: dict[str, str] = {}

    def __init__(self, sleep: float = 0.0005) -> None:
        self.sleep = sleep

    def reset(self, t0: float, u: np.ndarray) -> None:
        pass

    def step(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        time.sleep(self.sleep)
        y[0] = t


def slow_fig5(tmp_path: Path, stop: float = 60.0) -> Path:
    """Fig. 5 with a slow block beside it: analysis and events exist, and it runs for a while."""
    data = tomllib.loads((ROOT / "scenarios" / "fig5_injection.toml").read_text())
    data["simulation"]["stop_time"] = stop
    data["order"] = ["controller", "slow"]
    data["components"]["slow"] = {"block": "test_run_folders:Slow"}
    path = tmp_path / "slow.toml"
    path.write_text(toml_writer.dumps(data))
    return path


def start_run(scenario: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pysim", "run", str(scenario), "--out", str(out), "--no-plots",
                             *extra], cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_rows(out: Path, rows: int = 600, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        trace = out / "trace.csv"
        if trace.exists() and trace.read_text().count("\n") > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"{out}/trace.csv never reached {rows} rows")


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pysim", *args], cwd=ROOT, env=ENV, capture_output=True, text=True,
                          timeout=120)


def test_run_json_says_running_from_the_start(fmu_dir, tmp_path):
    seen = []

    def progress(k: int, n: int) -> None:
        seen.append(json.loads((tmp_path / "run" / "run.json").read_text()))

    pysim.simulate(pysim.load(ROOT / "scenarios" / "fig5_injection.toml", stop_time=2.0), tmp_path / "run",
                   progress=progress, progress_every=400)
    assert seen[0]["status"] == "running" and seen[0]["pid"] == os.getpid() and seen[0]["host"]
    assert "started" in seen[0]
    final = json.loads((tmp_path / "run" / "run.json").read_text())
    assert final["status"] == "completed" and final["started"] == seen[0]["started"]
    assert {"trace.csv", "summary.json", "events.json", "system.toml", "run.json"} <= set(final["files"])


@pytest.mark.slow
def test_sigkill_leaves_a_run_recognised_as_crashed(fmu_dir, tmp_path):
    out = tmp_path / "run"
    proc = start_run(slow_fig5(tmp_path), out)
    wait_for_rows(out)
    proc.kill()
    proc.wait(timeout=30)
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "running" and info["pid"] == proc.pid  # what the dead process left
    assert pysim.folder_status(out)["status"] == "crashed"
    status = cli("status", str(out))
    assert status.returncode == 1 and '"status": "crashed"' in status.stdout and str(proc.pid) in status.stdout
    trace = pd.read_csv(out / "trace.csv")  # whole rows only
    assert len(trace) >= 500 and np.isfinite(trace.to_numpy()).all()
    refused = cli("run", str(ROOT / "scenarios" / "fig5_injection.toml"), "--out", str(out), "--stop-time", "1")
    assert refused.returncode == 1 and "status crashed" in refused.stderr and "--overwrite" in refused.stderr
    assert "Traceback" not in refused.stderr
    again = cli("run", str(ROOT / "scenarios" / "fig5_injection.toml"), "--out", str(out), "--stop-time", "1",
                "--overwrite", "--no-plots")
    assert again.returncode == 0, again.stderr
    assert len(pd.read_csv(out / "trace.csv")) == 501  # the old rows are gone, not mixed in


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_are_handled_like_ctrl_c(fmu_dir, tmp_path, sig, code):
    out = tmp_path / "run"
    proc = start_run(slow_fig5(tmp_path), out)
    wait_for_rows(out)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert f"interrupted by {sig.name}" in stderr and "Traceback" not in stderr
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "interrupted" and sig.name in info["error"]
    trace = pd.read_csv(out / "trace.csv")
    assert len(trace) == info["rows_recorded"] > 500
    summary = json.loads((out / "summary.json").read_text())  # the partial run is summarized too
    assert summary["status"] == "interrupted" and summary["E_pi"] > 0
    assert json.loads((out / "events.json").read_text()) == []


@pytest.mark.slow
def test_a_folder_of_a_live_run_is_refused_even_with_overwrite(fmu_dir, tmp_path):
    out = tmp_path / "run"
    proc = start_run(slow_fig5(tmp_path), out)
    try:
        wait_for_rows(out, rows=10)
        other = cli("run", str(ROOT / "scenarios" / "fig5_injection.toml"), "--out", str(out), "--overwrite")
        assert other.returncode == 1
        assert "is in use by a live run" in other.stderr and f"pid {proc.pid}" in other.stderr
        assert pysim.folder_status(out)["status"] == "running"
    finally:
        proc.kill()
        proc.wait(timeout=30)


def test_out_naming_a_file_is_one_paragraph(fmu_dir, tmp_path):
    target = tmp_path / "results.txt"
    target.write_text("keep me")
    res = cli("run", str(ROOT / "scenarios" / "fig5_injection.toml"), "--out", str(target), "--stop-time", "1")
    assert res.returncode == 1
    assert "is a file, not a folder" in res.stderr and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert target.read_text() == "keep me"


def _mount_tmpfs(path: Path, options: str) -> None:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("needs root to mount a small tmpfs (CI and these machines run as root)")
    path.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_full_disk_gives_one_paragraph_and_no_torn_line(fmu_dir, tmp_path):
    disk = tmp_path / "small"
    _mount_tmpfs(disk, "size=256k")
    try:
        res = cli("run", str(ROOT / "scenarios" / "fig5_injection.toml"), "--out", str(disk / "run"), "--no-plots")
        assert res.returncode == 1
        assert "disk full" in res.stderr and "Traceback" not in res.stderr
        text = (disk / "run" / "trace.csv").read_text()
        assert text.endswith("\n")
        lines = text.splitlines()
        assert len(lines) > 100 and {line.count(",") for line in lines} == {lines[0].count(",")}
        trace = pd.read_csv(disk / "run" / "trace.csv")
        assert np.isfinite(trace.to_numpy()).all() and list(trace["time"]) == sorted(trace["time"])
        info = pysim.folder_status(disk / "run")
        assert info["status"] == "failed" and info["error"].startswith("disk full")  # never "crashed"
        assert info["rows_recorded"] == len(trace) and info["t_last_recorded"] == trace["time"].iloc[-1]
        assert f"holds {len(trace)} rows, up to t={trace['time'].iloc[-1]:.6g} s" in res.stderr
    finally:
        _umount(disk)


def test_unwritable_folder_is_one_paragraph(fmu_dir, tmp_path):
    ro = tmp_path / "ro"
    _mount_tmpfs(ro, "size=64k,ro")
    try:
        res = cli("run", str(ROOT / "scenarios" / "fig5_injection.toml"), "--out", str(ro / "run"), "--stop-time", "1")
        assert res.returncode == 1
        assert "cannot write there" in res.stderr and "Traceback" not in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
    finally:
        _umount(ro)
