"""Command line: ``python -m pysim run|check|batch``.

Why a thin layer: everything a run does lives in :mod:`pysim.cosim.system` (load +
validate) and :mod:`pysim.cosim.master` (simulate + write trace/run.json); the CLI
only adds what a person at a terminal needs: overrides, a progress bar,
summary.json and the plots, readable errors and meaningful exit codes
(0 ok, 1 run failed, 2 invalid system description, 130 interrupted).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from rich.console import Console

from pysim.cosim.spec import SystemDescription
from pysim.cosim.system import SystemFileError, load_system

app = typer.Typer(
    name="pysim",
    help="Fixed-step FMI 2.0 co-simulation of the acrobot with Python controller blocks.\n\n"
    "A run is described by a system TOML file (FMUs, Python blocks, connections; see docs/system-format.md).",
    no_args_is_help=True,
    add_completion=False,
)
err = Console(stderr=True)
out = Console()

EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 1, 2, 130
PROGRESS_MIN_TICKS = 2500  # ~5 s of simulated time at 2 ms: below that a bar is just noise

ScenarioArg = Annotated[Path, typer.Argument(help="System description (TOML), e.g. scenarios/fig5_injection.toml.")]
SetOpt = Annotated[
    Optional[list[str]],
    typer.Option("--set", "-s", help="Override before validation, e.g. --set plant.b_u=0.001 (repeatable)."),
]
FmuOpt = Annotated[
    Optional[list[str]],
    typer.Option("--fmu", help="Put another FMU in a component's place, e.g. --fmu plant=my_acrobot.fmu "
                 "(map differing variable names with roles in the system file).", metavar="COMPONENT=PATH"),
]
StopOpt = Annotated[Optional[float], typer.Option("--stop-time", help="Override the stop_time of the simulation table (s).")]
StepOpt = Annotated[Optional[float], typer.Option("--step", help="Override the step of the simulation table (s).")]


def _fmu_overrides(fmu: list[str] | None) -> list[str]:
    """--fmu plant=path -> the override "plant.fmu=<absolute path>" (paths relative to the shell's folder)."""
    out = []
    for item in fmu or []:
        comp, sep, path = item.partition("=")
        if not sep or not comp or not path:
            err.print(f"[bold red]error:[/] --fmu {item!r}: write COMPONENT=PATH, e.g. --fmu plant=my_acrobot.fmu")
            raise typer.Exit(EXIT_INVALID)
        out.append(f"{comp}.fmu={json.dumps(str(Path(path).resolve()))}")
    return out


def _load(scenario: Path, set_: list[str] | None, stop_time: float | None, step: float | None,
          fmu: list[str] | None = None) -> SystemDescription:
    try:
        return load_system(scenario, overrides=_fmu_overrides(fmu) + list(set_ or []), step=step, stop_time=stop_time)
    except SystemFileError as exc:
        err.print(f"[bold red]error:[/] {exc}", markup=True, highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_INVALID) from None


@app.command()
def check(scenario: ScenarioArg, set_: SetOpt = None, fmu: FmuOpt = None, stop_time: StopOpt = None,
          step: StepOpt = None) -> None:
    """Load and validate a system description, print its wiring, run nothing."""
    system = _load(scenario, set_, stop_time, step, fmu)
    out.print(system.wiring(), highlight=False)
    out.print("[green]ok[/]")


@app.command()
def run(
    scenario: ScenarioArg,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Output folder (created; files are overwritten).")],
    set_: SetOpt = None,
    fmu: FmuOpt = None,
    stop_time: StopOpt = None,
    step: StepOpt = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the PNG figures.")] = False,
) -> None:
    """Simulate a system and write trace.csv, system.toml, run.json, summary.json and plots into --out."""
    from pysim.cosim.master import Master

    system = _load(scenario, set_, stop_time, step, fmu)
    bar = _progress_bar(system)
    try:
        result = Master(system).run(out_dir, progress=bar.update_to if bar else None,
                                    progress_every=max(1, system.n_ticks // 200))
    except KeyboardInterrupt:
        if bar:
            bar.close()
        err.print(f"[yellow]interrupted[/]: partial results in {out_dir} (trace.csv, run.json)")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    if bar:
        bar.close()
    if result.status != "completed":
        err.print(f"[bold red]run failed[/] after {result.ticks} of {system.n_ticks} steps "
                  f"(trace up to t={result.time[-1] if result.rows else 0:.6g} s in {out_dir}/trace.csv):",
                  highlight=False)
        err.print(result.error, markup=False, highlight=False, soft_wrap=True)
    _write_events(out_dir, result.events)
    if result.rows > 1:
        _post_process(system, result, out_dir, plots=not no_plots, scenario=scenario)
    rtf = result.ticks * system.step / result.wall_time if result.wall_time else float("nan")
    out.print(f"{result.status}: {result.ticks} steps, {result.wall_time:.3g} s wall, "
              f"{rtf:.1f}x real time -> {out_dir}", highlight=False)
    if result.status != "completed":
        raise typer.Exit(EXIT_FAILED)


@app.command()
def batch(
    study: Annotated[Path, typer.Argument(help="Study file (TOML), e.g. studies/fig6_monte_carlo.toml; see docs/batch.md.")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Output folder: results.parquet, study.json, report.png.")],
    workers: Annotated[int, typer.Option("--workers", "-j", help="Worker processes (local pool, or --dask local).")] = 2,
    dask: Annotated[Optional[str], typer.Option("--dask", help="'local' or a scheduler address tcp://host:8786.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted batch in --out.")] = False,
    runs: Annotated[Optional[int], typer.Option("--runs", help="Run only the first N runs of the study.")] = None,
) -> None:
    """Run a study of many co-simulations and write results.parquet, study.json and report.png."""
    from pysim.batch.command import main as batch_main

    raise typer.Exit(batch_main(study, out_dir, workers, dask, resume, runs))


class _Bar:
    """tqdm wrapper that takes absolute tick counts (the master reports every N ticks)."""

    def __init__(self, total: int) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=total, unit="tick", unit_scale=True, delay=1.0, mininterval=0.5,
                         file=sys.stderr, dynamic_ncols=True)
        self._done = 0

    def update_to(self, k: int, total: int) -> None:
        self._bar.update(k - self._done)
        self._done = k

    def close(self) -> None:
        self._bar.close()


def _progress_bar(system: SystemDescription) -> _Bar | None:
    return _Bar(system.n_ticks) if system.n_ticks >= PROGRESS_MIN_TICKS else None


def _write_events(out_dir: Path, events: list[dict]) -> None:
    (out_dir / "events.json").write_text(json.dumps(events, indent=2, default=float) + "\n")


def _post_process(system: SystemDescription, result: Any, out_dir: Path, plots: bool, scenario: Path) -> None:
    """summary.json and figures; a failure here is reported but never hides the trace."""
    title = scenario.stem
    if not system.analysis:
        err.print("no [analysis] table: summary.json and the phase portrait are skipped", markup=False)
        params = None
    else:
        plant = system.analysis_plant
        params = result.model_parameters.get(plant, {}) if plant else {}
        sig = {k: result.signal(ep.label) for k, ep in system.analysis.items()}
        try:
            from pysim.analysis.summary import summarize

            summary = summarize(result.time, sig["q_u"], sig["q_a"], sig["p_u"], sig.get("tau"), params,
                                decisions=result.events)
            summary = {"status": result.status, **summary}
            (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        except Exception as exc:  # physics code missing or choking on a failed run's data
            err.print(f"[yellow]summary.json not written[/]: {type(exc).__name__}: {exc}")
    if not plots:
        return
    try:
        from pysim.analysis.plots import phase_portrait, time_plots

        if system.analysis:
            # regulation target for the desired orbit and hysteresis band: the first block with
            # q_des (oscillation supervisor) or p_des (rotation supervisor) plus delta
            target = next(({k: float(b.parameters[k]) for k in (des, "delta")}
                           for b in system.blocks.values() for des in ("q_des", "p_des")
                           if des in b.parameters and "delta" in b.parameters), None)
            phase_portrait(out_dir / "phase_portrait.png", result.time, result.signal(system.analysis["q_u"].label),
                           result.signal(system.analysis["p_u"].label), params, decisions=result.events,
                           target=target, title=title)
            labels = [ep.label for ep in system.analysis.values()]
        else:
            labels = []
        labels += [ep.label for ep in system.recording
                   if ep.component in system.blocks and ep.name in system.blocks[ep.component].outputs
                   and ep.label not in labels]
        if not labels:
            labels = [ep.label for ep in system.recording]
        # A block output wired straight into the plant (controller.tau -> plant.tau), or equal
        # to a plant output (p_u in torque mode), would only repeat a panel.
        signals: dict[str, Any] = {}
        for lab in labels:
            y = result.signal(lab)
            if not any(y.shape == other.shape and (y == other).all() for other in signals.values()):
                signals[lab] = y
        time_plots(out_dir / "time_plots.png", result.time, dict(list(signals.items())[:8]), title=title)
    except Exception as exc:
        err.print(f"[yellow]plots not written[/]: {type(exc).__name__}: {exc}")


def main() -> None:
    app()
