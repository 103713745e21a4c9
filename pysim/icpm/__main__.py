"""``python -m pysim.icpm linearize SCENARIO --out FILE.json``."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

app = typer.Typer(add_completion=False, help="The VHC/ICPM method: linearize a scenario's Poincare map.")


@app.callback()
def _root() -> None:
    """Subcommands of the ICPM method."""


@app.command()
def linearize(
    scenario: Path,
    out: Path = typer.Option(..., "--out", help="JSON file for A, B, K, eigenvalues"),
    step: float = typer.Option(None, "--step", help="communication step instead of the scenario's [s]"),
    eps: list[float] = typer.Option(None, "--eps", help="finite-difference eps (repeat) instead of the block's fd_eps"),
) -> None:
    """Finite-difference A and B of the Poincare map around z* by co-simulation, then the LQR gain K."""
    from pysim.cosim.system import SystemFileError

    from .linearize import LinearizeError, report, write
    from .linearize import linearize as run

    try:
        res = run(scenario, step=step, eps=eps or None)
    except (LinearizeError, SystemFileError, FileNotFoundError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from exc
    typer.echo(report(res))
    write(res, out)
    typer.echo(f"-> {out}")


if __name__ == "__main__":
    app(sys.argv[1:])
