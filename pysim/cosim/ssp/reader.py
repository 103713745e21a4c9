"""Read an SSP (1.0 or 2.0; a ``.ssp`` archive, its unpacked folder, or a SystemStructure.ssd)
into the same system description a TOML file gives (pysim.cosim.system builds and checks it).

What maps to what:

* every ``ssd:Component`` whose source is an FMU in the SSP -> an FMU component, named by its
  path from the top system (``Sub System.Motor``: nested systems are flattened, names kept);
  ``implementation="ModelExchange"``/``"CoSimulation"`` -> ``interface``;
* ``ssd:Connection`` -> a connection; connections through the connectors of nested systems are
  followed to the FMUs at both ends; a unit conversion (both ends declare different units,
  defined in ``ssd:Units``) and a ``ssc:LinearTransformation`` become a small block on the
  connection (pysim.cosim.ssp.units.ConnectionTransform), which delivers in the same tick;
* parameter bindings (inline and ``.ssv``, with ``prefix``) -> the components' ``parameters``
  and ``start`` tables, typed; bindings of an enclosing system win over a component's own;
* ``ssd:DefaultExperiment`` -> ``stop_time`` (``startTime`` must be 0: the engine's clock
  starts there); the communication step from the annotation pysim's exporter writes.

Anything else that changes what is simulated (signal dictionaries, parameter mappings, map
transformations, components that are not FMUs) is refused by name with its file and line;
geometry, graphical elements and foreign annotations are ignored, as SSP allows.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from pysim.cosim.errors import SystemFileError
from pysim.cosim.fmu_kinds import TABLE_KEYS
from pysim.cosim.plugins import listing
from pysim.cosim.ssp.archive import ssd_file
from pysim.cosim.ssp.units import EXPONENTS, Stage, Unit, conversion, dimension, linear
from pysim.cosim.ssp.values import Value, bindings
from pysim.cosim.ssp.xml import VERSIONS, at, name_of, parse, q
from pysim.cosim.system import model_description, parse_value, unreadable_model_description

ANNOTATION_TYPE = "org.pysim.simulation"
ANNOTATION_NS = "urn:pysim:ssp"
TRANSFORM_BLOCK = "pysim.cosim.ssp.units:ConnectionTransform"
FMU_TYPE = "application/x-fmu-sharedlibrary"
IGNORED = {"ssd:ElementGeometry", "ssd:SystemGeometry", "ssd:GraphicalElements", "ssd:Annotations",
           "ssd:ConnectionGeometry", "ssc:Annotations", "ssd:MetaData", "ssd:Signature"}
UNSUPPORTED = {
    "ssd:SignalDictionaries": "signal dictionaries",
    "ssd:SignalDictionaryReference": "signal dictionary references",
    "ssd:ParameterMapping": "parameter mappings (.ssm)",
    "ssc:BooleanMappingTransformation": "Boolean mapping transformations",
    "ssc:IntegerMappingTransformation": "Integer mapping transformations",
    "ssc:EnumerationMappingTransformation": "Enumeration mapping transformations",
}


def transform_name(component: str, connector: str) -> str:
    """The block that carries the SSP connection into ``component.connector``."""
    return f"ssp:{component}.{connector}"


@dataclass
class _Connector:
    name: str
    kind: str
    unit: str | None
    line: int


@dataclass
class _Element:
    path: str  # flattened name
    is_system: bool
    el: Any
    connectors: dict[str, _Connector] = field(default_factory=dict)
    fmu: Path | None = None
    values: list[Value] = field(default_factory=list)
    interface: str | None = None  # implementation="CoSimulation"/"ModelExchange"; None: the engine chooses
    options: dict[str, Any] = field(default_factory=dict)  # engine options (rtol, method, event_mode) from our annotation
    parent: str | None = None  # the path of the system it is an element of; None for the top system


def read_ssp(path: str | Path) -> tuple[dict[str, Any], Path]:
    """The system dict of an SSP and the folder its relative paths start from."""
    path = Path(path)
    try:
        ssd = ssd_file(path)
    except ValueError as exc:
        raise SystemFileError(str(path), [str(exc)]) from None
    return _Reader(ssd, str(path)).read(), ssd.parent


class _Reader:
    def __init__(self, ssd: Path, source: str) -> None:
        self.ssd = ssd
        self.base = ssd.parent
        self.source = source
        self.problems: list[str] = []
        self.units: dict[str, Unit] = {}
        self.elements: dict[str, _Element] = {}  # components and nested systems by path; "" is the top system
        self.edges: list[tuple[tuple[str, str], tuple[str, str], list[Stage], Any]] = []
        self.system_values: list[tuple[str, list[Value]]] = []  # (system path, its bound values), outer first
        self.top_name = "top"  # the top ssd:System's name, for messages (its path is "")

    def fail_if_problems(self) -> None:
        if self.problems:
            raise SystemFileError(self.source, self.problems)

    def at(self, el: Any) -> str:
        return at(self.ssd, el)

    def read(self) -> dict[str, Any]:
        try:
            root = parse(self.ssd)
        except ValueError as exc:
            raise SystemFileError(self.source, [str(exc)]) from None
        if name_of(root) != "ssd:SystemStructureDescription":
            raise SystemFileError(self.source, [f"{self.at(root)}: the root element is {name_of(root)}, not "
                                                "ssd:SystemStructureDescription (namespace " + q("ssd:x")[1:-2] + ")"])
        version = root.get("version")
        if version not in VERSIONS:
            raise SystemFileError(self.source, [f"{self.at(root)}: SSP version {version!r} is not supported; "
                                                f"supported: {', '.join(VERSIONS)}"])
        data: dict[str, Any] = {"simulation": {}}
        units_el = root.find(q("ssd:Units"))
        if units_el is not None:
            self._units(units_el)
        system = root.find(q("ssd:System"))
        if system is None:
            raise SystemFileError(self.source, [f"{self.at(root)}: no ssd:System"])
        experiment = root.find(q("ssd:DefaultExperiment"))
        if experiment is not None:
            self._experiment(experiment, data["simulation"])
        for child in root:
            self._refuse_unsupported(child)
        self.top_name = system.get("name", self.top_name)
        self._system(system, "")
        self.fail_if_problems()
        components = self._components()
        connections, transforms = self._connections()
        self.fail_if_problems()
        data["components"] = components
        for name, stages in transforms:
            components[name] = {"block": TRANSFORM_BLOCK, "parameters": {"stages": [list(s) for s in stages]}}
        if transforms:
            data["order"] = [name for name, _ in transforms]
        data["connections"] = connections
        if not data["simulation"]:
            del data["simulation"]
        return data

    # ------------------------------------------------------------ top level
    def _refuse_unsupported(self, el: Any) -> bool:
        what = UNSUPPORTED.get(name_of(el))
        if what is not None:
            self.problems.append(f"{self.at(el)}: {name_of(el)} ({what}) is not supported by pysim; "
                                 "write the connections and parameters out in the SSD")
            return True
        return False

    def _units(self, units_el: Any) -> None:
        for u in units_el:
            if name_of(u) != "ssc:Unit":
                continue
            base = u.find(q("ssc:BaseUnit"))
            if base is None:
                self.problems.append(f"{self.at(u)}: unit '{u.get('name')}' has no ssc:BaseUnit")
                continue
            try:
                exps = tuple(int(base.get(k, "0")) for k in EXPONENTS)
                self.units[u.get("name", "")] = Unit(u.get("name", ""), exps, float(base.get("factor", "1")),
                                                     float(base.get("offset", "0")))
            except ValueError as exc:
                self.problems.append(f"{self.at(base)}: unit '{u.get('name')}': {exc}")

    def _experiment(self, el: Any, sim: dict[str, Any]) -> None:
        try:
            start = float(el.get("startTime", "0"))
            if el.get("stopTime") is not None:
                sim["stop_time"] = float(el.get("stopTime"))
        except ValueError as exc:
            self.problems.append(f"{self.at(el)}: ssd:DefaultExperiment: {exc}")
            return
        if start != 0.0:
            self.problems.append(f"{self.at(el)}: ssd:DefaultExperiment startTime={start:g}: the engine's clock starts "
                                 "at t = 0; write startTime=\"0\" (and shift stopTime)")
        for note in el.iter(q("ssc:Annotation")):
            if note.get("type") == ANNOTATION_TYPE:
                for child in note:
                    if child.get("step") is not None:
                        try:
                            sim["step"] = float(child.get("step"))
                        except ValueError:
                            self.problems.append(f"{self.at(child)}: step {child.get('step')!r} is not a number")

    # ------------------------------------------------------------ systems and components
    def _system(self, el: Any, path: str) -> None:
        me = _Element(path, True, el)
        self.elements[path] = me
        me.connectors = self._connectors(el)
        self.system_values.append((path, bindings(el, self.ssd, self.base, self.problems)))
        for child in el:
            if self._refuse_unsupported(child):
                continue
            if name_of(child) == "ssd:Elements":
                for sub in child:
                    if self._refuse_unsupported(sub) or not isinstance(sub.tag, str):
                        continue
                    name = sub.get("name", "")
                    full = f"{path}.{name}" if path else name
                    if full in self.elements:
                        self.problems.append(f"{self.at(sub)}: a second element named '{name}' in system "
                                             f"'{path or el.get('name')}'")
                        continue
                    if name_of(sub) == "ssd:System":
                        self._system(sub, full)
                    elif name_of(sub) == "ssd:Component":
                        self._component(sub, full)
                    if full in self.elements:
                        self.elements[full].parent = path
                    elif name_of(sub) not in ("ssd:System", "ssd:Component"):
                        self.problems.append(f"{self.at(sub)}: element {name_of(sub)} is not supported; "
                                             "a system's elements may be ssd:Component (an FMU) and ssd:System")
        for child in el:
            if name_of(child) == "ssd:Connections":
                for c in child:
                    if name_of(c) == "ssd:Connection":
                        self._connection(c, path)

    def _connectors(self, el: Any) -> dict[str, _Connector]:
        out: dict[str, _Connector] = {}
        holder = el.find(q("ssd:Connectors"))
        for c in holder if holder is not None else []:
            if name_of(c) != "ssd:Connector":
                continue
            unit = None
            for t in c:
                if name_of(t).startswith("ssc:") and t.get("unit"):
                    unit = t.get("unit")
            out[c.get("name", "")] = _Connector(c.get("name", ""), c.get("kind", ""), unit, c.sourceline)
        return out

    def _component(self, el: Any, path: str) -> None:
        kind = el.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            what = {"application/x-ssp-definition": "an SSD", "application/x-ssp-package": "an SSP"}.get(kind, kind)
            self.problems.append(f"{self.at(el)}: component '{path}' is {what}, not an FMU; only FMU components "
                                 f"({FMU_TYPE}) are supported: make it a nested ssd:System")
            return
        implementation = el.get("implementation", "any")
        if implementation == "ScheduledExecution":
            self.problems.append(f"{self.at(el)}: component '{path}': implementation=\"ScheduledExecution\" is not "
                                 "supported (CoSimulation or ModelExchange)")
            return
        source = unquote(el.get("source", ""))
        if not source or ":" in source.split("/")[0]:
            self.problems.append(f"{self.at(el)}: component '{path}': source {source!r} must be an FMU inside the SSP "
                                 "(a relative path such as resources/model.fmu)")
            return
        fmu = (self.base / source).resolve()
        if not fmu.is_file():
            inside = sorted(str(p.relative_to(self.base)) for p in self.base.rglob("*.fmu"))
            self.problems.append(f"{self.at(el)}: component '{path}': FMU '{source}' is not in the SSP; "
                                 f"FMUs in it: {listing(inside)}")
            return
        comp = _Element(path, False, el, self._connectors(el), fmu)
        if implementation in ("CoSimulation", "ModelExchange"):
            comp.interface = implementation
        for child in el:
            self._refuse_unsupported(child)
        for note in el.iter(q("ssc:Annotation")):
            if note.get("type") == ANNOTATION_TYPE:  # the engine's options for this FMU, as the exporter wrote them
                for child in note:
                    comp.options.update({k: parse_value(v) for k, v in child.attrib.items() if k in TABLE_KEYS})
        comp.values = bindings(el, self.ssd, self.base, self.problems)
        self.elements[path] = comp

    def _connection(self, c: Any, system: str) -> None:
        ends = []
        for side in ("start", "end"):
            element, connector = c.get(f"{side}Element"), c.get(f"{side}Connector", "")
            path = system if element is None else (f"{system}.{element}" if system else element)
            target = self.elements.get(path)
            if target is None or (element is not None and path == system):
                names = [self._relative(p, system) for p, e in self.elements.items() if e.parent == system]
                self.problems.append(f"{self.at(c)}: connection {side}Element '{element}' is not an element of system "
                                     f"'{system or self.top_name}'; elements: {listing(names)}")
                return
            if connector not in target.connectors:
                self.problems.append(f"{self.at(c)}: '{path or self.top_name}' has no connector '{connector}'; "
                                     f"its connectors: {listing(target.connectors)}")
                return
            ends.append((path, connector))
        stages: list[Stage] = []
        suppress = c.get("suppressUnitConversion", "false") in ("true", "1")
        u_src = self.elements[ends[0][0]].connectors[ends[0][1]].unit
        u_dst = self.elements[ends[1][0]].connectors[ends[1][1]].unit
        if not suppress and u_src and u_dst and u_src != u_dst:
            stage = self._unit_stage(c, u_src, u_dst)
            if stage is None:
                return
            stages.append(stage)
        for t in c:
            if self._refuse_unsupported(t):
                return
            if name_of(t) == "ssc:LinearTransformation":
                try:
                    stages.append(linear(float(t.get("factor", "1")), float(t.get("offset", "0"))))
                except ValueError as exc:
                    self.problems.append(f"{self.at(t)}: ssc:LinearTransformation: {exc}")
                    return
        self.edges.append((ends[0], ends[1], stages, c))

    def _unit_stage(self, c: Any, u_src: str, u_dst: str) -> Stage | None:
        missing = [u for u in (u_src, u_dst) if u not in self.units]
        if missing:
            self.problems.append(f"{self.at(c)}: cannot convert '{u_src}' to '{u_dst}': unit {listing(missing)} is not "
                                 f"defined in ssd:Units (defined: {listing(self.units)}); define it, or set "
                                 "suppressUnitConversion=\"true\"")
            return None
        stage = conversion(self.units[u_src], self.units[u_dst])
        if stage is None:
            self.problems.append(f"{self.at(c)}: cannot convert '{u_src}' ({dimension(self.units[u_src])}) to '{u_dst}' "
                                 f"({dimension(self.units[u_dst])}): different dimensions")
        return stage

    # ------------------------------------------------------------ to the system dict
    def _components(self) -> dict[str, Any]:
        comps: dict[str, Any] = {}
        values: dict[str, dict[str, tuple[Any, str]]] = {}
        for path, el in self.elements.items():
            if el.is_system:
                continue
            values[path] = {v.name: (v.value, v.where) for v in el.values}
        for system, bound in reversed(self.system_values):  # inner systems first: the outer ones win
            for v in bound:
                target = self._resolve(system, v)
                if target is not None:
                    values[target[0]][target[1]] = (v.value, v.where)
        for path, el in self.elements.items():
            if el.is_system:
                continue
            table: dict[str, Any] = {"fmu": str(el.fmu)}
            if el.interface:
                table["interface"] = el.interface
            table.update(el.options)
            try:
                md = model_description(el.fmu)
            except Exception as exc:
                self.problems.append(f"{self.at(el.el)}: component '{path}': {unreadable_model_description(el.fmu, exc)}")
                continue
            variables = {v.name: v for v in md.modelVariables}
            for conn in el.connectors.values():
                if conn.name not in variables:
                    self.problems.append(f"{self.ssd.name} line {conn.line}: component '{path}': connector '{conn.name}' "
                                         f"is not a variable of {el.fmu.name}; its variables: {listing(variables)}")
            for name, (value, where) in values[path].items():
                var = variables.get(name)
                if var is None:
                    params = [n for n, v in variables.items() if v.causality == "parameter"]
                    self.problems.append(f"{where}: component '{path}' ({el.fmu.name}) has no variable '{name}'; "
                                         f"its parameters: {listing(params)}")
                    continue
                section = "parameters" if var.causality in ("parameter", "structuralParameter") else "start"
                table.setdefault(section, {})[name] = value
            comps[path] = table
        return comps

    def _resolve(self, system: str, v: Value) -> tuple[str, str] | None:
        """A system-level binding's ``Element.variable`` name -> (component path, variable)."""
        inner = [p for p, e in self.elements.items() if not e.is_system and self._inside(p, system)]
        best = None
        for p in inner:
            if v.name.startswith(self._relative(p, system) + ".") and (best is None or len(p) > len(best)):
                best = p
        if best is None:
            rels = [self._relative(p, system) for p in inner]
            self.problems.append(f"{v.where}: parameter '{v.name}' bound on system '{system or self.top_name}' names no "
                                 f"component: write 'Component.variable' (components: {listing(rels)}), or set a "
                                 "prefix on the binding")
            return None
        return best, v.name[len(self._relative(best, system)) + 1:]

    def _inside(self, path: str, system: str) -> bool:
        parent = self.elements[path].parent
        while parent is not None:
            if parent == system:
                return True
            parent = self.elements[parent].parent
        return False

    @staticmethod
    def _relative(path: str, system: str) -> str:
        """An element's name as seen from a system it is inside (paths are built by joining with '.')."""
        return path[len(system) + 1:] if system else path

    def _connections(self) -> tuple[list[dict[str, Any]], list[tuple[str, list[Stage]]]]:
        into: dict[tuple[str, str], list[tuple[tuple[str, str], list[Stage], Any]]] = {}
        for src, dst, stages, c in self.edges:
            into.setdefault(dst, []).append((src, stages, c))
        out: list[dict[str, Any]] = []
        transforms: list[tuple[str, list[Stage]]] = []
        for dst, sources in into.items():
            if self.elements[dst[0]].is_system:
                continue
            if len(sources) > 1:
                lines = ", ".join(str(c.sourceline) for _, _, c in sources)
                self.problems.append(f"{self.ssd.name} lines {lines}: input '{dst[0]}.{dst[1]}' is the end of "
                                     f"{len(sources)} connections; an input takes one")
                continue
            src, stages, c = sources[0]
            chain = list(stages)
            seen = {dst}
            while self.elements[src[0]].is_system:  # follow the signal out through the systems' connectors
                if src in seen:
                    self.problems.append(f"{self.at(c)}: connections loop through system connectors at "
                                         f"'{src[0]}.{src[1]}'")
                    break
                seen.add(src)
                upstream = into.get(src, [])
                if len(upstream) != 1:
                    src = None  # a system input nothing drives (or driven twice, reported at its own end)
                    break
                src, more, c = upstream[0]
                chain = list(more) + chain
            if src is None or src in seen:
                continue
            label_from, label_to = f"{src[0]}.{src[1]}", f"{dst[0]}.{dst[1]}"
            if chain:
                name = transform_name(*dst)
                transforms.append((name, chain))
                out.append({"from": label_from, "to": f"{name}.u"})
                out.append({"from": f"{name}.y", "to": label_to})
            else:
                out.append({"from": label_from, "to": label_to})
        return out, transforms
