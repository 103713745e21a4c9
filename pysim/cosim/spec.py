"""What a validated system is: the specs the loader (pysim.cosim.system) produces and the
master (pysim.cosim.master) runs, with every name already resolved to an FMU variable or a
block port, so that nothing is looked up by string once the run starts."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy.model_description import ModelDescription, ModelVariable

from pysim.cosim import toml_writer
from pysim.cosim.fmu_component import variable_unit


@dataclass
class FMUSpec:
    """An FMU component: what to load and what to set before initialization."""

    name: str
    path: Path
    md: ModelDescription
    parameters: dict[str, float]  # FMU variable names
    start: dict[str, float]  # FMU variable names
    roles: dict[str, str]
    variables: dict[str, ModelVariable] = field(repr=False, default_factory=dict)

    def resolve(self, name: str) -> str:
        """Role name -> the FMU's own variable name."""
        return self.roles.get(name, name)

    def names_with_causality(self, *causalities: str) -> list[str]:
        inverse = {v: k for k, v in self.roles.items()}
        return [inverse.get(v.name, v.name) for v in self.md.modelVariables if v.causality in causalities]

    def unit(self, name: str) -> str | None:
        return variable_unit(self.variables[self.resolve(name)])

    @property
    def initial_values(self) -> dict[str, float]:
        """Everything set before initialization (parameters, then start values)."""
        return {**self.parameters, **self.start}


@dataclass
class BlockSpec:
    """A Python block component: how to construct it, and its ports."""

    name: str
    target: str
    cls: type
    parameters: dict[str, Any]
    model_from: str | None
    constants: dict[str, float]
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    units: dict[str, str] = field(default_factory=dict)
    model_parameters: tuple[str, ...] = ()

    def create(self, model: dict[str, float] | None = None) -> Any:
        """Construct the block; ``model`` is passed only if it declares model parameters."""
        if self.model_parameters:
            return self.cls(model=dict(model or {}), **self.parameters)
        return self.cls(**self.parameters)

    def unit(self, port: str) -> str | None:
        return self.units.get(port) or None


@dataclass(frozen=True)
class Endpoint:
    """``component.name``; ``var`` is the FMU's own name (roles applied) or the block port."""

    component: str
    name: str
    var: str

    @property
    def label(self) -> str:
        return f"{self.component}.{self.name}"


@dataclass(frozen=True)
class Connection:
    src: Endpoint
    dst: Endpoint
    delay: int = 0

    @property
    def label(self) -> str:
        return f"{self.src.label} -> {self.dst.label}" + (" (delay 1)" if self.delay else "")


@dataclass
class SystemDescription:
    """A validated system: everything the master needs, nothing left to look up by string."""

    source: str
    step: float
    stop_time: float
    n_ticks: int
    components: dict[str, FMUSpec | BlockSpec]
    connections: list[Connection]
    order: list[str]
    recording: list[Endpoint]
    analysis: dict[str, Endpoint]
    analysis_plant: str | None
    resolved: dict[str, Any]

    @property
    def fmus(self) -> dict[str, FMUSpec]:
        return {k: v for k, v in self.components.items() if isinstance(v, FMUSpec)}

    @property
    def blocks(self) -> dict[str, BlockSpec]:
        return {k: v for k, v in self.components.items() if isinstance(v, BlockSpec)}

    def to_toml(self) -> str:
        """The resolved description (overrides applied, paths absolute), re-loadable as is."""
        return toml_writer.dumps(self.resolved, header=f"resolved from {self.source}")

    def wiring(self) -> str:
        """Human-readable summary for ``python -m pysim check``."""
        lines = [f"step {self.step} s, stop_time {self.stop_time} s, {self.n_ticks} ticks"]
        for name, spec in self.components.items():
            if isinstance(spec, FMUSpec):
                lines.append(f"FMU   {name}: {spec.path} ({spec.md.modelName})")
                if spec.initial_values:
                    lines.append(f"        set before init: {spec.initial_values}")
                if spec.roles:
                    lines.append(f"        roles: {spec.roles}")
            else:
                lines.append(f"block {name}: {spec.target}  in={list(spec.inputs)} out={list(spec.outputs)}")
                if spec.constants:
                    lines.append(f"        constant inputs: {spec.constants}")
                if spec.model_from:
                    lines.append(f"        model parameters {list(spec.model_parameters)} from '{spec.model_from}'")
        lines.append("evaluation order per tick: FMU outputs read, blocks " + " -> ".join(self.order) + ", FMUs stepped (Jacobi)")
        lines.append("connections:")
        lines += [f"  {c.label}" for c in self.connections]
        lines.append(f"recording {len(self.recording)} signals")
        if self.analysis:
            lines.append("analysis: " + ", ".join(f"{k}={v.label}" for k, v in self.analysis.items()))
        return "\n".join(lines)
