"""What is recorded and analysed: ``[recording] signals`` (or, by default, every numeric output
and input of the stepped components and every block output), and ``[analysis]``, a
post-processor reading recorded signals by its own role names (its signals are recorded too)."""

from __future__ import annotations

from typing import Any

from pysim.cosim.component import NUMERIC_TYPES
from pysim.cosim.load.context import Context, array_hint
from pysim.cosim.plugins import kwargs_problems, listing
from pysim.cosim.spec import AnalysisSpec, Endpoint


def _signal(ctx: Context, text: Any, where: str) -> Endpoint | None:
    """A recordable ``"component.variable"`` (a numeric input, output or local), or a problem noted."""
    ref = ctx.component_ref(text, where, "signals are")
    if ref is None:
        return None
    comp, name, spec = ref
    var = spec.variables.get(spec.resolve(name))
    if var is None or var.type not in NUMERIC_TYPES or var.causality not in ("input", "output", "local"):
        recordable = [spec.role_of(v.name) for v in spec.variables.values()
                      if v.type in NUMERIC_TYPES and v.causality in ("input", "output")]
        why = f"is a {var.type}, which cannot be recorded" if var is not None and var.type not in NUMERIC_TYPES else (
            f"is a {var.causality}, not a signal" if var is not None and var.type in NUMERIC_TYPES
            else "does not exist" + array_hint(spec.variables, spec.resolve(name)))
        ctx.problems.append(f"{where}: '{comp}.{name}' {why}; signals of '{comp}': {listing(recordable)}")
        return None
    return Endpoint(comp, name, var.name)


def recorded(ctx: Context) -> list[Endpoint]:
    """The signals ``[recording]`` names, or by default every numeric output and input of each
    stepped component (outputs first) and every block output, in the components' order."""
    rec_table = ctx.data.get("recording", {})
    if not isinstance(rec_table, dict) or set(rec_table) - {"signals"}:
        ctx.problems.append("[recording] may only contain signals = [\"component.variable\", ...]")
        rec_table = {}
    recording: list[Endpoint] = []
    if "signals" in rec_table:
        for s in rec_table["signals"]:
            ep = _signal(ctx, s, "[recording]")
            if ep is not None:
                recording.append(ep)
    else:
        for comp, spec in ctx.stepped.items():  # the components' order: stepped ones first (Context)
            for causality in ("output", "input"):
                recording += [Endpoint(comp, spec.role_of(v.name), v.name) for v in spec.variables.values()
                              if v.causality == causality and v.type in NUMERIC_TYPES]
        for comp, spec in ctx.blocks.items():
            recording += [Endpoint(comp, p, p) for p in spec.outputs]
    return recording


def analysis(ctx: Context, table: Any, recording: list[Endpoint]) -> AnalysisSpec | None:
    """``[analysis]`` checked against what its processor reads; the signals it reads are added to
    ``recording`` if missing; its plant (the stepped component it describes) is the one named,
    else the first stepped component among its signals."""
    found = ctx.plugin(table, "analysis", "processor", "signals = { role = \"component.variable\" }",
                       "the plant package's post-processor")
    if found is None:
        return None
    target, cls = found
    raw = table.get("signals", {})
    if not isinstance(raw, dict):
        ctx.problems.append("[analysis] signals must be a table role = \"component.variable\"")
        return None
    required = tuple(getattr(cls, "signals_required", ()))
    allowed = set(required) | set(getattr(cls, "signals_optional", ()))
    unknown = sorted(set(raw) - allowed)
    if unknown:
        ctx.problems.append(f"[analysis] signals: unknown {unknown}; {target} reads: {listing(allowed)}")
    missing = [k for k in required if k not in raw]
    if missing:
        ctx.problems.append(f"[analysis] signals misses {missing}; {target} needs {list(required)}")
    signals: dict[str, Endpoint] = {}
    for key, value in raw.items():
        ep = _signal(ctx, value, f"[analysis] signals.{key}")
        if ep is not None:
            signals[key] = ep
    plant = table.get("plant")
    if plant is not None and plant not in ctx.stepped:
        ctx.problems.append(f"[analysis] plant = {plant!r} must name an FMU or Python component: {listing(ctx.stepped)}")
        plant = None
    if plant is None:
        plant = next((ep.component for ep in signals.values() if ep.component in ctx.stepped), None)
    settings = {k: v for k, v in table.items() if k not in ("processor", "signals", "plant")}
    bad = kwargs_problems(cls, settings)
    if bad:
        ctx.problems += [f"[analysis] ({target}): {p}" for p in bad]
    labels = {ep.label for ep in recording}
    for ep in signals.values():
        if ep.label not in labels:
            recording.append(ep)
            labels.add(ep.label)
    return AnalysisSpec(target, cls, signals, plant, settings)
