"""What a validated system is: the specs the loader (pysim.cosim.system) produces and the
master (pysim.cosim.master) runs, with every name already resolved to a component variable,
so that nothing is looked up by string once the run starts.

Every component spec offers the same view (``variables``, ``resolve``, ``names_with_causality``,
``unit``), whether it is an FMU, a Python block or a Python component class: the wiring checks
are written once against that view.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy.model_description import ModelDescription

from pysim.cosim import toml_writer
from pysim.cosim.component import Variable
from pysim.cosim.starts import describe as describe_starts


@dataclass
class _Common:
    """The part every component spec shares (see module docstring)."""

    name: str
    variables: dict[str, Variable]
    roles: dict[str, str]
    starts: dict[str, str] = field(default_factory=dict)  # a state's own name -> the variable its start is set on

    def resolve(self, name: str) -> str:
        """Role name -> the component's own variable name."""
        return self.roles.get(name, name)

    def role_of(self, var: str) -> str:
        inverse = {v: k for k, v in self.roles.items()}
        return inverse.get(var, var)

    def names_with_causality(self, *causalities: str) -> list[str]:
        return [self.role_of(v.name) for v in self.variables.values() if v.causality in causalities]

    def unit(self, name: str) -> str | None:
        return self.variables[self.resolve(name)].unit


@dataclass
class FMUSpec(_Common):
    """An FMU component: what to load and what to set before initialization."""

    path: Path = Path()
    md: ModelDescription | None = field(default=None, repr=False)
    parameters: dict[str, Any] = field(default_factory=dict)  # FMU variable names
    start: dict[str, Any] = field(default_factory=dict)  # FMU variable names
    kind: Any = field(default=None, repr=False)  # pysim.cosim.fmu_kinds.FMUKind: version, interface, class
    feedthrough: dict[str, tuple[str, ...]] = field(default_factory=dict)  # the system file's, over ModelStructure

    def create(self) -> Any:
        """A new, not yet instantiated component of the class its FMI version and interface need."""
        return self.kind.create(self.name, self.path, self.md)

    @property
    def initial_values(self) -> dict[str, Any]:
        """Everything set before initialization (parameters, then start values)."""
        return {**self.parameters, **self.start}

    @property
    def title(self) -> str:
        return f"{self.path} ({self.md.modelName})"


@dataclass
class ClassSpec(_Common):
    """A component implemented by a Python class (e.g. the HIL bench), constructed with
    ``cls(name, **parameters)`` at load (no I/O) and instantiated (ports opened) at run time."""

    target: str = ""
    cls: type | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    start: dict[str, Any] = field(default_factory=dict)
    interface: Path | None = None

    @property
    def initial_values(self) -> dict[str, Any]:
        return dict(self.start)

    def create(self) -> Any:
        return self.cls(self.name, **self.parameters)

    @property
    def title(self) -> str:
        return self.target


@dataclass
class BlockSpec(_Common):
    """A Python block component: how to construct it, and its ports."""

    target: str = ""
    cls: type | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    model_from: str | None = None
    constants: dict[str, float] = field(default_factory=dict)
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    model_parameters: tuple[str, ...] = ()
    max_step: float | None = None  # the block's declared largest sensible communication step (s)

    def create(self, model: dict[str, float] | None = None) -> Any:
        """Construct the block; ``model`` is passed only if it declares model parameters."""
        if self.model_parameters:
            return self.cls(model=dict(model or {}), **self.parameters)
        return self.cls(**self.parameters)

    @property
    def title(self) -> str:
        return self.target


@dataclass(frozen=True)
class Endpoint:
    """``component.name``; ``var`` is the component's own name (roles applied) or the block port."""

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
    convert: bool = False  # Integer/Boolean -> Real, only when the file asks for it

    @property
    def label(self) -> str:
        return f"{self.src.label} -> {self.dst.label}" + (" (delay 1)" if self.delay else "")


@dataclass
class InitialSpec:
    """[initial]: a start-state provider, its settings, and the component it starts."""

    target: str
    cls: type
    component: str
    settings: dict[str, float]

    def create(self) -> Any:
        return self.cls(**self.settings)


@dataclass
class AnalysisSpec:
    """[analysis]: a post-processor, the recorded signals it reads (by its role names) and settings."""

    target: str
    cls: type
    signals: dict[str, Endpoint]
    plant: str | None
    settings: dict[str, Any]

    def create(self) -> Any:
        return self.cls(**self.settings)


@dataclass
class SystemDescription:
    """A validated system: everything the master needs, nothing left to look up by string."""

    source: str
    step: float
    stop_time: float
    n_ticks: int
    components: dict[str, FMUSpec | BlockSpec | ClassSpec]
    connections: list[Connection]
    order: list[str]
    recording: list[Endpoint]
    analysis: AnalysisSpec | None
    initial: InitialSpec | None
    resolved: dict[str, Any]
    warnings: list[str] = field(default_factory=list)

    @property
    def fmus(self) -> dict[str, FMUSpec]:
        return {k: v for k, v in self.components.items() if isinstance(v, FMUSpec)}

    @property
    def blocks(self) -> dict[str, BlockSpec]:
        return {k: v for k, v in self.components.items() if isinstance(v, BlockSpec)}

    @property
    def stepped(self) -> dict[str, FMUSpec | ClassSpec]:
        """Components stepped over each interval (FMUs and Python component classes), in file order."""
        return {k: v for k, v in self.components.items() if not isinstance(v, BlockSpec)}

    def to_toml(self) -> str:
        """The resolved description (overrides applied, paths absolute), re-loadable as is."""
        return toml_writer.dumps(self.resolved, header=f"resolved from {self.source}")

    def wiring(self) -> str:
        """Human-readable summary for ``python -m pysim check``."""
        lines = [f"step {self.step} s, stop_time {self.stop_time} s, {self.n_ticks} ticks"]
        for name, spec in self.components.items():
            if isinstance(spec, FMUSpec):
                lines.append(f"FMU   {name}: {spec.title}")
                lines.append(f"        {spec.kind.describe()}")
                if spec.initial_values:
                    lines.append(f"        set before init: {spec.initial_values}")
            elif isinstance(spec, ClassSpec):
                lines.append(f"class {name}: {spec.target}  parameters={spec.parameters}")
            else:
                lines.append(f"block {name}: {spec.target}  in={list(spec.inputs)} out={list(spec.outputs)}")
                if spec.constants:
                    lines.append(f"        constant inputs: {spec.constants}")
                if spec.model_from:
                    lines.append(f"        model parameters {list(spec.model_parameters)} from '{spec.model_from}'")
            if spec.roles:
                lines.append(f"        roles: {spec.roles}")
            if spec.starts:
                lines.append(f"        {describe_starts(spec)}")
        if self.initial:
            lines.append(f"initial state of '{self.initial.component}' from {self.initial.target} {self.initial.settings}")
        from pysim.cosim import feedthrough  # it reads these specs

        plan = feedthrough.plan(self)
        lines.append("per tick: stepped components advanced together (Jacobi); read "
                     + (", ".join(plan.early_reads) or "(none)") + "; then " + plan.describe()
                     + "; inputs set for the next step: " + (", ".join(plan.final_writes) or "(none)"))
        lines.append("connections:")
        lines += [f"  {c.label}" for c in self.connections]
        lines.append(f"recording {len(self.recording)} signals")
        if self.analysis:
            lines.append(f"analysis: {self.analysis.target} on "
                         + ", ".join(f"{k}={v.label}" for k, v in self.analysis.signals.items()))
        return "\n".join(lines)
