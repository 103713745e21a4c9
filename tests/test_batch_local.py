"""The local pool with real worker processes: worker-count invariance, crashes, hangs, resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pysim.batch.command import EXIT_OK, EXIT_SOME_FAILED, run_batch
from pysim.batch.journal import JOURNAL_FILE
from tests.batch_support import ROOT, crashy_system, fig5_random_study, table_without_wall, write

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def crashy_fmu(tmp_path_factory) -> Path:
    from tests.c_fmus import build_c_fmu

    return build_c_fmu("Crashy", tmp_path_factory.mktemp("c_fmus"))


def batch(study: Path, out: Path, **kw) -> object:
    return run_batch(study, out, progress=False, report=kw.pop("report", False), **kw)


def test_one_and_two_workers_give_the_same_table(fmu_dir, tmp_path):
    p = fig5_random_study(tmp_path, runs=12, stop_time=2.0)
    one = batch(p, tmp_path / "w1", workers=1)
    two = batch(p, tmp_path / "w2", workers=2, report=True)
    assert one.exit_code == two.exit_code == EXIT_OK
    a, b = table_without_wall(tmp_path / "w1" / "results.parquet"), table_without_wall(tmp_path / "w2" / "results.parquet")
    assert a.equals(b)
    assert a.column_names == ["run", "seed", "initial.q_u", "initial.p_u", "status", "error",
                              "E_final", "n_rotations", "rotation_onset_s", "max_abs_tau"]
    assert a.column("run").to_pylist() == list(range(12))
    assert set(a.column("status").to_pylist()) == {"completed"}
    assert len(set(a.column("E_final").to_pylist())) == 12  # each run's own result, not one repeated
    info = json.loads((tmp_path / "w2" / "study.json").read_text())
    assert info["totals"] == {"recorded": 12, "completed": 12}
    assert info["versions"]["pyarrow"] and info["environment"]["workers"] == 2
    assert info["environment"]["memory"]["workers_started"] == 2
    assert (tmp_path / "w2" / "report.png").stat().st_size > 10_000


def test_the_batch_equals_single_in_process_runs(fmu_dir, tmp_path):
    """Oracle: run 3 through the engine directly, with the same overrides, in this process."""
    from pysim.batch import engine

    p = fig5_random_study(tmp_path, runs=4, stop_time=2.0)
    batch(p, tmp_path / "o", workers=2)
    row = pq.read_table(tmp_path / "o" / "results.parquet").to_pylist()[3]
    system = engine.load(Path(ROOT / "scenarios" / "fig5_injection.toml"),
                         overrides={"initial.q_u": row["initial.q_u"], "initial.p_u": row["initial.p_u"]}, stop_time=2.0)
    summary = engine.simulate(system).summary
    assert row["E_final"] == summary["E_final"] and row["max_abs_tau"] == summary["max_abs_tau"]


def test_a_crashing_fmu_is_recorded_and_the_batch_goes_on(crashy_fmu, tmp_path):
    system = crashy_system(tmp_path, crashy_fmu)
    p = write(tmp_path / "s.toml", f'system = "{system}"\n[vary."crash.x"]\nvalues = [0.0, 2.0, 0.5, 3.0, 0.7, 0.9]\n')
    out = batch(p, tmp_path / "o", workers=2)
    assert out.exit_code == EXIT_SOME_FAILED
    rows = pq.read_table(tmp_path / "o" / "results.parquet").to_pylist()
    assert [r["status"] for r in rows] == ["completed", "crashed", "completed", "crashed", "completed", "completed"]
    assert all("signal SIGABRT (6)" in r["error"] for r in rows if r["status"] == "crashed")
    info = json.loads((tmp_path / "o" / "study.json").read_text())
    assert info["environment"]["memory"]["workers_replaced"] == 2
    assert info["totals"] == {"recorded": 6, "completed": 4, "crashed": 2}


def test_a_hanging_run_is_killed_after_the_timeout(fmu_dir, crashy_fmu, tmp_path):
    """A Python block that never returns; the default timeout (20 x the median, at least 5 s)."""
    system = crashy_system(tmp_path, crashy_fmu, sleeper=True)
    values = [0.0] * 9 + [1.0] + [0.0] * 3
    p = write(tmp_path / "s.toml", f'system = "{system}"\n[vary."sleeper.hang"]\nvalues = {values}\n')
    t0 = time.monotonic()
    batch(p, tmp_path / "o", workers=2)
    elapsed = time.monotonic() - t0
    rows = pq.read_table(tmp_path / "o" / "results.parquet").to_pylist()
    assert [r["run"] for r in rows if r["status"] != "completed"] == [9]
    assert rows[9]["status"] == "timeout" and "at least 5 s" in rows[9]["error"] and "killed and replaced" in rows[9]["error"]
    assert rows[9]["wall_s"] >= 5.0
    assert elapsed < 60  # killed, not waited for: a hang would never end


def test_crashy_modes_segfault_hang_and_error(crashy_fmu, tmp_path):
    """The FMU's own failure modes; needs Integer parameters in the engine (mode is an Integer)."""
    from pysim.batch import engine

    system = crashy_system(tmp_path, crashy_fmu)
    try:
        engine.load(system, overrides={"crash.mode": 1})
    except engine.SystemFileError as exc:
        pytest.skip(f"the engine cannot set Integer parameters yet: {exc.problems[0]}")
    p = write(tmp_path / "s.toml", f'system = "{system}"\n[run]\ntimeout_s = 3.0\n[[cases]]\n"crash.x" = 2.0\n'
                                   '"crash.mode" = 1\n[[cases]]\n"crash.x" = 2.0\n"crash.mode" = 2\n[[cases]]\n'
                                   '"crash.x" = 2.0\n"crash.mode" = 3\n[[cases]]\n"crash.x" = 0.5\n"crash.mode" = 1\n')
    batch(p, tmp_path / "o", workers=2)
    rows = pq.read_table(tmp_path / "o" / "results.parquet").to_pylist()
    assert [r["status"] for r in rows] == ["crashed", "timeout", "failed", "completed"]
    assert "SIGSEGV (11)" in rows[0]["error"] and "fmi2Error" in rows[2]["error"]


def _start_cli(study: Path, out: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pysim", "batch", str(study), "--out", str(out), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_rows(journal: Path, n: int, proc: subprocess.Popen, limit: float = 60.0) -> int:
    t_end = time.monotonic() + limit
    while time.monotonic() < t_end:
        if journal.exists() and len(journal.read_text().splitlines()) - 1 >= n:
            return len(journal.read_text().splitlines()) - 1
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.005)
    raise AssertionError("the batch made no progress")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_resume_after_the_parent_is_killed(fmu_dir, tmp_path, sig):
    p = fig5_random_study(tmp_path, runs=40, stop_time=5.0, seed=11)
    out = tmp_path / "o"
    proc = _start_cli(p, out, "--workers", "1")
    journal = out / JOURNAL_FILE
    _wait_for_rows(journal, 4, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    before = journal.read_text().splitlines()
    done_before = len(before) - 1
    assert 4 <= done_before < 40, "the batch must be interrupted mid-way for this test to mean anything"
    assert not (out / "results.parquet").exists()
    if sig == signal.SIGTERM:
        assert proc.returncode == 128 + signal.SIGTERM and "--resume" in err
        assert json.loads((out / "study.json").read_text())["status"] == "interrupted"
    else:
        assert proc.returncode == -signal.SIGKILL
    # without --resume the folder is refused, nothing is overwritten
    refused = subprocess.run([sys.executable, "-m", "pysim", "batch", str(p), "--out", str(out)],
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode == 1 and "pass --resume" in refused.stderr
    resumed = subprocess.run([sys.executable, "-m", "pysim", "batch", str(p), "--out", str(out), "--resume",
                              "--workers", "2"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == EXIT_OK, resumed.stderr
    after = journal.read_text().splitlines()
    assert after[:len(before)] == before or after[:len(before) - 1] == before[:-1]  # a torn last line is dropped
    runs = [json.loads(line)["run"] for line in after[1:]]
    assert sorted(runs) == list(range(40))  # every run exactly once: the finished ones were not recomputed
    batch(p, tmp_path / "fresh", workers=2)
    assert table_without_wall(out / "results.parquet").equals(table_without_wall(tmp_path / "fresh" / "results.parquet"))


def test_traces_are_kept_as_parquet_for_the_runs_asked(fmu_dir, tmp_path):
    p = fig5_random_study(tmp_path, runs=4, stop_time=1.0, extra="").read_text()
    p = write(tmp_path / "t.toml", p.replace("metrics =", "traces = [1, 3]\nmetrics ="))
    batch(p, tmp_path / "o", workers=2)
    files = sorted(f.name for f in (tmp_path / "o" / "traces").iterdir())
    assert files == ["run_000001.parquet", "run_000003.parquet"]
    trace = pq.read_table(tmp_path / "o" / "traces" / "run_000003.parquet")
    assert trace.num_rows == 501 and "plant.q_u" in trace.column_names
    q0 = pq.read_table(tmp_path / "o" / "results.parquet").column("initial.q_u")[3].as_py()
    assert trace.column("plant.q_u")[0].as_py() == q0  # the run started where the sample says


def test_no_worker_process_outlives_the_batch(fmu_dir, tmp_path):
    p = fig5_random_study(tmp_path, runs=3, stop_time=1.0)
    batch(p, tmp_path / "o", workers=2)
    children = [pid for pid in os.listdir("/proc") if pid.isdigit() and _is_our_child(int(pid))]
    assert children == []


def _is_our_child(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            cmd = f.read()
    except OSError:
        return False
    return ppid == os.getpid() and b"pysim.batch.child" in cmd


FREED_MEMORY_PROBE = r"""
import resource, sys
import numpy as np
from pysim.batch.child import keep_freed_memory
if not keep_freed_memory():
    print("not glibc"); sys.exit(0)
faults = []
for _ in range(6):  # what a run does: big blocks (trace chunks, the joined trace) filled, then freed
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    blocks = [np.ones(4096 * 12) for _ in range(7)] + [np.ones(25001 * 12)]
    del blocks
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
print(*faults)
"""


def test_a_worker_reuses_the_memory_its_last_run_freed():
    """keep_freed_memory() (called by every worker): after the first round, allocating and
    freeing a run's ~5 MB of blocks faults in no fresh pages, where glibc's start values give
    ~1200 faults a round (the ~5 ms a Fig. 6 run lost to them; bench_batch (f) and the commit)."""
    proc = subprocess.run([sys.executable, "-c", FREED_MEMORY_PROBE], capture_output=True, text=True, cwd=ROOT,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    if proc.stdout.strip() == "not glibc":
        pytest.skip("mallopt is glibc's; elsewhere keep_freed_memory() does nothing")
    first, *rest = map(int, proc.stdout.split())
    assert first > 1000, first  # the probe does fault pages in once: it measures what it claims to
    assert max(rest) < 50, rest
