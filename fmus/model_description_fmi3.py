"""modelDescription.xml for an FMI 3.0 FMU (Co-Simulation and Model Exchange), from the variable layout.

The variables, value references, units, start values and ranges are those of the FMI 2.0 FMU of
the same model (model_description.py), so an importer can swap one for the other. What FMI 3.0
adds or spells differently: Float64 elements, the independent variable `time` (FMI 3.0 requires
it to be listed), `derivative` and ModelStructure by value reference, the dependencies of every
unknown (fmus/dependencies.py), and the instantiationToken in place of the guid.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from datetime import UTC, datetime

from .dependencies import dependencies
from .explicit_ode import ExplicitModel
from .layout import FmuVariable
from .model_description import STEP_SIZE, add_unit_definitions, fmt_real, initial_unknowns


def time_value_reference(variables: list[FmuVariable]) -> int:
    """`time` takes the value reference after the last Real (the C layer answers it from the instance's clock)."""
    return len(variables)


def model_description_fmi3(model: ExplicitModel, variables: list[FmuVariable], token: str, tool: str) -> str:
    """The XML text; only exposed variables are listed, each with unit and description."""
    name = model.flat.name
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "3.0",
            "modelName": name,
            "instantiationToken": token,
            "description": model.flat.description,
            "generationTool": tool,
            "generationDateAndTime": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "variableNamingConvention": "flat",
        },
    )
    common = {
        "modelIdentifier": name,
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false",
    }
    ET.SubElement(root, "ModelExchange", {**common, "needsCompletedIntegratorStep": "false"})
    ET.SubElement(
        root,
        "CoSimulation",
        {
            **common,
            "canHandleVariableCommunicationStepSize": "true",
            "maxOutputDerivativeOrder": "0",
            "providesIntermediateUpdate": "false",
            "mightReturnEarlyFromDoStep": "false",
            "canReturnEarlyAfterIntermediateUpdate": "false",
            # The models have no events, so Event Mode is trivial; offering it lets a master that
            # always uses it (eventModeUsed = true) run these FMUs unchanged.
            "hasEventMode": "true",
        },
    )
    exposed = [v for v in variables if v.exposed]
    add_unit_definitions(root, exposed)
    categories = ET.SubElement(root, "LogCategories")
    ET.SubElement(categories, "Category", {"name": "logStatusError", "description": "Errors, always logged"})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "10.0", "stepSize": fmt_real(STEP_SIZE)})
    mv = ET.SubElement(root, "ModelVariables")
    vr = {v.name: v.vr for v in variables}
    ET.SubElement(mv, "Float64", {"name": "time", "valueReference": str(time_value_reference(variables)),
                                  "causality": "independent", "variability": "continuous",
                                  "description": "simulation time"})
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
        if v.source.unit:
            attrs["unit"] = v.source.unit
        if v.source.min != -float("inf"):
            attrs["min"] = fmt_real(v.source.min)
        if v.source.max != float("inf"):
            attrs["max"] = fmt_real(v.source.max)
        if v.initial != "calculated":
            attrs["start"] = fmt_real(v.start)
        if v.derivative_of is not None:
            attrs["derivative"] = str(vr[v.derivative_of])
        ET.SubElement(mv, "Float64", attrs)

    continuous, initial = dependencies(model, variables)

    def unknown(tag: str, v: FmuVariable, table: dict[str, list[str]]) -> None:
        deps = sorted(vr[n] for n in table[v.name])
        ET.SubElement(structure, tag, {"valueReference": str(v.vr), "dependencies": " ".join(map(str, deps))})

    structure = ET.SubElement(root, "ModelStructure")
    for v in exposed:
        if v.causality == "output":
            unknown("Output", v, continuous)
    for v in exposed:
        if v.derivative_of is not None:
            unknown("ContinuousStateDerivative", v, continuous)
    for v in initial_unknowns(exposed):
        unknown("InitialUnknown", v, initial)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def build_description(model_identifier: str, c_files: list[str]) -> str:
    """sources/buildDescription.xml: the C files to compile into the model's binary, and libm."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    files = ET.SubElement(config, "SourceFileSet", {"language": "C99"})
    for name in c_files:
        ET.SubElement(files, "SourceFile", {"name": name})
    ET.SubElement(config, "Library", {"name": "m", "external": "true", "description": "the C math library (-lm)"})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
