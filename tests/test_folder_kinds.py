"""Run folders and study folders know each other: no command writes one kind into the other,
and ``pysim status`` reports either (issue 22).

Why real folders made by real runs and batches: the mix this guards against (a batch's journal
beside a run's trace, a run beside results.parquet) only appears when the real commands write
them, and a refusal is worth something only if the folder is byte-for-byte untouched after it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import pysim
from pysim.batch.command import run_batch

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pysim", *args], cwd=ROOT, env=ENV, capture_output=True, text=True,
                          timeout=300)


def study_file(folder: Path, runs: int = 3, comment: str = "# a small Monte Carlo of Fig. 5", high: str = "0.05") -> Path:
    path = folder / "study.toml"
    path.write_text(f"""{comment}
system = "{FIG5}"
runs = {runs}
seed = 3
metrics = ["E_final"]
[simulation]
stop_time = 0.2
[vary."initial.q_u"]
low = -0.05
high = {high}
""")
    return path


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def study_folder(fmu_dir, tmp_path_factory) -> tuple[Path, Path]:
    """(study file, the folder of its finished batch)."""
    base = tmp_path_factory.mktemp("study")
    study = study_file(base)
    out = base / "out"
    outcome = run_batch(study, out, workers=1, progress=False, report=False)
    assert outcome.exit_code == 0, outcome.message
    return study, out


@pytest.fixture(scope="module")
def run_folder(fmu_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run"
    assert pysim.simulate(pysim.load(FIG5, stop_time=0.2), out).status == "completed"
    return out


@pytest.mark.parametrize("resume", [False, True])
def test_batch_refuses_a_run_folder(study_folder, run_folder, resume):
    before = snapshot(run_folder)
    res = cli("batch", str(study_folder[0]), "--out", str(run_folder), *(["--resume"] if resume else []))
    assert res.returncode == 1, res.stderr  # as `pysim run` into a study's folder
    assert "holds a single run (run.json, trace.csv), not a batch study" in res.stderr and "choose another --out" in res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert snapshot(run_folder) == before


@pytest.mark.parametrize("overwrite", [False, True])
def test_run_refuses_a_study_folder_even_with_overwrite(study_folder, overwrite):
    out = study_folder[1]
    before = snapshot(out)
    res = cli("run", str(FIG5), "--out", str(out), "--stop-time", "0.2", *(["--overwrite"] if overwrite else []))
    assert res.returncode == 1, res.stderr
    assert "holds a batch study (journal.jsonl, study.json, results.parquet), not a run" in res.stderr
    assert "--overwrite replaces a run, never a study" in res.stderr and "Traceback" not in res.stderr
    assert snapshot(out) == before
    with pytest.raises(pysim.RunFolderError, match="holds a batch study"):
        pysim.simulate(pysim.load(FIG5, stop_time=0.2), out, overwrite=True)


def test_status_of_a_finished_study(study_folder):
    study, out = study_folder
    res = cli("status", str(out))
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert info["kind"] == "study" and info["status"] == "finished"
    counts = tuple(info[k] for k in ("runs", "recorded", "completed", "failed", "crashed", "to_go"))
    assert counts == (3, 3, 3, 0, 0, 0)
    assert info["study_file"] == str(study.resolve())


def test_status_of_a_stopped_study_and_a_resume_after_a_comment_edit(study_folder, tmp_path):
    """A batch whose parent died after one run: status says 1 of 3 done and resumable; editing a
    comment keeps it resumable (its meaning is unchanged) and --resume runs the 2 others; editing
    a value makes status say why not, and --resume refuses."""
    study, done = study_folder
    base = tmp_path / "copy"
    base.mkdir()
    study2 = study_file(base)
    out = base / "out"
    out.mkdir()
    lines = (done / "journal.jsonl").read_text().splitlines()
    head = dict(json.loads(lines[0]), study_file=str(study2.resolve()))  # the same study, in another file
    (out / "journal.jsonl").write_text(json.dumps(head) + "\n" + lines[1] + "\n")  # the header and run 0's row
    info = json.loads(cli("status", str(out)).stdout)
    assert (info["status"], info["recorded"], info["to_go"], info["resumable"]) == ("stopped", 1, 2, True), info
    assert info["resume_with"] == f"python -m pysim batch {study2.resolve()} --out {out} --resume"

    study_file(base, comment="# the same study, its comment reworded\n# over two lines")
    res = cli("batch", str(study2), "--out", str(out), "--resume", "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert "resuming: 1 of 3 runs already done, 2 to go" in res.stderr
    assert json.loads(cli("status", str(out)).stdout)["status"] == "finished"

    study_file(base, high="0.06")
    info = json.loads(cli("status", str(out)).stdout)
    assert info["resumable"] is False and "has changed its meaning" in info["why"]
    res = cli("batch", str(study2), "--out", str(out), "--resume")
    assert res.returncode == 1 and "belongs to a different study" in res.stderr


def test_status_names_a_mixed_folder(run_folder, tmp_path):
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for name in ("run.json", "trace.csv"):
        (mixed / name).write_bytes((run_folder / name).read_bytes())
    (mixed / "journal.jsonl").write_text('{"journal": 1, "study": "x"}\n')
    res = cli("status", str(mixed))
    assert res.returncode == 1
    assert "holds both a run (run.json, trace.csv) and a batch study (journal.jsonl)" in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("content, says", [("{\"status\": \"compl", "run.json is not valid JSON"),
                                           ("[1, 2, 3]", "run.json holds a JSON list without a status")])
def test_a_damaged_run_json_is_named_and_overwrite_replaces_it(run_folder, tmp_path, content, says):
    out = tmp_path / "run"
    out.mkdir()
    (out / "trace.csv").write_bytes((run_folder / "trace.csv").read_bytes())
    (out / "run.json").write_text(content)
    res = cli("status", str(out))
    assert res.returncode == 1 and "Traceback" not in res.stderr + res.stdout
    info = json.loads(res.stdout)
    assert info["status"] == "unknown" and says in info["error"] and "--overwrite" in info["error"]
    refused = cli("run", str(FIG5), "--out", str(out), "--stop-time", "0.2", "--no-plots")
    assert refused.returncode == 1 and "already holds a run (status unknown" in refused.stderr
    res = cli("run", str(FIG5), "--out", str(out), "--stop-time", "0.2", "--no-plots", "--overwrite")
    assert res.returncode == 0, res.stderr
    assert pysim.folder_status(out)["status"] == "completed"


def test_a_running_batch_holds_its_folder(fmu_dir, tmp_path):
    """While a batch runs, status says so and a second batch into the folder is refused (it
    would append to the same journal); once it is stopped, status says how far it got."""
    study = study_file(tmp_path, runs=40).read_text().replace("stop_time = 0.2", "stop_time = 20.0")
    path = tmp_path / "long.toml"
    path.write_text(study)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "pysim", "batch", str(path), "--out", str(out), "--workers", "1"],
                            cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 120
        while not (out / "journal.jsonl").exists() and time.monotonic() < end:
            time.sleep(0.1)
        info = json.loads(cli("status", str(out)).stdout)
        assert info["status"] == "running" and info["runs"] == 40
        second = cli("batch", str(path), "--out", str(out), "--resume")
        assert second.returncode == 1 and "is in use by a batch that is still running" in second.stderr
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=120)
    assert proc.returncode == 143
    info = json.loads(cli("status", str(out)).stdout)
    assert info["status"] == "interrupted" and info["resumable"] is True and info["recorded"] < 40
