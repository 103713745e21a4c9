"""The resolved description: the system as loaded (overrides applied, paths absolute, the
recording spelled out), re-loadable as is: a run folder's system file, a batch case's, the SSP
export's source, and what pysim.load rebuilds with overrides."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pysim.cosim.load import block, fmu, python_class
from pysim.cosim.load.context import Context
from pysim.cosim.spec import AnalysisSpec, BlockSpec, ClassSpec, Endpoint, FMUSpec, InitialSpec

#: Each kind's loader writes its own table back.
ENTRIES: dict[type, Callable[[Any, dict[str, Any]], dict[str, Any]]] = {
    FMUSpec: fmu.resolved_entry, ClassSpec: python_class.resolved_entry, BlockSpec: block.resolved_entry}


def resolved(ctx: Context, h: float, t_end: float, order: list[str], recording: list[Endpoint],
             analysis: AnalysisSpec | None, initial: InitialSpec | None) -> dict[str, Any]:
    """The tables of a system file that loads to the same system."""
    comps = {name: ENTRIES[type(spec)](spec, ctx.data["components"][name]) for name, spec in ctx.components.items()}
    out: dict[str, Any] = {
        "order": list(order),
        "simulation": {"step": h, "stop_time": t_end},
        "components": comps,
        "recording": {"signals": [ep.label for ep in recording]},
    }
    if initial is not None:
        out["initial"] = {"provider": initial.target, "component": initial.component, **initial.settings}
    if analysis is not None:
        out["analysis"] = {"processor": analysis.target,
                           "signals": {k: v.label for k, v in analysis.signals.items()},
                           **({"plant": analysis.plant} if analysis.plant else {}), **analysis.settings}
    conns = []
    for item in ctx.data.get("connections", []):
        c = {"from": item["from"], "to": item["to"]}
        if item.get("delay"):
            c["delay"] = int(item["delay"])
        if item.get("convert"):
            c["convert"] = True
        conns.append(c)
    if conns:
        out["connections"] = conns
    return out
