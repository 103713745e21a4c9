"""Command line: ``python -m pysim run|check|status|batch|export-ssp``.

Why a thin layer: everything a run does lives in :mod:`pysim.api` (load, simulate, the run
folder); the CLI only adds what a person at a terminal needs: string overrides, a progress
bar, readable errors and meaningful exit codes (0 ok, 1 run failed or the output folder cannot
take it, 2 invalid system description, 128 + signal number when interrupted: 130 Ctrl-C,
143 SIGTERM, 129 SIGHUP).  Messages are printed without terminal markup, so a table name such
as ``[simulation]`` survives.
"""

from __future__ import annotations

import json
import signal
import sys
import time
import traceback
from pathlib import Path
from typing import Annotated, Any, Literal

import typer

from pysim.api import load, simulate
from pysim.cosim.component import optional
from pysim.cosim.errors import RunFolderError, RunInterrupted, SystemFileError
from pysim.cosim.folder_kind import MIXED, STUDY, folder_kind, mixed_problem
from pysim.cosim.run_folder import folder_status
from pysim.cosim.spec import ClassSpec, SystemDescription
from pysim.cosim.system import parse_override

app = typer.Typer(
    name="pysim",
    help="Fixed-step FMI 2.0 co-simulation of FMUs, Python blocks and devices.\n\n"
    "A run is described by a system TOML file (components, connections; see docs/system-format.md) or an SSP "
    "(.ssp archive or folder; docs/ssp.md).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def say(text: str) -> None:
    """A line to stdout, as written: plain print, not rich (whose import was 30 ms of a run)."""
    print(text, flush=True)


def tell(text: str) -> None:
    """A line to stderr, as written (no markup: ``[simulation]`` survives)."""
    print(text, file=sys.stderr, flush=True)

EXIT_FAILED, EXIT_INVALID = 1, 2
TraceFormat = Literal["csv", "parquet", "none"]
PROGRESS_MIN_TICKS = 2500  # ~5 s of simulated time at 2 ms: below that a bar is just noise

ScenarioArg = Annotated[Path, typer.Argument(help="System description (TOML, or an SSP: .ssp archive, its folder), "
                                             "e.g. scenarios/fig5_injection.toml.")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", "-s", help="Override before validation, e.g. --set plant.b_u=0.001 (repeatable; "
                 "values are TOML literals: 0.1, true, \"text\").")]
FmuOpt = Annotated[
    list[str] | None,
    typer.Option("--fmu", help="Put another FMU in a component's place, e.g. --fmu plant=my_acrobot.fmu "
                 "(map differing variable names with roles in the system file).", metavar="COMPONENT=PATH")]
StopOpt = Annotated[float | None, typer.Option("--stop-time", help="Override the stop_time of the simulation table (s).")]
StepOpt = Annotated[float | None, typer.Option("--step", help="Override the step of the simulation table (s).")]
DebugOpt = Annotated[bool, typer.Option("--debug", help="Show Python tracebacks of unexpected errors.")]


def _error(text: str) -> None:
    tell("error: " + text)


def _overrides(set_: list[str] | None, fmu: list[str] | None) -> dict[str, Any]:
    """--fmu plant=path and --set a.b=v as one typed overrides dict (paths relative to the shell)."""
    result: dict[str, Any] = {}
    for item in fmu or []:
        comp, sep, path = item.partition("=")
        if not sep or not comp or not path:
            _error(f"--fmu {item!r}: write COMPONENT=PATH, e.g. --fmu plant=my_acrobot.fmu")
            raise typer.Exit(EXIT_INVALID)
        result[f"{comp}.fmu"] = str(Path(path).resolve())
    for text in set_ or []:
        try:
            key, value = parse_override(text)
        except SystemFileError as exc:
            _error(str(exc))
            raise typer.Exit(EXIT_INVALID) from None
        result[key] = value
    return result


def _load(scenario: Path, set_: list[str] | None, stop_time: float | None, step: float | None,
          fmu: list[str] | None) -> SystemDescription:
    try:
        system = load(scenario, _overrides(set_, fmu), step=step, stop_time=stop_time)
    except SystemFileError as exc:
        _error(str(exc))
        raise typer.Exit(EXIT_INVALID) from None
    for w in system.warnings:
        tell("warning: " + w)
    return system


@app.command()
def check(scenario: ScenarioArg, set_: SetOpt = None, fmu: FmuOpt = None, stop_time: StopOpt = None,
          step: StepOpt = None) -> None:
    """Load and validate a system description, print its wiring, run nothing (no port is opened)."""
    system = _load(scenario, set_, stop_time, step, fmu)
    say(system.wiring())
    typer.secho("ok", fg="green")


@app.command()
def run(
    scenario: ScenarioArg,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Output folder (created if missing; must not hold "
                                          "another run unless --overwrite).")],
    set_: SetOpt = None,
    fmu: FmuOpt = None,
    stop_time: StopOpt = None,
    step: StepOpt = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the PNG figures.")] = False,
    trace: Annotated[TraceFormat, typer.Option("--trace", help="Trace file: csv (trace.csv), parquet "
                                               "(trace.parquet) or none.", case_sensitive=False)] = "csv",
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace the run already in --out (never one that "
                                            "is still running).")] = False,
    debug: DebugOpt = False,
) -> None:
    """Simulate a system; write trace.csv (or trace.parquet), system.toml, run.json, events.json, summary.json and plots
    into --out."""
    system = _load(scenario, set_, stop_time, step, fmu)
    device_clocked = any(isinstance(spec, ClassSpec) and optional(spec.cls, "clock") == "device"
                         for spec in system.stepped.values())
    bar = _Bar(system.n_ticks, eager=device_clocked) if system.n_ticks >= PROGRESS_MIN_TICKS else None
    try:
        result = simulate(system, out_dir, overwrite=overwrite, plots=not no_plots, title=scenario.stem,
                          progress=bar.update_to if bar else None, trace=trace)
    except RunFolderError as exc:
        if bar:
            bar.close()
        _error(str(exc))
        raise typer.Exit(EXIT_FAILED) from None
    except (KeyboardInterrupt, RunInterrupted) as exc:
        if bar:
            bar.close()
        name = exc.signal_name if isinstance(exc, RunInterrupted) else "SIGINT"
        partial = getattr(exc, "result", None)
        files = ", ".join(partial.files) if partial is not None and partial.files else "run.json"
        tell(f"interrupted by {name}: partial results in {out_dir} ({files})")
        raise typer.Exit(128 + int(getattr(signal, name, signal.SIGINT))) from None
    except Exception:
        if bar:
            bar.close()
        if debug:
            raise
        _error(f"unexpected {traceback.format_exc(limit=0).strip()} (rerun with --debug for the traceback)")
        raise typer.Exit(EXIT_FAILED) from None
    if bar:
        bar.close()
    for w in result.warnings[len(system.warnings):]:
        tell("warning: " + w)
    if result.status != "completed":
        if result.trace_file:
            where = f"{out_dir}/{result.trace_file} holds {result.trace_rows} rows"
            if result.trace_rows:
                where += f", up to t={result.time[result.trace_rows - 1]:.6g} s"
        else:
            where = "no trace file" + (" (--trace none)" if trace == "none" else "")
        tell(f"run failed after {result.ticks} of {system.n_ticks} steps ({where}):")
        tell(result.error or "")
    rtf = result.ticks * system.step / result.wall_time if result.wall_time else float("nan")
    say(f"{result.status}: {result.ticks} steps, {result.wall_time:.3g} s wall, "
        f"{rtf:.1f}x real time -> {out_dir}")
    if result.status != "completed":
        raise typer.Exit(EXIT_FAILED)


@app.command("export-ssp")
def export_ssp(
    scenario: ScenarioArg,
    out: Annotated[Path, typer.Argument(help="The SSP archive to write, e.g. plant.ssp (replaced if it exists).")],
    set_: SetOpt = None,
    fmu: FmuOpt = None,
    stop_time: StopOpt = None,
    step: StepOpt = None,
    strict: Annotated[bool, typer.Option("--strict", help="Refuse (exit 2) when something of the system cannot go "
                                         "into an SSP (Python blocks and their connections).")] = False,
) -> None:
    """Write the FMU part of a system as an SSP 1.0 archive: FMUs, connections, every value set before
    initialization as the parameter set 'initialValues', the step in an annotation (docs/ssp.md)."""
    from pysim.cosim.ssp.writer import export_ssp as write
    from pysim.cosim.ssp.writer import left_out, linear_connections

    system = _load(scenario, set_, stop_time, step, fmu)
    missing = left_out(system)
    if missing and strict:
        _error(f"{scenario}: {len(missing)} part(s) cannot go into an SSP (--strict): " + "; ".join(missing))
        raise typer.Exit(EXIT_INVALID)
    try:
        write(system, out)
    except (OSError, ValueError) as exc:
        _error(f"cannot write {out}: {exc}")
        raise typer.Exit(EXIT_FAILED) from None
    for line in missing:
        tell(f"warning: left out of {out.name}: {line}")
    fmus = system.fmus
    n = len(linear_connections(system)) + sum(1 for c in system.connections if c.src.component in fmus
                                             and c.dst.component in fmus and not c.delay and not c.convert)
    note = f"; {len(missing)} part(s) left out (listed above)" if missing else ""
    say(f"wrote {out}: {len(fmus)} FMU(s), {n} connection(s){note}")


@app.command()
def status(folder: Annotated[Path, typer.Argument(help="A run folder (the --out of a run) or a study folder "
                                                      "(the --out of a batch).")]) -> None:
    """Say what a folder holds: a run (running, completed, failed, interrupted, or crashed: its process died)
    or a batch study (its runs done, failed, crashed, and whether it can be resumed)."""
    if not folder.is_dir():
        _error(f"{folder} " + ("is a file, not a run or study folder" if folder.exists() else "does not exist")
               + "; give the folder a run or a batch wrote (their --out)")
        raise typer.Exit(EXIT_FAILED)
    kind = folder_kind(folder)
    if kind == MIXED:
        _error(f"{folder} {mixed_problem(folder)}")
        raise typer.Exit(EXIT_FAILED)
    if kind == STUDY:
        from pysim.batch.status import study_status

        info = study_status(folder)
        say(json.dumps(info, indent=2))
        raise typer.Exit(0 if info["status"] in ("finished", "running") else EXIT_FAILED)
    info = folder_status(folder)
    if info is None:
        _error(f"{folder} holds no run and no batch study (no run.json, no journal.jsonl); give the --out of a run or a batch")
        raise typer.Exit(EXIT_FAILED)
    keys = ("status", "error", "system", "started", "pid", "host", "ticks_done", "ticks_planned", "trace_file",
            "rows_recorded", "t_last_recorded")
    say(json.dumps({k: info.get(k) for k in keys if k in info}, indent=2))
    if info["status"] not in ("completed", "running"):
        raise typer.Exit(EXIT_FAILED)


@app.command()
def batch(
    study: Annotated[Path, typer.Argument(help="Study file (TOML), e.g. studies/fig6_monte_carlo.toml; see docs/batch.md.")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Output folder: results.parquet, study.json, report.png.")],
    workers: Annotated[int, typer.Option("--workers", "-j", help="Worker processes (local pool, or --dask local).")] = 2,
    dask: Annotated[str | None, typer.Option("--dask", help="'local' or a scheduler address tcp://host:8786.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted batch in --out.")] = False,
    runs: Annotated[int | None, typer.Option("--runs", help="Run only the first N runs of the study.")] = None,
    debug: DebugOpt = False,
) -> None:
    """Run a study of many co-simulations and write results.parquet, study.json and report.png."""
    from pysim.batch.command import main as batch_main

    raise typer.Exit(batch_main(study, out_dir, workers, dask, resume, runs, debug=debug))


class _Bar:
    """A tqdm bar over absolute tick counts (the master reports every N ticks), shown once a run
    has lasted ``DELAY`` seconds of wall time: a run that ends sooner shows no bar and, unless
    ``eager``, never imports tqdm (~15-40 ms of a 0.4-0.9 s CLI run, measured).  ``eager``
    imports it before the run: for a run a device may clock, where an import in the middle of
    the loop is a stall of as much: up to 20 ticks of a 2 ms device clock, the missed-tick limit
    scenarios/hil_virtual.toml sets."""

    DELAY = 1.0

    def __init__(self, total: int, eager: bool = False) -> None:
        self._total = total
        self._start = time.monotonic()
        self._bar: Any = None
        self._done = 0
        if eager:
            import tqdm  # noqa: F401  (update_to's import is then a lookup)

    def update_to(self, k: int, total: int) -> None:
        if self._bar is None:
            if time.monotonic() - self._start < self.DELAY:
                return
            from tqdm import tqdm

            self._bar = tqdm(total=self._total, unit="tick", unit_scale=True, mininterval=0.5,
                             file=sys.stderr, dynamic_ncols=True)
        self._bar.update(k - self._done)
        self._done = k

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def main() -> None:
    app()
