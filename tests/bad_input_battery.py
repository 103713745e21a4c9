"""The bad-input battery: issue 22's bad inputs and faults, each run as a real CLI or API call,
counted as clear, unclear or lost.

    .venv/bin/python -m tests.bad_input_battery          # prints one line per case and the counts

Why a battery and not only unit tests: a new user meets these as commands typed at a terminal,
so each case is the real command in a real folder (real runs, real batches, a real closed port,
real small file systems), judged by what the user would see and what is left on disk.

The rules, per case:

* **lost** - the case's check of the disk fails, whatever the message: a folder mixed (a run's
  files beside a study's), a file the command should not touch changed, run.json disagreeing
  with the files (rows, last time, which trace exists, a listed file missing), a ``.tmp`` left.
* **clear** - not lost, and the message (stdout and stderr, or the exception's text for an API
  call) (1) comes with the exit code the case expects (1 or 2 for an error, as the rest of the
  CLI: 1 the run or the folder failed, 2 the input is invalid; 0 where the right answer is to go
  on, with a warning) or the exception class expected, (2) holds no ``Traceback``, (3) contains
  every phrase the case lists, which name the problem and the fix (e.g. "holds a single run" and
  "choose another --out"), (4) holds none of the phrases the case forbids (e.g. a stray
  ``UserWarning``), and (5) has at most one ``error:`` paragraph.
* **unclear** - neither: a traceback, a wrong exit code, a message that does not name the problem.
* **skipped** - a case that needs root (a tmpfs mount) when not root; the reason is printed.

The HIL bridge's cases run scenarios/hil_virtual.toml with one setting changed; all but the host
stall are refused before any device clock runs (at load, or as the virtual bench starts). The
host stall is a real 3 s virtual-bench run whose host process is stopped (SIGSTOP) for 100 ms:
its error must say that the host stalled and what the device's watchdog did, however loaded the
machine (a stop of 100 ms is twice the device's 50 ms watchdog). An FMU whose fmiVersion is
edited to 3.0 is rewritten with tests/c_fmus.rewrite_fmu, as tests/test_bad_input.py does.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYSIM_FMU_DIR": os.environ.get("PYSIM_FMU_DIR", str(ROOT / "build" / "fmus")),
       "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "3s"}


@dataclass
class Seen:
    """What a case produced: an exit code (or an exception class name) and the text shown."""

    code: int | str
    text: str


class Skip(Exception):
    """The case cannot run here (the reason is its message)."""


@dataclass
class Case:
    name: str
    act: Callable[[Path], Seen]  # does the bad thing in a fresh folder
    says: tuple[str, ...]  # phrases the message must contain: the problem and the fix
    codes: tuple[int | str, ...] = (1, 2)
    intact: Callable[[Path], str | None] | None = None  # what was lost, or None
    never: tuple[str, ...] = ()


def cli(*args: str, timeout: float = 300) -> Seen:
    res = subprocess.run([sys.executable, "-m", "pysim", *map(str, args)], cwd=ROOT, env=ENV, capture_output=True,
                         text=True, timeout=timeout)
    return Seen(res.returncode, res.stdout + res.stderr)


def api(call: Callable[[], object]) -> Seen:
    """An API call in this process: the exception's class and text (or 0 and the value's text)."""
    sys.path.insert(0, str(ROOT))
    os.environ.setdefault("PYSIM_FMU_DIR", ENV["PYSIM_FMU_DIR"])
    try:
        value = call()
    except Exception as exc:
        text = "".join(traceback.format_exception_only(exc))
        return Seen(type(exc).__name__, text)
    return Seen(0, repr(value))


# ----------------------------------------------------------------------------- folders and files
def study_text(runs: int | str = 3, metric: str = "E_final", traces: str = "none", stop: float = 0.2) -> str:
    return f"""# a small Monte Carlo of Fig. 5
system = "{FIG5}"
runs = {runs}
seed = 3
traces = "{traces}"
metrics = ["{metric}"]
[simulation]
stop_time = {stop}
[vary."initial.q_u"]
low = -0.05
high = 0.05
"""


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def system_with(tmp: Path, **edits: str) -> Path:
    """Fig. 5's system file with lines replaced (key -> the new 'key = value' line)."""
    lines = FIG5.read_text().splitlines()
    for key, line in edits.items():
        lines = [line if ln.split("=")[0].strip() == key else ln for ln in lines]
    text = "\n".join(lines).replace("${FMU_DIR}", ENV["PYSIM_FMU_DIR"])
    return write(tmp / "system.toml", text + "\n")


_templates: dict[str, Path] = {}


def _template(kind: str) -> Path:
    """A run folder or a finished study, made once per battery and copied into each case's folder."""
    if kind not in _templates:
        base = Path(tempfile.mkdtemp(prefix=f"battery-{kind}-"))
        if kind == "run":
            seen = cli("run", FIG5, "--out", base / "run", "--stop-time", "0.2", "--no-plots")
        else:
            seen = cli("batch", write(base / "study.toml", study_text()), "--out", base / "study", "--workers", "1")
        assert seen.code == 0, seen.text
        _templates[kind] = base
    return _templates[kind]


def a_run(tmp: Path) -> Path:
    shutil.copytree(_template("run") / "run", tmp / "run")
    return tmp / "run"


def a_study(tmp: Path) -> tuple[Path, Path]:
    """(study file, its finished batch's folder); the journal names the template's study file,
    which has the same content."""
    base = _template("study")
    shutil.copy(base / "study.toml", tmp / "study.toml")
    shutil.copytree(base / "study", tmp / "study")
    return tmp / "study.toml", tmp / "study"


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def unchanged(folder: Path, before: dict[str, bytes]) -> str | None:
    after = snapshot(folder)
    return None if after == before else f"{folder} changed: {sorted(set(after) ^ set(before)) or 'contents'}"


def run_agrees(out: Path) -> str | None:
    """run.json and the files agree (see the module docstring's 'lost')."""
    info = json.loads((out / "run.json").read_text())
    present = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    if present != set(info["files"]):
        return f"run.json lists {sorted(info['files'])}, the folder holds {sorted(present)}"
    if info["status"] in ("running", "crashed"):
        return f"run.json says {info['status']}"
    name = info.get("trace_file")
    if name:
        import pyarrow.parquet as pq

        rows = (len((out / name).read_text().splitlines()) - 1 if name.endswith(".csv")
                else len(pq.read_table(out / name)))
        if rows != info["rows_recorded"]:
            return f"run.json says {info['rows_recorded']} rows, {name} holds {rows}"
    return None


@contextmanager
def tmpfs(path: Path, size: str) -> Iterator[Path]:
    if os.geteuid() != 0 or shutil.which("mount") is None:
        raise Skip("needs root to mount a small tmpfs")
    path.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True, text=True)
    if res.returncode != 0:
        raise Skip(f"cannot mount a tmpfs: {res.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def closed_port() -> int:
    """A localhost port nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ----------------------------------------------------------------------------- the cases
def _batch_into_file(tmp: Path) -> Seen:
    write(tmp / "results.txt", "keep me")
    return cli("batch", write(tmp / "s.toml", study_text()), "--out", tmp / "results.txt")


def _batch_into_run(resume: bool) -> Callable[[Path], Seen]:
    def act(tmp: Path) -> Seen:
        run = a_run(tmp)
        (tmp / "before.json").write_text(json.dumps({k: v.hex() for k, v in snapshot(run).items()}))
        return cli("batch", write(tmp / "s.toml", study_text()), "--out", run, *(["--resume"] if resume else []))
    return act


def _unchanged_since_act(folder: str) -> Callable[[Path], str | None]:
    def check(tmp: Path) -> str | None:
        before = {k: bytes.fromhex(v) for k, v in json.loads((tmp / "before.json").read_text()).items()}
        return unchanged(tmp / folder, before)
    return check


def _run_into_study(overwrite: bool) -> Callable[[Path], Seen]:
    def act(tmp: Path) -> Seen:
        _, out = a_study(tmp)
        (tmp / "before.json").write_text(json.dumps({k: v.hex() for k, v in snapshot(out).items()}))
        return cli("run", FIG5, "--out", out, "--stop-time", "0.2", *(["--overwrite"] if overwrite else []))
    return act


def _journal(kind: str) -> Callable[[Path], Seen]:
    def act(tmp: Path) -> Seen:
        study, out = a_study(tmp)
        journal = out / "journal.jsonl"
        lines = journal.read_text().splitlines()
        if kind == "random":
            journal.write_bytes(os.urandom(300))
        elif kind == "empty":
            journal.write_bytes(b"")
        else:
            row = dict(json.loads(lines[1]), run=40)
            journal.write_text("\n".join(lines) + "\n" + json.dumps(row) + "\n")
        (tmp / "journal.before").write_bytes(journal.read_bytes())
        return cli("batch", study, "--out", out, "--resume", "--workers", "1")
    return act


def _journal_untouched(tmp: Path) -> str | None:
    if (tmp / "study" / "journal.jsonl").read_bytes() != (tmp / "journal.before").read_bytes():
        return "the refused journal was changed"
    return None


def _batch_full_disk(resume: bool) -> Callable[[Path], Seen]:
    def act(tmp: Path) -> Seen:
        study = write(tmp / "s.toml", study_text(runs=6, traces="all", stop=0.5))
        with tmpfs(tmp / "disk", "120k") as disk:
            out = disk / "study"
            seen = cli("batch", study, "--out", out, "--workers", "1")
            if resume:
                seen = cli("batch", study, "--out", out, "--workers", "1", "--resume")
            recorded = len((out / "journal.jsonl").read_text().splitlines()) - 1
            left = [p.name for p in out.rglob("*tmp")]
            if left:
                (tmp / "lost.txt").write_text(f"temporary files left: {left}")
            elif f"{recorded} of 6 runs are recorded" not in seen.text:
                (tmp / "lost.txt").write_text(f"the journal holds {recorded} runs, the message says otherwise")
            return seen
    return act


def _lost_note(tmp: Path) -> str | None:
    """What a full-disk case's act found lost (it checks the disk before unmounting it)."""
    note = tmp / "lost.txt"
    return note.read_text() if note.exists() else None


def _run_full_disk(trace: str, overwrite: bool = False) -> Callable[[Path], Seen]:
    def act(tmp: Path) -> Seen:
        with tmpfs(tmp / "disk", "200k") as disk:
            out = disk / "run"
            seen = cli("run", FIG5, "--out", out, "--no-plots", "--trace", trace)
            if overwrite:
                filler = disk / "filler"
                filler.write_bytes(bytes(max(0, shutil.disk_usage(disk).free - 20_000)))
                seen = cli("run", FIG5, "--out", out, "--no-plots", "--trace", trace, "--overwrite")
            problem = run_agrees(out)
            if problem:
                (tmp / "lost.txt").write_text(problem)
            return seen
    return act


def _trace_none_interrupted(sig: signal.Signals) -> Callable[[Path], Seen]:
    return lambda tmp: _interrupt_trace_none(tmp, sig)


def _interrupt_trace_none(tmp: Path, sig: signal.Signals) -> Seen:
    out = tmp / "run"
    proc = subprocess.Popen([sys.executable, "-m", "pysim", "run", str(FIG5), "--out", str(out), "--no-plots",
                             "--trace", "none", "--stop-time", "3000"], cwd=ROOT, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while not (out / "system.toml").exists() and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(sig)
    out_text, err = proc.communicate(timeout=120)
    return Seen(proc.returncode, out_text + err)


def _listed_files_exist(tmp: Path) -> str | None:
    problem = run_agrees(tmp / "run")
    if problem is None and (tmp / "run" / "trace.csv").exists():
        return "a trace.csv was written with --trace none"
    return problem


def _damaged_run_json(content: str, command: str) -> Callable[[Path], Seen]:
    def act(tmp: Path) -> Seen:
        out = a_run(tmp)
        (out / "run.json").write_text(content)
        if command == "status":
            return cli("status", out)
        return cli("run", FIG5, "--out", out, "--stop-time", "0.2", "--no-plots", "--overwrite")
    return act


def _api_cases() -> list[Case]:
    def simulate_path(tmp: Path) -> Seen:
        import pysim

        return api(lambda: pysim.simulate("x.toml"))

    def simulate_none(tmp: Path) -> Seen:
        import pysim

        return api(lambda: pysim.simulate(None))

    def overrides_string(tmp: Path) -> Seen:
        import pysim

        return api(lambda: pysim.load(pysim.load(FIG5), overrides="a=1"))

    def overrides_inf(tmp: Path) -> Seen:
        import pysim

        return api(lambda: pysim.load(FIG5, overrides={"initial.q_u": math.inf}))

    return [
        Case("API: simulate(\"x.toml\")", simulate_path, ("simulate() takes a loaded system", "pysim.load("), ("TypeError",)),
        Case("API: simulate(None)", simulate_none, ("simulate() takes a loaded system", "pysim.load("), ("TypeError",)),
        Case("API: load(S, overrides=\"a=1\")", overrides_string, ("overrides must be a mapping", "{\"a\": 1}"),
             ("TypeError",)),
        Case("API: overrides={\"initial.q_u\": inf}", overrides_inf, ("initial.q_u = inf", "finite number"),
             ("SystemFileError",), never=("math domain error",)),
    ]


FOLDER = (1,)  # a refused output folder: exit 1 for run and batch alike (docs/folders-and-failures.md)


def _batch_into_study(tmp: Path) -> Seen:
    study, out = a_study(tmp)
    (tmp / "before.json").write_text(json.dumps({k: v.hex() for k, v in snapshot(out).items()}))
    return cli("batch", study, "--out", out, "--workers", "1")


def _run_into_run(tmp: Path) -> Seen:
    out = a_run(tmp)
    (tmp / "before.json").write_text(json.dumps({k: v.hex() for k, v in snapshot(out).items()}))
    return cli("run", FIG5, "--out", out, "--stop-time", "0.2", "--no-plots")


# ----------------------------------------------------------------------------- HIL bridge
HIL_VIRTUAL = ROOT / "scenarios" / "hil_virtual.toml"
VIRTUAL_TABLE = 'virtual = { manifold = { q_u = 0.39269908169872414, p_u = 0.0, I = 10.0 }, watchdog_ticks = 25 }'


def hil_system(tmp: Path, port: str = "virtual", virtual: str = "") -> Path:
    """hil_virtual.toml with another port, or more virtual bench options."""
    text = HIL_VIRTUAL.read_text().replace('interface = "../hil', f'interface = "{ROOT}/hil')
    assert VIRTUAL_TABLE in text
    table = VIRTUAL_TABLE[:-2] + f", {virtual} }}" if virtual else VIRTUAL_TABLE  # the options go inside its last }
    new = f'port = "{port}"' if port != "virtual" else f'port = "virtual", {table}'
    return write(tmp / "bench.toml", text.replace(f'port = "virtual", {VIRTUAL_TABLE}', new))


def _hil_port_file(command: str) -> Callable[[Path], Seen]:
    def act(tmp: Path) -> Seen:
        write(tmp / "ttyACM0", "")
        return cli(command, hil_system(tmp, str(tmp / "ttyACM0")), *(["--out", tmp / "o", "--stop-time", "0.1"]
                                                                   if command == "run" else []))
    return act


def _hil_host_stall(tmp: Path) -> Seen:
    out = tmp / "run"
    proc = subprocess.Popen([sys.executable, "-m", "pysim", "run", str(HIL_VIRTUAL), "--out", str(out), "--stop-time", "3",
                             "--no-plots"], cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while time.monotonic() < end and proc.poll() is None:  # 50 rows: the run is going, 0.1 s after ARM
        if (out / "trace.csv").exists() and len((out / "trace.csv").read_bytes().splitlines()) > 50:
            break
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGSTOP)
    time.sleep(0.1)
    os.kill(proc.pid, signal.SIGCONT)
    out_text, err = proc.communicate(timeout=120)
    return Seen(proc.returncode, out_text + err)


def _hil_bench_without_fmu(tmp: Path) -> Seen:
    """Only the washout filter where the virtual bench looks for Acrobot.fmu: it exits at its start."""
    fmus = tmp / "fmus"
    fmus.mkdir()
    shutil.copy(Path(ENV["PYSIM_FMU_DIR"]) / "WashoutFilter.fmu", fmus)
    res = subprocess.run([sys.executable, "-m", "pysim", "run", str(HIL_VIRTUAL), "--out", str(tmp / "run"), "--stop-time",
                          "0.1", "--no-plots"], cwd=ROOT, env={**ENV, "PYSIM_FMU_DIR": str(fmus)}, capture_output=True,
                         text=True, timeout=120)
    return Seen(res.returncode, res.stdout + res.stderr)


def _bench_log_kept(tmp: Path) -> str | None:
    log = tmp / "run" / "virtual_bench.log"
    if not log.exists() or "no FMU" not in log.read_text():
        return "virtual_bench.log is not in the run folder"
    return run_agrees(tmp / "run")


def _hil_cases() -> list[Case]:
    serial = ("is not a serial device", "python -m serial.tools.list_ports", '"virtual"')
    ioctl = ("Inappropriate ioctl",)
    return [
        Case("HIL: check, port a regular file", _hil_port_file("check"), (*serial, "(a regular file)"), (2,), never=ioctl),
        Case("HIL: run, port a regular file", _hil_port_file("run"), (*serial, "(a regular file)"), (2,), never=ioctl),
        Case("HIL: run, port /dev/null", lambda t: cli("run", hil_system(t, "/dev/null"), "--out", t / "o", "--stop-time",
             "0.1"), (*serial, "class 'mem', not a terminal"), (2,), never=ioctl),
        Case("HIL: virtual encoder_noise = -1", lambda t: cli("check", hil_system(t, virtual="encoder_noise = -1")),
             ("virtual.encoder_noise must be >= 0, got -1", "default 0"), (2,)),
        Case("HIL: virtual encoder_noise = \"lots\"", lambda t: cli("run", hil_system(t, virtual='encoder_noise = "lots"'),
             "--out", t / "o", "--stop-time", "0.1"), ("virtual.encoder_noise must be a finite number, got 'lots'",), (2,),
             never=("usage:",)),
        Case("HIL: virtual encoder_noise = nan", lambda t: cli("check", hil_system(t, virtual="encoder_noise = nan")),
             ("virtual.encoder_noise must be a finite number, got nan",), (2,)),
        Case("HIL: virtual encodr_noise (misspelt)", lambda t: cli("check", hil_system(t, virtual="encodr_noise = 1")),
             ("unknown option(s) ['encodr_noise']", "encoder_noise"), (2,)),
        Case("HIL: a virtual bench that does not start", _hil_bench_without_fmu, ("the virtual bench did not start (exit 2)",
             "no FMU", "its whole log is virtual_bench.log in the run folder"), (1,), intact=_bench_log_kept,
             never=("/tmp/hil_bridge_",)),
        Case("HIL: a 100 ms stop of the host", _hil_host_stall, ("this host process stalled", "ms to be read",
             "the device's watchdog tripped at its tick", "s after ARM"), (1,), intact=lambda t: run_agrees(t / "run")),
    ]


def cases() -> list[Case]:
    s = study_text
    return [
        Case("batch --out STUDYFOLDER without --resume", _batch_into_study, ("already holds a batch", "pass --resume"),
             FOLDER, intact=_unchanged_since_act("study")),
        Case("run --out RUNFOLDER without --overwrite", _run_into_run, ("already holds a run", "--overwrite"), FOLDER,
             intact=_unchanged_since_act("run")),
        Case("batch --out a file", _batch_into_file, ("is a file, not a folder", "give --out a folder"), FOLDER,
             intact=lambda t: None if (t / "results.txt").read_text() == "keep me" else "the file was changed"),
        Case("batch --out RUNFOLDER", _batch_into_run(False), ("holds a single run", "choose another --out"), FOLDER,
             intact=_unchanged_since_act("run")),
        Case("batch --out RUNFOLDER --resume", _batch_into_run(True), ("holds a single run", "choose another --out"), FOLDER,
             intact=_unchanged_since_act("run")),
        Case("run --out STUDYFOLDER", _run_into_study(False), ("holds a batch study", "choose another --out"), FOLDER,
             intact=_unchanged_since_act("study")),
        Case("run --out STUDYFOLDER --overwrite", _run_into_study(True), ("holds a batch study",
             "--overwrite replaces a run, never a study"), FOLDER, intact=_unchanged_since_act("study")),
        Case("batch on a full disk", _batch_full_disk(False), ("disk full:", "runs are recorded", "--resume"),
             intact=_lost_note),
        Case("batch --resume on a full disk", _batch_full_disk(True), ("disk full:", "runs are recorded", "--resume"),
             intact=_lost_note),
        Case("batch --resume, a journal of random bytes", _journal("random"), ("is not a pysim batch journal",
             "remove journal.jsonl"), FOLDER, intact=_journal_untouched),
        Case("batch --resume, an empty journal", _journal("empty"), ("its journal was empty", "3 runs"), (0,)),
        Case("batch --resume, a run index outside the study", _journal("range"), ("records run 40",
             "the study has runs 0..2"), FOLDER, intact=_journal_untouched),
        Case("batch --dask to a closed port", lambda t: cli("batch", write(t / "s.toml", s()), "--out", t / "o", "--dask",
             f"tcp://127.0.0.1:{closed_port()}"), ("no Dask scheduler answered", "--dask local")),
        Case("batch --dask malformed", lambda t: cli("batch", write(t / "s.toml", s()), "--out", t / "o", "--dask",
             "tcp://127.0.0.1:port"), ("is not a scheduler address", "tcp://HOST:PORT")),
        *[Case(f"batch --workers {w}", lambda t, w=w: cli("batch", write(t / "s.toml", s()), "--out", t / "o",
                                                          f"--workers={w}"), (f"--workers {w}", "give at least 1"))
          for w in (0, -1)],
        Case("batch --workers 10000", lambda t: cli("batch", write(t / "s.toml", s()), "--out", t / "o", "--workers",
             "10000"), ("--workers 10000 is more than", "use fewer")),
        Case("batch runs = 10**12", lambda t: cli("batch", write(t / "s.toml", s(runs=10**12)), "--out", t / "o"),
             ("1,000,000,000,000 runs is more than the 1,000,000", "split it")),
        Case("status STUDYFOLDER", lambda t: cli("status", a_study(t)[1]), ("\"kind\": \"study\"",
             "\"completed\": 3", "\"status\": \"finished\""), (0,)),
        Case("batch where no run reaches the metric", lambda t: cli("batch", write(t / "s.toml", s(metric="rotation_onset_s")),
             "--out", t / "o", "--workers", "1"), ("3 runs (3 completed)",), (0,), never=("Warning",)),
        Case("batch --resume after editing only a comment", _comment_edit, ("resuming: 3 of 3 runs already done",), (0,)),
        *_api_cases(),
        *_hil_cases(),
        Case("check stop_time = 1e12", lambda t: cli("check", system_with(t, stop_time="stop_time = 1e12")),
             ("warning:", "5e+14 ticks", "of memory", "shorten stop_time"), (0,)),
        Case("check step = 1e-9", lambda t: cli("check", system_with(t, step="step = 1e-9")),
             ("warning:", "3e+10 ticks", "of memory"), (0,)),
        Case("run --set plant.q_u=0.3 beside [initial]", lambda t: cli("run", FIG5, "--out", t / "o", "--set", "plant.q_u=0.3",
             "--stop-time", "0.2"), ("also sets", "--set initial.q_u=0.3", "remove the [initial] table"), (2,),
             intact=lambda t: f"{t / 'o'} was written" if (t / "o").exists() else None),
        Case("check [initial] q_u = nan", lambda t: cli("check", system_with(t, q_u="q_u = nan")),
             ("[initial] q_u = nan", "finite number")),
        Case("status on a truncated run.json", _damaged_run_json("{\"status\": \"compl", "status"),
             ("run.json is not valid JSON", "--overwrite")),
        Case("status on a run.json that is a JSON list", _damaged_run_json("[1, 2]", "status"),
             ("run.json holds a JSON list", "--overwrite")),
        Case("--overwrite into a folder whose run.json is a JSON list", _damaged_run_json("[1, 2]", "overwrite"),
             ("completed: 100 steps",), (0,)),
        Case("run on a full disk (csv)", _run_full_disk("csv"), ("disk full:", "trace.csv holds", "rows, up to t=",
             "Free some space"), intact=_lost_note),
        Case("run --trace parquet on a full disk", _run_full_disk("parquet"), ("disk full:", "Free some space"),
             intact=_lost_note, never=("trace.csv",)),
        Case("run --overwrite on a full disk", _run_full_disk("csv", overwrite=True), ("disk full:", "Free some space"),
             intact=_lost_note),
        *[Case(f"run --trace none, then {sig.name}", _trace_none_interrupted(sig), (f"interrupted by {sig.name}",
               "partial results in"), (128 + sig,), intact=_listed_files_exist, never=("trace.csv",))
          for sig in (signal.SIGTERM, signal.SIGINT)],
        Case("status on a folder holding a run and a study", _mixed_status, ("holds both a run (run.json, trace.csv) and a "
             "batch study (journal.jsonl)", "into a folder of their own"), FOLDER, intact=_unchanged_since_act("mixed")),
        Case("check an FMU whose fmiVersion is edited to 3.0", _fmi_version_edited, ("does not follow the FMI 3.0 schema "
             "it declares", "export it again"), (2,)),
    ]


def _mixed_status(tmp: Path) -> Seen:
    """A run's files and a journal in one folder, as a pysim before the folder kinds could leave."""
    run = a_run(tmp)
    mixed = tmp / "mixed"
    mixed.mkdir()
    for name in ("run.json", "trace.csv"):
        shutil.copy(run / name, mixed)
    write(mixed / "journal.jsonl", '{"journal": 1, "study": "x"}\n')
    (tmp / "before.json").write_text(json.dumps({k: v.hex() for k, v in snapshot(mixed).items()}))
    return cli("status", mixed)


def _fmi_version_edited(tmp: Path) -> Seen:
    from tests.c_fmus import rewrite_fmu

    def edit(member: str, data: bytes) -> bytes:
        return data.replace(b'fmiVersion="2.0"', b'fmiVersion="3.0"') if member == "modelDescription.xml" else data

    fake = rewrite_fmu(Path(ENV["PYSIM_FMU_DIR"]) / "Acrobot.fmu", tmp / "Fake3.fmu", edit)
    text = FIG5.read_text().replace("${FMU_DIR}/Acrobot.fmu", str(fake)).replace("${FMU_DIR}", ENV["PYSIM_FMU_DIR"])
    return cli("check", write(tmp / "system.toml", text))


def _comment_edit(tmp: Path) -> Seen:
    study, out = a_study(tmp)
    study.write_text(study.read_text().replace("# a small Monte Carlo of Fig. 5", "# reworded\n\n# and longer"))
    return cli("batch", study, "--out", out, "--resume", "--workers", "1")


# ----------------------------------------------------------------------------- judging
def judge(case: Case, seen: Seen, lost: str | None) -> tuple[str, str]:
    """(verdict, why) by the rules of the module docstring."""
    if lost:
        return "lost", lost
    why = []
    if seen.code not in case.codes:
        why.append(f"exit/exception {seen.code!r}, expected {' or '.join(map(str, case.codes))}")
    if "Traceback" in seen.text:
        why.append("a traceback")
    why += [f"does not say {p!r}" for p in case.says if p not in seen.text]
    why += [f"says {p!r}" for p in case.never if p in seen.text]
    if sum(line.startswith("error:") for line in seen.text.splitlines()) > 1:
        why.append("more than one error paragraph")
    return ("unclear", "; ".join(why)) if why else ("clear", "")


def main(selected: list[str] | None = None) -> Counter:
    counts: Counter = Counter()
    for case in cases():
        if selected and not any(s in case.name for s in selected):
            continue
        with tempfile.TemporaryDirectory(prefix="battery-") as tmp_name:
            tmp = Path(tmp_name)
            try:
                seen = case.act(tmp)
                lost = case.intact(tmp) if case.intact else None
                verdict, why = judge(case, seen, lost)
            except Skip as exc:
                verdict, why, seen = "skipped", str(exc), Seen(0, "")
            except Exception as exc:  # the battery's own set-up failing is a finding, not a pass
                verdict, why, seen = "unclear", f"the case itself raised {type(exc).__name__}: {exc}", Seen(0, "")
        counts[verdict] += 1
        first = next((ln for ln in seen.text.splitlines() if ln.strip() and "%|" not in ln), "")
        print(f"{verdict:8s} {case.name}: {why or first[:150]}", flush=True)
    for base in _templates.values():
        shutil.rmtree(base, ignore_errors=True)
    _templates.clear()
    print(f"\nclear {counts['clear']} / unclear {counts['unclear']} / lost {counts['lost']}"
          + (f" (skipped {counts['skipped']})" if counts["skipped"] else ""), flush=True)
    return counts


if __name__ == "__main__":
    totals = main(sys.argv[1:])
    sys.exit(1 if totals["unclear"] or totals["lost"] else 0)
