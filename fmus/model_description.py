"""modelDescription.xml for an FMI 2.0 FMU (Co-Simulation and Model Exchange), from the variable layout.

The unit definitions and the choice of initial unknowns are the same in FMI 3.0 (model_description_fmi3.py).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from datetime import UTC, datetime

from .dependencies import dependencies
from .explicit_ode import ExplicitModel
from .layout import FmuVariable
from .units import base_exponents

STEP_SIZE = 0.002  # the bench's 500 Hz loop


def fmt_real(x: float) -> str:
    return repr(float(x))


def add_unit_definitions(root: ET.Element, exposed: list[FmuVariable]) -> None:
    """<UnitDefinitions> with the base-unit exponents of every unit used (the same in FMI 2.0 and 3.0)."""
    units = sorted({v.source.unit for v in exposed if v.source.unit})
    if units:
        unit_defs = ET.SubElement(root, "UnitDefinitions")
        for unit in units:
            u = ET.SubElement(unit_defs, "Unit", {"name": unit})
            exps = base_exponents(unit)
            if exps:
                ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in exps.items()})


def initial_unknowns(exposed: list[FmuVariable]) -> list[FmuVariable]:
    """FMI 2.0 (p. 60), and FMI 3.0 alike: outputs, calculated parameters, states and derivatives that
    are calculated, in the order of the variable list."""
    state_names = {v.derivative_of for v in exposed if v.derivative_of is not None}
    return [
        v for v in exposed
        if v.initial == "calculated"
        and (v.causality in ("output", "calculatedParameter") or v.name in state_names or v.derivative_of is not None)
    ]


def model_description(
    model: ExplicitModel, variables: list[FmuVariable], guid: str, tool: str
) -> str:
    """The XML text; only exposed variables are listed, each with unit and description."""
    name = model.flat.name
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": name,
            "guid": guid,
            "description": model.flat.description,
            "generationTool": tool,
            "generationDateAndTime": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": "0",
        },
    )
    ET.SubElement(
        root,
        "ModelExchange",
        {
            "modelIdentifier": name,
            "completedIntegratorStepNotNeeded": "true",  # no events: fmi2CompletedIntegratorStep does nothing
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        },
    )
    ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": name,
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        },
    )
    exposed = [v for v in variables if v.exposed]
    add_unit_definitions(root, exposed)
    categories = ET.SubElement(root, "LogCategories")
    ET.SubElement(categories, "Category", {"name": "logStatusError", "description": "Errors, always logged"})
    ET.SubElement(
        root,
        "DefaultExperiment",
        {"startTime": "0.0", "stopTime": "10.0", "stepSize": fmt_real(STEP_SIZE)},
    )
    mv = ET.SubElement(root, "ModelVariables")
    # ModelStructure and `derivative` refer to variables by their 1-based position in this list.
    position = {v.name: i + 1 for i, v in enumerate(exposed)}
    for v in exposed:
        attrs = {
            "name": v.name,
            "valueReference": str(v.vr),
            "description": v.source.description,
            "causality": v.causality,
            "variability": v.variability,
        }
        if v.initial:
            attrs["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        real = {}
        if v.source.unit:
            real["unit"] = v.source.unit
        if v.source.min != -float("inf"):
            real["min"] = fmt_real(v.source.min)
        if v.source.max != float("inf"):
            real["max"] = fmt_real(v.source.max)
        if v.derivative_of is not None:
            real["derivative"] = str(position[v.derivative_of])
        if v.initial != "calculated":
            real["start"] = fmt_real(v.start)
        ET.SubElement(sv, "Real", real)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in exposed if v.causality == "output"]
    if outputs:
        # The states and inputs each output depends on (FMI 2.0 section 3.3.3; without the
        # attribute an importer must assume every one, so a master could not order the outputs
        # that feed through from those that do not).
        continuous, _ = dependencies(model, variables)
        out_el = ET.SubElement(structure, "Outputs")
        for v in outputs:
            deps = sorted(position[n] for n in continuous[v.name])
            ET.SubElement(out_el, "Unknown", {"index": str(position[v.name]), "dependencies": " ".join(map(str, deps))})
    derivatives = [v for v in exposed if v.derivative_of is not None]
    if derivatives:
        der_el = ET.SubElement(structure, "Derivatives")
        for v in derivatives:
            ET.SubElement(der_el, "Unknown", {"index": str(position[v.name])})
    unknowns = initial_unknowns(exposed)
    if unknowns:
        iu = ET.SubElement(structure, "InitialUnknowns")
        for v in unknowns:
            ET.SubElement(iu, "Unknown", {"index": str(position[v.name])})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
