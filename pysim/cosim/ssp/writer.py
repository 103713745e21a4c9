"""Export the FMU part of a system as an SSP 1.0 archive (``pysim export-ssp``).

What goes in: every FMU (``resources/``), its inputs and outputs as connectors, the connections
between FMUs, and every parameter (the FMU's default where the system sets none) and every value
the run sets before initialization (the file's parameters and start values, the overrides, what
[initial] computed) as one parameter set named
:data:`PARAMETER_SET` in one ``.ssv`` per component, as Ecos and OMSimulator apply a named set
at initialization.  The communication step goes in an annotation on ssd:DefaultExperiment, the
engine's options for an FMU (``interface``, ``rtol``, ...) in an annotation on its component, so
that ``pysim run OUT.ssp`` repeats the TOML run bit for bit.

A system read from an SSP goes back with its linear transformations on their connections.
What cannot go in: Python blocks and Python components (an SSP holds FMUs), connections to them,
``delay = 1`` and ``convert = true`` connections (SSP has neither); they are listed, and
:func:`export_ssp` returns that list for the caller to warn about or refuse (``--strict``).
Why SSP 1.0: it is what every reader takes (Ecos reads 1.0 only; fmpy validates 1.0).
"""

from __future__ import annotations

import os
import re
import tempfile
import zipfile
from pathlib import Path
from typing import Any

from lxml import etree

from pysim.cosim.fmu_kinds import TABLE_KEYS
from pysim.cosim.spec import Endpoint, FMUSpec, SystemDescription
from pysim.cosim.ssp.reader import ANNOTATION_NS, ANNOTATION_TYPE, TRANSFORM_BLOCK
from pysim.cosim.ssp.xml import NS

PARAMETER_SET = "initialValues"
SSD_NS = {"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"]}
SSP_TYPES = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}


def _el(parent: Any, tag: str, **attrs: str) -> Any:
    prefix, _, local = tag.partition(":")
    return etree.SubElement(parent, f"{{{NS[prefix]}}}{local}", {k: v for k, v in attrs.items() if v is not None})


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def linear_connections(system: SystemDescription) -> dict[str, tuple[Endpoint, Endpoint, float, float]]:
    """The connection blocks of an SSP read in (pysim.cosim.ssp.units.ConnectionTransform) that are one
    linear transformation between two FMUs, by block name: (source, destination, factor, offset).
    They go back into the SSP as the ssc:LinearTransformation they came from (the same arithmetic:
    ``(x*factor + offset - 0.0)/1.0`` is ``factor*x + offset``); a unit conversion cannot (its units
    are gone), and stays a block."""
    fmus = system.fmus
    ends: dict[str, dict[str, Endpoint]] = {}
    for c in system.connections:
        if c.dst.component in system.blocks and c.src.component in fmus and not c.delay:
            ends.setdefault(c.dst.component, {})["src"] = c.src
        if c.src.component in system.blocks and c.dst.component in fmus and not c.delay:
            ends.setdefault(c.src.component, {})["dst"] = c.dst
    out = {}
    for name, spec in system.blocks.items():
        stages = spec.parameters.get("stages") if spec.target == TRANSFORM_BLOCK else None
        if stages and len(stages) == 1 and list(stages[0][2:]) == [0.0, 1.0] and len(ends.get(name, {})) == 2:
            out[name] = (ends[name]["src"], ends[name]["dst"], float(stages[0][0]), float(stages[0][1]))
    return out


def left_out(system: SystemDescription) -> list[str]:
    """What of ``system`` an SSP cannot hold, one line each."""
    fmus, carried = system.fmus, linear_connections(system)
    out = [f"{'block' if name in system.blocks else 'Python component'} '{name}' ({spec.title})"
           for name, spec in system.components.items() if name not in fmus and name not in carried]
    for c in system.connections:
        if c.src.component in carried or c.dst.component in carried:
            continue
        if c.src.component not in fmus or c.dst.component not in fmus:
            out.append(f"connection {c.label}")
        elif c.delay or c.convert:
            out.append(f"connection {c.label}: {'delay = 1' if c.delay else 'convert = true'} has no SSP equivalent")
    for name, spec in fmus.items():
        odd = [k for k in spec.initial_values if spec.variables[k].type not in SSP_TYPES]
        if odd:
            out.append(f"values of '{name}' of a type SSP 1.0 has no parameter for: {', '.join(odd)}")
    if system.analysis is not None:
        out.append(f"[analysis] {system.analysis.target}")
    return out


def export_ssp(system: SystemDescription, out: str | Path) -> list[str]:
    """Write ``out`` (an .ssp archive, replaced atomically); return what was left out."""
    out = Path(out)
    fmus = system.fmus
    if not fmus:
        raise ValueError(f"{system.source} has no FMU component; an SSP holds FMUs")
    sources = _sources(fmus)
    ssd, ssvs = _ssd(system, sources), {}
    for name, spec in fmus.items():
        values = _ssv(spec)
        if values is not None:
            ssvs[_ssv_name(name, ssvs)] = (name, values)
    _attach_bindings(ssd, ssvs)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.name + ".", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", etree.tostring(ssd, xml_declaration=True, encoding="UTF-8", pretty_print=True))
            for path, arc in sorted({(spec.path, sources[name]) for name, spec in fmus.items()}, key=lambda x: x[1]):
                zf.write(path, arc)
            for arc, (_, values) in ssvs.items():
                zf.writestr(arc, etree.tostring(values, xml_declaration=True, encoding="UTF-8", pretty_print=True))
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return left_out(system)


def _sources(fmus: dict[str, FMUSpec]) -> dict[str, str]:
    """Archive path of each component's FMU: one copy per file, file names kept, clashes numbered."""
    by_path: dict[Path, str] = {}
    taken: set[str] = set()
    out = {}
    for name, spec in fmus.items():
        if spec.path not in by_path:
            arc, n = f"resources/{spec.path.name}", 1
            while arc in taken:
                n += 1
                arc = f"resources/{spec.path.stem}_{n}{spec.path.suffix}"
            taken.add(arc)
            by_path[spec.path] = arc
        out[name] = by_path[spec.path]
    return out


def _ssv_name(component: str, taken: dict[str, Any]) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", component) or "component"
    arc, n = f"resources/{stem}.ssv", 1
    while arc in taken:
        n += 1
        arc = f"resources/{stem}_{n}.ssv"
    return arc


def _ssd(system: SystemDescription, sources: dict[str, str]) -> Any:
    name = Path(system.source).stem or "system"
    root = etree.Element(f"{{{NS['ssd']}}}SystemStructureDescription", nsmap=SSD_NS, version="1.0", name=name,
                         generationTool="pysim export-ssp")
    top = _el(root, "ssd:System", name=name)
    elements = _el(top, "ssd:Elements")
    resolved = system.resolved["components"]
    for comp, spec in system.fmus.items():
        raw = resolved.get(comp, {})
        interface = raw.get("interface")
        el = _el(elements, "ssd:Component", name=comp, type="application/x-fmu-sharedlibrary", source=sources[comp],
                 implementation=interface if interface in ("CoSimulation", "ModelExchange") else None)
        connectors = _el(el, "ssd:Connectors")
        for var in spec.variables.values():
            if var.causality in ("input", "output") and var.type in SSP_TYPES:
                c = _el(connectors, "ssd:Connector", name=var.name, kind=var.causality)
                _el(c, f"ssc:{SSP_TYPES[var.type]}")
        options = {k: raw[k] for k in sorted(TABLE_KEYS) if k in raw and k != "interface"}
        if options:
            notes = _el(el, "ssd:Annotations")
            note = _el(notes, "ssc:Annotation", type=ANNOTATION_TYPE)
            etree.SubElement(note, f"{{{ANNOTATION_NS}}}Component", {k: _text(v) for k, v in options.items()},
                             nsmap={"pysim": ANNOTATION_NS})
    plain = [(c.src, c.dst, None) for c in system.connections
             if c.src.component in system.fmus and c.dst.component in system.fmus and not c.delay and not c.convert]
    linear = [(src, dst, (factor, offset)) for src, dst, factor, offset in linear_connections(system).values()]
    if plain or linear:
        holder = _el(top, "ssd:Connections")
        for src, dst, transformation in plain + linear:
            c = _el(holder, "ssd:Connection", startElement=src.component, startConnector=src.var,
                    endElement=dst.component, endConnector=dst.var)
            if transformation is not None:
                _el(c, "ssc:LinearTransformation", factor=_text(transformation[0]), offset=_text(transformation[1]))
    experiment = _el(root, "ssd:DefaultExperiment", startTime="0", stopTime=_text(float(system.stop_time)))
    notes = _el(experiment, "ssd:Annotations")
    note = _el(notes, "ssc:Annotation", type=ANNOTATION_TYPE)
    etree.SubElement(note, f"{{{ANNOTATION_NS}}}Simulation", {"step": _text(float(system.step))},
                     nsmap={"pysim": ANNOTATION_NS})
    return root


def exported_values(spec: FMUSpec) -> dict[str, Any]:
    """Every parameter of the FMU (its own default where the system sets none: the set is the
    component's whole table, to read and edit in the SSP), then the start values the run sets."""
    values = {v.name: v.start for v in spec.variables.values()
              if v.is_parameter and v.start is not None and v.type in SSP_TYPES and "[" not in v.name}
    values.update(spec.parameters)
    values.update(spec.start)
    return values


def _ssv(spec: FMUSpec) -> Any | None:
    """The component's values as an ssv:ParameterSet, or None when it has none."""
    values = exported_values(spec)
    if not values:
        return None
    pset = etree.Element(f"{{{NS['ssv']}}}ParameterSet", nsmap={"ssv": NS["ssv"]}, version="1.0", name=PARAMETER_SET)
    params = _el(pset, "ssv:Parameters")
    for name, value in values.items():
        kind = SSP_TYPES.get(spec.variables[name].type)
        if kind is not None:  # the others are listed by left_out()
            _el(_el(params, "ssv:Parameter", name=name), f"ssv:{kind}", value=_text(value))
    return pset


def _attach_bindings(ssd: Any, ssvs: dict[str, tuple[str, Any]]) -> None:
    """Each component's ssd:ParameterBindings, placed after its connectors (the schema's order)."""
    by_name = {el.get("name"): el for el in ssd.iter(f"{{{NS['ssd']}}}Component")}
    for arc, (comp, _) in ssvs.items():
        el = by_name[comp]
        bindings = etree.Element(f"{{{NS['ssd']}}}ParameterBindings")
        _el(bindings, "ssd:ParameterBinding", source=arc)
        el.find(f"{{{NS['ssd']}}}Connectors").addnext(bindings)
