"""After any failure, the message, run.json and the files agree (issue 22).

Why on real small file systems: a full disk is the failure where the three used to disagree
(a message naming t=2 s over a trace ending at t=1 s, a run.json listing a trace.parquet that
did not exist, a run left "crashed" because its run.json could not be written), and only a real
file system running out of space reproduces it.  Each test mounts a tmpfs (root only; skipped
with the reason otherwise) and unmounts it in its teardown.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

import pysim
from tests.small_disk import fill, small_disk

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pysim", *args], cwd=ROOT, env=ENV, capture_output=True, text=True,
                          timeout=300)


def files_agree(out: Path, info: dict) -> None:
    """Every file run.json lists exists, and every file there is listed (the lock aside)."""
    present = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert present == set(info["files"]), (present, info["files"])


def test_full_disk_csv_message_run_json_and_files_agree(fmu_dir, tmp_path):
    with small_disk(tmp_path / "disk", "200k") as disk:
        out = disk / "run"
        res = cli("run", str(FIG5), "--out", str(out), "--no-plots")
        assert res.returncode == 1 and "Traceback" not in res.stderr
        trace = pd.read_csv(out / "trace.csv")
        info = pysim.folder_status(out)
        assert info["status"] == "failed" and info["error"].startswith("disk full: trace.csv keeps its")
        assert info["trace_file"] == "trace.csv" and info["rows_recorded"] == len(trace) > 100
        assert info["t_last_recorded"] == trace["time"].iloc[-1] < info["t_stopped"]
        assert f"holds {len(trace)} rows, up to t={trace['time'].iloc[-1]:.6g} s" in res.stderr
        assert f"keeps its {len(trace)} complete rows" in res.stderr
        # what could still be written was: the summary and events of the partial run
        assert {"events.json", "summary.json"} <= set(info["files"])
        assert json.loads((out / "summary.json").read_text())["status"] == "failed"
        files_agree(out, info)


def test_full_disk_parquet_names_what_exists(fmu_dir, tmp_path):
    with small_disk(tmp_path / "disk", "200k") as disk:
        out = disk / "run"
        res = cli("run", str(FIG5), "--out", str(out), "--no-plots", "--trace", "parquet")
        assert res.returncode == 1 and "Traceback" not in res.stderr and "trace.csv" not in res.stderr
        info = pysim.folder_status(out)
        assert info["status"] == "failed" and info["error"].startswith("disk full")
        name = info["trace_file"]
        assert name in ("trace.parquet", "trace.parquet.parts") and (out / name).exists()
        assert len(pq.read_table(out / name)) == info["rows_recorded"]
        assert f"{out}/{name} holds {info['rows_recorded']} rows" in res.stderr
        files_agree(out, info)


def test_overwrite_on_a_full_disk_is_failed_not_crashed(fmu_dir, tmp_path):
    """The first run leaves a full disk; --overwrite over it fills it again: the reserve held for
    run.json lets the second run still say 'failed: disk full'."""
    with small_disk(tmp_path / "disk", "200k") as disk:
        out = disk / "run"
        assert cli("run", str(FIG5), "--out", str(out), "--no-plots").returncode == 1
        fill(disk, 20_000)
        res = cli("run", str(FIG5), "--out", str(out), "--no-plots", "--overwrite")
        assert res.returncode == 1 and "Traceback" not in res.stderr
        info = pysim.folder_status(out)
        assert info["status"] == "failed" and info["error"].startswith("disk full"), info
        assert info["rows_recorded"] == len(pd.read_csv(out / "trace.csv"))
        files_agree(out, info)
        assert not (out / ".pysim.reserve").exists()


def test_trace_none_interrupted_lists_the_files_that_exist(fmu_dir, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "pysim", "run", str(FIG5), "--out", str(out), "--no-plots",
                             "--trace", "none", "--stop-time", "3000"], cwd=ROOT, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while not (out / "system.toml").exists() and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    info = pysim.folder_status(out)
    assert info["status"] == "interrupted" and info["trace_file"] is None
    files_agree(out, info)
    listed = err.split("partial results in")[1].split("(")[1].split(")")[0].split(", ")
    assert sorted(listed) == sorted(info["files"]) and "trace.csv" not in listed


def _study(folder: Path, runs: int = 6) -> Path:
    path = folder / "study.toml"
    path.write_text(f"""system = "{FIG5}"
runs = {runs}
seed = 5
traces = "all"
metrics = ["E_final"]
[simulation]
stop_time = 0.5
[vary."initial.q_u"]
low = -0.05
high = 0.05
""")
    return path


@pytest.mark.slow  # a batch filling a tmpfs, then resumed: ~8 s
def test_batch_on_a_full_disk_stops_with_the_runs_recorded_and_resumes(fmu_dir, tmp_path):
    study = _study(tmp_path)
    with small_disk(tmp_path / "disk", "120k") as disk:
        out = disk / "study"
        res = cli("batch", str(study), "--out", str(out), "--workers", "1")
        assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
        assert "disk full:" in res.stderr and "--resume" in res.stderr
        recorded = len((out / "journal.jsonl").read_text().splitlines()) - 1
        assert 0 < recorded < 6 and f"{recorded} of 6 runs are recorded" in res.stderr
        assert not list(out.rglob("*.tmp")) and not list(out.rglob(".*.tmp"))
        kept = sorted(p.name for p in (out / "traces").iterdir())
        assert kept == [f"run_{i:06d}.parquet" for i in range(recorded)]
        status = json.loads(cli("status", str(out)).stdout)
        assert (status["recorded"], status["to_go"], status["resumable"]) == (recorded, 6 - recorded, True)

        again = cli("batch", str(study), "--out", str(out), "--workers", "1", "--resume")  # still full
        assert again.returncode == 1 and "Traceback" not in again.stderr and "disk full:" in again.stderr
        assert len((out / "journal.jsonl").read_text().splitlines()) - 1 == recorded
        assert not list(out.rglob("*.tmp"))

        subprocess.run(["mount", "-o", "remount,size=2m", str(disk)], check=True)
        done = cli("batch", str(study), "--out", str(out), "--workers", "1", "--resume")
        assert done.returncode == 0, done.stderr
        table = pq.read_table(out / "results.parquet").to_pydict()
        assert table["run"] == list(range(6)) and set(table["status"]) == {"completed"}


@pytest.mark.slow  # a run per fill level: 3-6 s
@pytest.mark.parametrize("trace", ["csv", "parquet"])
def test_at_every_fill_level_the_message_run_json_and_files_agree(fmu_dir, tmp_path, trace):
    """The disk full at each point of a run's start (before run.json, before the trace's header,
    at its first flush, while joining the Parquet parts, while writing summary and events): the
    run is refused with no run.json, or its run.json agrees with the files and the message
    quotes its error.  (A sweep of 26 levels found a parts folder left unlisted and a join that
    succeeded after run.json said it had not; both are fixed.)"""
    with small_disk(tmp_path / "disk", "100k") as disk:
        for leave in range(14_000, 40_000, 4_000):
            for p in disk.iterdir():
                shutil.rmtree(p) if p.is_dir() else p.unlink()
            fill(disk, leave)
            out = disk / "run"
            res = cli("run", str(FIG5), "--out", str(out), "--no-plots", "--trace", trace)
            assert res.returncode == 1 and "Traceback" not in res.stderr, (leave, res.stderr)
            if not (out / "run.json").exists():
                assert "the disk is full" in res.stderr and not [p for p in out.iterdir() if p.name != ".pysim.lock"]
                continue
            info = pysim.folder_status(out)
            assert info["status"] == "failed" and info["error"] in res.stderr, (leave, info, res.stderr)
            files_agree(out, info)
            if info["trace_file"]:
                rows = len(pd.read_csv(out / "trace.csv")) if trace == "csv" else len(pq.read_table(out / info["trace_file"]))
                assert rows == info["rows_recorded"], leave
