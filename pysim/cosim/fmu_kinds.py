"""Which component class runs an FMU: the one place that reads an FMU's FMI version and interface.

Why one place: the loader (``pysim.cosim.system``), the master and ``pysim check`` must agree
on what an FMU is and how it runs, and a new kind (FMI 1.0/2.0/3.0 Model Exchange, integrated
by the engine) is then one more branch of :func:`fmu_kind`, not edits across the engine.
Everything that stays unsupported is refused here by name, with what works instead.

Supported: FMI 1.0 Co-Simulation (stand-alone; the Python path), FMI 2.0 and FMI 3.0
Co-Simulation (the native stepping core when built; FMI 3.0 with every type, arrays, Event Mode on
request), and FMI 1.0, 2.0 and 3.0 Model Exchange (integrated by the engine with CVode,
pysim.cosim.fmu_me, fmu3_me and fmu1_me).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy.model_description import ModelDescription

from pysim.cosim.component import Variable

SOLVER_KEYS = ("rtol", "method")  # Model Exchange only: the engine's solver
# the component-table keys read here (beside fmu, parameters, start, roles, starts)
TABLE_KEYS = {"event_mode", "interface", *SOLVER_KEYS}
INTERFACES = {"CoSimulation": "coSimulation", "ModelExchange": "modelExchange"}


class UnsupportedFMU(ValueError):
    """The FMU cannot run in this engine; the message names what and what works instead."""


@dataclass(frozen=True)
class FMUKind:
    """How the engine runs one FMU: its version, its interface, the class and its options."""

    fmi_version: str
    interface: str  # "CoSimulation" or "ModelExchange"
    factory: Callable[..., Any]  # (name, path, model_description, **options) -> component
    interface_of: Callable[[ModelDescription], dict[str, Variable]]
    native: bool  # its per-tick calls can run in the native stepping core
    options: Mapping[str, Any] = field(default_factory=dict)
    details: str = ""

    def create(self, name: str, path: Path, md: ModelDescription) -> Any:
        """A new component instance (nothing loaded yet: ``instantiate()`` does that)."""
        return self.factory(name, path, md, **self.options)

    def describe(self) -> str:
        """One line for ``pysim check``: what the engine will do with this FMU."""
        if self.interface == "ModelExchange":
            return (f"FMI {self.fmi_version} Model Exchange ({self.details}): integrated by the engine, its right-hand "
                    "side called from C (when the native core is built)")
        where = ("stepped in the native core (when built)" if self.native
                 else "stepped on the Python path (the native core runs FMI 2.0 and 3.0 Co-Simulation)")
        extra = f", {self.details}" if self.details else ""
        return f"FMI {self.fmi_version} Co-Simulation: fixed-step co-simulation, {where}{extra}"

def _fmi2_cs(md: ModelDescription, table: Mapping[str, Any]) -> FMUKind:
    from pysim.cosim.fmu_component import FMUComponent, interface_of

    return FMUKind("2.0", "CoSimulation", FMUComponent, interface_of, native=True)


def _fmi1_cs(md: ModelDescription, table: Mapping[str, Any]) -> FMUKind:
    from pysim.cosim.fmu1_component import FMU1Component
    from pysim.cosim.fmu_component import interface_of

    return FMUKind("1.0", "CoSimulation", FMU1Component, interface_of, native=False)


def _no_clocks(md: ModelDescription, fmu: str, interface: str) -> None:
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    if clocks:
        raise UnsupportedFMU(f"{fmu} has clocks ({', '.join(clocks[:5])}): clocked FMI 3.0 {interface} and Scheduled "
                             "Execution are not supported; export it without clocks, or run it with fmpy.simulate_fmu")


def _fmi3_cs(md: ModelDescription, table: Mapping[str, Any], fmu: str) -> FMUKind:
    from pysim.cosim.fmu3_component import FMU3Component, interface_of3

    _no_clocks(md, fmu, "Co-Simulation")
    event_mode = table.get("event_mode", False)
    if not isinstance(event_mode, bool):
        raise UnsupportedFMU(f"event_mode must be true or false, got {event_mode!r}")
    if event_mode and not md.coSimulation.hasEventMode:
        raise UnsupportedFMU(f"event_mode = true, but {fmu} has no Event Mode (hasEventMode is not true in its "
                             "modelDescription.xml); leave event_mode out: the FMU then handles its events in fmi3DoStep")
    details = ("Event Mode after each step that needs it (event_mode = true)" if event_mode
               else "events handled inside fmi3DoStep" + (" (the FMU offers Event Mode: event_mode = true uses it)"
                                                           if md.coSimulation.hasEventMode else ""))
    return FMUKind("3.0", "CoSimulation", FMU3Component, interface_of3, native=True,
                   options={"event_mode": event_mode}, details=details)


def _me(md: ModelDescription, table: Mapping[str, Any], version: str) -> FMUKind:
    from pysim.cosim.fmu_me import DEFAULT_METHOD, DEFAULT_RTOL, METHODS, SOLVER

    rtol, method = table.get("rtol"), table.get("method")
    if rtol is not None:
        if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
            raise UnsupportedFMU(f"rtol must be a number in (0, 1), e.g. 1e-8; got {rtol!r}")
        rtol = float(rtol)
    if method is not None and method not in METHODS:
        raise UnsupportedFMU(f"method = {method!r} is not a CVode method; use one of {', '.join(sorted(METHODS))}")
    solver = SOLVER if method in (None, DEFAULT_METHOD) else f"{SOLVER} {method}"
    details = f"{solver}, rtol {rtol if rtol is not None else DEFAULT_RTOL:g}"
    if version.startswith("3."):
        from pysim.cosim.fmu3_component import interface_of3
        from pysim.cosim.fmu3_me import ModelExchangeFMU3

        factory, interface = ModelExchangeFMU3, interface_of3
    elif version == "1.0":
        from pysim.cosim.fmu1_me import ModelExchangeFMU1
        from pysim.cosim.fmu_component import interface_of

        factory, interface = ModelExchangeFMU1, interface_of
    else:
        from pysim.cosim.fmu_component import interface_of
        from pysim.cosim.fmu_me import ModelExchangeFMU

        factory, interface = ModelExchangeFMU, interface_of
    return FMUKind(version, "ModelExchange", factory, interface, native=False,
                   options={"rtol": rtol, "method": method}, details=details)


def _interface(md: ModelDescription, table: Mapping[str, Any], fmu: str) -> str | None:
    """The interface asked for with ``interface = ...``, else Co-Simulation when the FMU has it
    (its own solver, as its tool tuned it), else Model Exchange; None if it has neither."""
    offered = [k for k, attr in INTERFACES.items() if getattr(md, attr, None) is not None]
    asked = table.get("interface")
    if asked is None:
        return offered[0] if offered else None
    if asked not in INTERFACES:
        raise UnsupportedFMU(f"interface = {asked!r} is not an FMI interface; use one of {', '.join(INTERFACES)} "
                             f"({fmu} offers {', '.join(offered) or 'neither'})")
    if asked not in offered:
        raise UnsupportedFMU(f"{fmu} has no {asked} interface; it offers {', '.join(offered) or 'neither'}")
    return asked


def fmu_kind(md: ModelDescription, table: Mapping[str, Any], fmu: str = "the FMU") -> FMUKind:
    """How to run the FMU described by ``md`` with the component table ``table`` (``fmu``
    names it in messages); raises :class:`UnsupportedFMU` naming what is not supported."""
    version = md.fmiVersion or "?"
    if version not in ("1.0", "2.0") and not version.startswith("3."):
        raise UnsupportedFMU(f"{fmu} is FMI {version}, which the engine does not know; it runs FMI 1.0, 2.0 and 3.0 "
                             "Co-Simulation and Model Exchange FMUs")
    if "event_mode" in table and not version.startswith("3."):
        raise UnsupportedFMU(f"event_mode is an FMI 3.0 Co-Simulation option, and {fmu} is FMI {version}; remove it")
    interface = _interface(md, table, fmu)
    given = [k for k in SOLVER_KEYS if k in table]
    if given and interface == "CoSimulation":
        verb = "set" if len(given) > 1 else "sets"
        raise UnsupportedFMU(f"{' and '.join(given)} {verb} the engine's solver for a Model Exchange FMU; {fmu} runs as "
                             "CoSimulation, which integrates itself (set interface = \"ModelExchange\" to integrate it here)")
    if interface == "ModelExchange":
        if version.startswith("3."):
            _no_clocks(md, fmu, "Model Exchange")
        return _me(md, table, version)
    if version.startswith("3."):
        if md.coSimulation is not None:
            return _fmi3_cs(md, table, fmu)
        if md.scheduledExecution is not None and md.modelExchange is None:
            raise UnsupportedFMU(f"{fmu} offers only FMI 3.0 Scheduled Execution, which is not supported (the engine "
                                 "runs Co-Simulation FMUs); export it with the Co-Simulation interface")
    elif version == "2.0":
        if md.coSimulation is not None:
            return _fmi2_cs(md, table)
    elif version == "1.0":
        if md.coSimulation is not None:
            return _fmi1_cs(md, table)
    raise UnsupportedFMU(f"{fmu} declares no interface the engine runs (FMI {version}, no Co-Simulation)")
