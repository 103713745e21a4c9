"""`python -m fmus build`: export the Modelica package's models as FMI 2.0 and/or 3.0 FMUs (Co-Simulation + Model Exchange)."""

from __future__ import annotations

from pathlib import Path

import typer

from .build import OUT_DIR, PACKAGE_DIR, BuildError, build
from .cache import build_if_stale, source_hash
from .frontend import ModelicaError, model_classes, parse_package

app = typer.Typer(add_completion=False, help="Build FMUs from the project's Modelica package.")


@app.command("build")
def build_cmd(
    models: list[str] | None = typer.Argument(None, help="Model names (default: every model of the package)."),
    out: Path = typer.Option(OUT_DIR, "--out", help="Folder for the .fmu files."),
    package: Path = typer.Option(PACKAGE_DIR, "--package", help="Modelica package folder (package.mo inside)."),
    fmi: str = typer.Option("2", "--fmi", help="FMI versions, comma-separated: 2 (<out>/<Model>.fmu), "
                            "3 (<out>/fmi3/<Model>.fmu), or 2,3."),
    if_stale: bool = typer.Option(False, "--if-stale", help="Build nothing if --out holds a complete build of the same "
                                  "sources, exporter and tools (a hash in its .source-hash)."),
) -> None:
    """Export models to FMUs (pymoca front end, CasADi C code, the shared FMI 2.0 and 3.0 layers)."""
    try:
        results = (build_if_stale(models or None, out, package, fmi_versions=fmi) if if_stale
                   else build(models or None, out, package, fmi))
    except (ModelicaError, BuildError) as err:
        typer.secho(f"error: {err}", fg=typer.colors.RED, err=True)
        raise typer.Exit(2) from err
    if if_stale and not results:
        typer.echo(f"FMUs in {out} are up to date (source hash {source_hash(package)[:12]})")
    for r in results:
        typer.echo(f"{r.model:<24} FMI {r.fmi_version}.0  {r.path}  ({r.seconds:.2f} s)")


@app.command("list")
def list_cmd(package: Path = typer.Option(PACKAGE_DIR, "--package", help="Modelica package folder.")) -> None:
    """List the models the package provides."""
    try:
        tree = parse_package(package)
    except ModelicaError as err:
        typer.secho(f"error: {err}", fg=typer.colors.RED, err=True)
        raise typer.Exit(2) from err
    for name in model_classes(tree, package.name):
        typer.echo(name)


if __name__ == "__main__":
    app()
