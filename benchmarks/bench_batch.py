"""Batch throughput, side by side with what a user would otherwise do, in one run.

Cases, all on Fig. 5's closed loop (Acrobot FMU + VNHC controller, 30 s at 2 ms,
no traces), the initial states drawn as in the Fig. 6 study:

  (a) ``pysim batch``, 1 worker: runs/s
  (b) ``pysim batch``, 2 workers: runs/s and the scaling factor b/a
  (c) the first 50 of the same runs as 50 ``python -m pysim run`` CLI calls (the baseline a
      user would script; with its plots and CSV, and with --no-plots)
  (d) the same 50 runs through ``fmpy.simulate_fmu`` in a loop over the start values, with
      the VNHC controller as the ``step_finished`` callback: it reads the states from the
      FMU instance after each step and sets the torque for the next one (fmpy's ``input``
      cannot do it: it is a precomputed table, so it can only play an open loop).  One FMU
      instance is reused (``fmu_instance`` + ``reset()``).
  (e) with --full: 1000 runs on 2 workers, the target (<= 60 s), and the workers' memory
      (RSS after start-up and after their last run).
  (f) with --fig6 N: the Fig. 6 study as it is (50 s per run, 2 workers, the controller as a native
      block: controller.generated = true) beside the same study with the Python controller, N runs
      each, in the same run of this script; the two results tables compared bit for bit; and the
      per-run cost outside the loop, measured in this process on 30 of the runs: loading the case,
      the rest of pysim.simulate in its parts (PARTS: set-up = instantiation, layout, initialization;
      stops = the master between the loop's stretches; end = freeing and the trace's join; summary =
      the [analysis] processor; other = the row and the result), and the parent's share (journal,
      result transfer: the batch's wall beyond its workers' run time).

The Fig. 5 study (a)-(e) is derived from studies/fig6_monte_carlo.toml, so it uses native blocks too,
but with Fig. 5's own integrator (RK4 at 0.5 ms), so that its onsets can be compared with the CLI's.

Run: ``python benchmarks/bench_batch.py [--runs 200] [--full] [--cli-runs 50] [--fmpy-runs 50]``.
Timings on a shared 2-core machine are noisy; the numbers of one run are printed as measured.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Annotated

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

import numpy as np
import pyarrow.parquet as pq
import typer

from benchmarks.call_timer import timed_calls
from pysim.batch.command import run_batch

REPO = Path(__file__).resolve().parent.parent

STUDY = REPO / "studies" / "fig6_monte_carlo.toml"
FIG5 = REPO / "scenarios" / "fig5_injection.toml"
STOP = 30.0


def fig5_study(folder: Path) -> Path:
    """The Fig. 6 study with Fig. 5's exact 30 s."""
    text = STUDY.read_text().replace('system = "../scenarios/fig5_injection.toml"', f'system = "{FIG5}"')
    assert "stop_time = 50.0" in text, "the Fig. 6 study's stop_time moved; update the benchmark"
    text = text.replace("stop_time = 50.0", f"stop_time = {STOP}", 1)
    for line in ('"plant.integrator_order" = 6.0\n', '"plant.max_internal_step" = 0.002\n'):  # Fig. 5's RK4, as the CLI runs
        assert line in text, "the Fig. 6 study's integrator moved; update the benchmark"
        text = text.replace(line, "")
    path = folder / "bench_study.toml"
    path.write_text(text)
    return path


def batch(study: Path, out: Path, runs: int, workers: int) -> tuple[float, dict, list[dict]]:
    t0 = time.perf_counter()
    outcome = run_batch(study, out, workers=workers, runs=runs, progress=False, report=False)
    wall = time.perf_counter() - t0
    assert outcome.exit_code in (0, 1), outcome.message
    info = json.loads((out / "study.json").read_text())
    return wall, info, pq.read_table(out / "results.parquet").to_pylist()


def cli_runs(rows: list[dict], folder: Path, plots: bool) -> tuple[float, list[float | None]]:
    onsets = []
    t0 = time.perf_counter()
    for r in rows:
        out = folder / f"cli-{r['run']}"
        cmd = [sys.executable, "-m", "pysim", "run", str(FIG5), "--out", str(out), "--stop-time", str(STOP),
               "--set", f"initial.q_u={r['initial.q_u']!r}", "--set", f"initial.p_u={r['initial.p_u']!r}"]
        subprocess.run(cmd + ([] if plots else ["--no-plots"]), check=True, capture_output=True,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
        onsets.append(json.loads((out / "summary.json").read_text())["rotation_onset_s"])
    return time.perf_counter() - t0, onsets


def fmpy_runs(rows: list[dict]) -> tuple[float, list[float | None]]:
    """(d) in the module docstring."""
    import fmpy
    from fmpy import instantiate_fmu, read_model_description, simulate_fmu

    from pysim.acrobot.dynamics import DYNAMIC_ROLES
    from pysim.acrobot.manifold import on_manifold
    from pysim.acrobot.summary import summarize
    from pysim.acrobot.vnhc import VNHCController
    from pysim.cosim.system import default_fmu_dir

    path = str(default_fmu_dir() / "Acrobot.fmu")
    md = read_model_description(path)
    unzip = fmpy.extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    defaults = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter" and v.start}
    model = {k: defaults[k] for k in DYNAMIC_ROLES}
    fmu = instantiate_fmu(unzip, md, fmi_type="CoSimulation")
    states = [vr[n] for n in ("q_u", "q_a", "dq_u", "dq_a")]
    tau_vr = [vr["tau"]]
    onsets = []
    t0 = time.perf_counter()
    for i, r in enumerate(rows):
        start = on_manifold(model, r["initial.q_u"], r["initial.p_u"], 10.0)
        ctrl = VNHCController(model=model, mode="torque")
        u = np.array([start["q_u"], start["q_a"], start["dq_u"], start["dq_a"], 10.0])
        y = np.zeros(len(ctrl.outputs))
        ctrl.reset(0.0, u)
        ctrl.step(0.0, u, y)  # the torque for [0, h], as the master sets it before the first step

        def step_finished(t: float, recorder, ctrl=ctrl, u=u, y=y) -> bool:
            u[:4] = fmu.getReal(states)
            ctrl.step(t, u, y)
            fmu.setReal(tau_vr, [float(y[0])])
            return True

        if i:
            fmu.reset()
        res = simulate_fmu(path, model_description=md, fmu_instance=fmu, start_time=0.0, stop_time=STOP,
                           step_size=0.002, output_interval=0.002, start_values={**start, "tau": float(y[0])},
                           output=["q_u", "q_a", "p_u", "tau"], step_finished=step_finished, terminate=True)
        s = summarize(res["time"], res["q_u"], res["q_a"], res["p_u"], res["tau"], model)
        onsets.append(s["rotation_onset_s"])
    wall = time.perf_counter() - t0
    fmu.freeInstance()
    return wall, onsets


def fig6_variant(folder: Path, generated: bool) -> Path:
    """The Fig. 6 study as it is (generated = True) or with the Python controller."""
    key = '"controller.generated" = true'
    text = STUDY.read_text().replace('system = "../scenarios/', f'system = "{REPO}/scenarios/')
    assert key in text, "the Fig. 6 study no longer sets controller.generated; update the benchmark"
    path = folder / f"fig6-{'native' if generated else 'python'}.toml"
    path.write_text(text.replace(key, f'"controller.generated" = {str(generated).lower()}'))
    return path


PARTS = {  # (f)'s parts of a run outside its loop: (module, object, attribute) timed around each call
    "load": ("pysim.batch.case", "CaseRunner", "_load"),  # the case's system from the loaded base
    "set-up": ("pysim.simulation", "Simulation", "__init__"),  # instantiate, lay out, initialize, row 0
    "stops": ("pysim.cosim.master", "Master", "advance"),  # the master between stretches (minus the loop)
    "end": ("pysim.cosim.master", "Master", "finish"),  # free the components, join the trace's chunks
    "summary": ("pysim.api", None, "_summary"),  # the [analysis] processor over the trace
}


def outside_the_loop(study: Path, n: int) -> dict[str, float]:
    """Median ms per run of: the whole run, its loop and the PARTS of the rest (see (f) in the
    module docstring); "other" is what none of them holds (the row, the result).  The process is
    set up as a batch worker sets up its own (keep_freed_memory)."""
    import importlib

    from pysim.batch.case import CaseRunner
    from pysim.batch.child import keep_freed_memory
    from pysim.batch.command import prepare
    from pysim.cosim import native

    keep_freed_memory()
    prep = prepare(study, runs=n + 3)
    runner = CaseRunner(prep.study)
    runner.probe()
    targets = [("loop", native.NativeSchedule, "advance")]
    for key, (module, cls, attr) in PARTS.items():
        mod = importlib.import_module(module)
        targets.append((key, getattr(mod, cls) if cls else mod, attr))
    parts: dict[str, list[float]] = {k: [] for k in ("run", "loop", *PARTS, "other")}
    with timed_calls(targets) as spent:
        for case in prep.cases:
            spent.clear()
            parts["run"].append(runner.run(case)[0]["wall_s"])
            spent["stops"] = spent.get("stops", 0.0) - spent.get("loop", 0.0)
            for key in ("loop", *PARTS):
                parts[key].append(spent.get(key, 0.0))
            parts["other"].append(parts["run"][-1] - sum(spent.values()))
    skip = 3  # the first runs warm the caches
    return {k: 1e3 * float(np.median(v[skip:])) for k, v in parts.items()}


def fig6(folder: Path, runs: int) -> None:
    """(f) in the module docstring."""
    print(f"(f) the Fig. 6 study, {runs} runs of 50 s, 2 workers: native blocks (as the study is) and Python blocks")
    out, tables = {}, {}
    batch(fig6_variant(folder, True), folder / "fig6-warm-up", 2, 2)  # the parent's first batch imports and reads more
    for generated in (True, False):
        wall, info, rows = batch(fig6_variant(folder, generated), folder / f"fig6-{generated}", runs, 2)
        tables[generated] = [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
        in_runs = sum(r["wall_s"] for r in rows)
        out[generated] = (wall, info, in_runs)
        name = "native blocks" if generated else "Python blocks"
        print(f"    {name:13s}: {wall:6.2f} s = {runs / wall:6.2f} runs/s; statuses {info['totals']}; "
              f"outside the workers' runs (start-up, journal, transfer) {wall - in_runs / 2:.2f} s")
    print(f"    native / Python: {out[True][0] / out[False][0]:.2f}x the wall; results tables equal bit for bit: "
          f"{tables[True] == tables[False]}")
    for generated in (True, False):
        ms = outside_the_loop(fig6_variant(folder, generated), 30)
        name = "native blocks" if generated else "Python blocks"
        print(f"    per run, {name:13s} (1 process, ms, median): whole {ms['run']:.1f}, loop {ms['loop']:.1f}, "
              f"outside the loop {ms['run'] - ms['loop']:.1f} (of which loading the case {ms['load']:.1f})")
        print("        outside the loop, each part's median: " +
              ", ".join(f"{k} {ms[k]:.2f}" for k in (*PARTS, "other")))


def max_diff(a: list[float | None], b: list[float | None]) -> str:
    pairs = list(zip(a, b, strict=True))
    if any((x is None) != (y is None) for x, y in pairs):
        return "differ in which runs rotate"
    d = [abs(x - y) for x, y in pairs if x is not None]
    return "bit-identical" if max(d, default=0.0) == 0.0 else f"max |d onset| = {max(d):.3g} s"


def main(runs: Annotated[int, typer.Option(help="Runs for the 1- and 2-worker cases.")] = 200,
         full: Annotated[bool, typer.Option(help="Also 1000 runs on 2 workers (the <= 60 s target).")] = False,
         cli_runs_n: Annotated[int, typer.Option("--cli-runs", help="CLI calls for the baseline (0: skip).")] = 50,
         fmpy_runs_n: Annotated[int, typer.Option("--fmpy-runs", help="fmpy.simulate_fmu runs (0: skip).")] = 50,
         fig6_runs: Annotated[int, typer.Option("--fig6", help="Runs of case (f), the Fig. 6 study (0: skip; "
                                                               "the study has 1000).")] = 0) -> None:
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        folder = Path(tmp)
        if fig6_runs:  # on its own: it is the long one
            fig6(folder, fig6_runs)
            return
        study = fig5_study(folder)
        print(f"Fig. 5 closed loop, {STOP:g} s simulated per run at 2 ms, no traces; machine: {os.cpu_count()} cores "
              "(shared: numbers are noisy)")
        w1, info1, rows = batch(study, folder / "w1", runs, 1)
        w2, info2, rows2 = batch(study, folder / "w2", runs, 2)
        same = [{k: v for k, v in r.items() if k != "wall_s"} for r in rows] == \
               [{k: v for k, v in r.items() if k != "wall_s"} for r in rows2]
        per_run = np.median([r["wall_s"] for r in rows])
        print(f"(a) batch, 1 worker : {runs} runs in {w1:6.2f} s = {runs / w1:6.2f} runs/s "
              f"(median {1e3 * per_run:.1f} ms per run in the worker)")
        print(f"(b) batch, 2 workers: {runs} runs in {w2:6.2f} s = {runs / w2:6.2f} runs/s; scaling {w1 / w2:.2f}x "
              f"(target >= 1.8x); tables equal: {same}")
        base = rows[:max(cli_runs_n, fmpy_runs_n)]
        ours = [r["rotation_onset_s"] for r in base]
        if cli_runs_n:
            wc, onc = cli_runs(base[:cli_runs_n], folder, plots=True)
            print(f"(c) {cli_runs_n} CLI calls with plots : {wc:6.2f} s = {cli_runs_n / wc:6.2f} runs/s; "
                  f"batch (2 workers) is {(cli_runs_n / wc) and (runs / w2) / (cli_runs_n / wc):.1f}x faster; "
                  f"onsets {max_diff(onc, ours[:cli_runs_n])}")
            wn, onn = cli_runs(base[:cli_runs_n], folder / "np", plots=False)
            print(f"    {cli_runs_n} CLI calls --no-plots: {wn:6.2f} s = {cli_runs_n / wn:6.2f} runs/s; "
                  f"onsets {max_diff(onn, ours[:cli_runs_n])}")
        if fmpy_runs_n:
            wf, onf = fmpy_runs(base[:fmpy_runs_n])
            print(f"(d) fmpy.simulate_fmu loop, controller as step_finished: {fmpy_runs_n} runs in {wf:6.2f} s = "
                  f"{fmpy_runs_n / wf:6.2f} runs/s (1 process); onsets vs batch: {max_diff(onf, ours[:fmpy_runs_n])}")
        mem = info1["environment"]["memory"]
        print(f"    worker RSS, 1 worker over {runs} runs: {mem['rss_mb_first']} -> {mem['rss_mb_last']} MB")
        for label, info in (("1 worker", info1), ("2 workers", info2)):
            m = info["environment"]["memory"]
            cpu = sum(m["cpu_s_in_runs"]) / max(1, sum(m["runs_per_worker"]))
            print(f"    CPU time per run, {label}: {1e3 * cpu:.1f} ms (what 2 free cores would give: "
                  f"{2 / cpu:.1f} runs/s, 1000 runs in {500 * cpu:.0f} s)")
        if full:
            wfull, infof, rowsf = batch(study, folder / "full", 1000, 2)
            mem = infof["environment"]["memory"]
            print(f"(e) 1000 runs, 2 workers: {wfull:6.2f} s = {1000 / wfull:6.2f} runs/s (target <= 60 s: "
                  f"{'met' if wfull <= 60 else 'NOT met'}); statuses {infof['totals']}")
            print(f"    worker RSS after start-up -> after the last run: {mem['rss_mb_first']} -> {mem['rss_mb_last']} MB; "
                  f"CPU per run {1e3 * sum(mem['cpu_s_in_runs']) / 1000:.1f} ms")
            print(f"    RSS every 100 runs (MB): {mem['rss_mb_every_100_runs']}")
            onset = [r["rotation_onset_s"] for r in rowsf if r["rotation_onset_s"] is not None]
            print(f"    onset min/median/max {min(onset):.2f}/{np.median(onset):.2f}/{max(onset):.2f} s, "
                  f"{len(onset)} of 1000 rotated within {STOP:g} s")


if __name__ == "__main__":
    typer.run(main)
