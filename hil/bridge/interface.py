"""The bench component's variables, and the same as a modelDescription.xml.

Why a modelDescription.xml too: a system file can declare ``interface = ".../modelDescription.xml"``
and the loader checks the component against it exactly as it checks an FMU's; the file is
generated from :func:`variables` (``python -m hil.bridge interface``), and a test keeps the
checked-in copy equal to it.

Why the plant's parameters are variables of the bench: the VNHC controller (``model_from``) and
the analysis (``[analysis] plant``) need the acrobot's inertial parameters, and with hardware in
the plant's place the bench is where they belong: they describe the machine on the other end of
the cable. Defaults: Table I (= Acrobot.fmu's defaults = the virtual bench's plant); set measured
values with ``start = { m_u = ... }`` in ``[components.bench]``.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from pysim.acrobot.dynamics import AcrobotParams
from pysim.cosim.component import Variable

MODEL_ROLES = ("m_u", "m_a", "l_u", "l_a", "l_cu", "l_ca", "J_u", "J_a", "g")
MODEL_UNITS = {"m_u": "kg", "m_a": "kg", "l_u": "m", "l_a": "m", "l_cu": "m", "l_ca": "m", "J_u": "kg.m2",
               "J_a": "kg.m2", "g": "m/s2"}

REAL_OUTPUTS = {
    "q_u": ("rad", "bar angle from the encoder (0 = hanging down)"),
    "q_a": ("rad", "hip angle from the servo's Present Position (0 = legs straight)"),
    "q_a_goal": ("rad", "the goal the servo holds now (as the device reports it)"),
}
INTEGER_OUTPUTS = {
    "encoder": "encoder count from the device's zero",
    "servo_position": "servo Present Position [counts]",
    "goal_position": "servo goal [counts]",
    "status": "device status bits (hil.protocol.Status)",
    "device_tick": "the device's tick number of this telemetry",
    "command_age_us": "device-reported age of the last setpoint it applied [us]",
    "misses": "consecutive missed ticks (lost telemetry or late command) up to now",
}
BOOLEAN_OUTPUTS = {
    "gap": "telemetry of this tick was lost: every output holds its last value",
    "late": "the previous tick's command missed its deadline and was not sent (the device held its goal)",
    "armed": "the device follows setpoints",
    "watchdog": "the device's watchdog tripped",
}


def variables() -> dict[str, Variable]:
    table = AcrobotParams.table_one().as_dict()
    out: dict[str, Variable] = {
        "q_a_ref": Variable("q_a_ref", "Real", "input", unit="rad", start=0.0,
                            description="servo setpoint (sent as the nearest goal count, clamped to the limits)")}
    for n, (unit, text) in REAL_OUTPUTS.items():
        out[n] = Variable(n, "Real", "output", "continuous", unit=unit, description=text)
    for n, text in INTEGER_OUTPUTS.items():
        out[n] = Variable(n, "Integer", "output", "discrete", description=text)
    for n, text in BOOLEAN_OUTPUTS.items():
        out[n] = Variable(n, "Boolean", "output", "discrete", description=text)
    for r in MODEL_ROLES:
        out[r] = Variable(r, "Real", "parameter", "fixed", "exact", MODEL_UNITS[r], float(table[r]),
                          "acrobot model parameter (for the controller and the analysis; the bench does not use it)")
    return out


def model_description_xml() -> str:
    """FMI 2.0 modelDescription.xml of the bench's interface (no binaries: an interface only)."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<fmiModelDescription fmiVersion="2.0" modelName="HILBench" guid="{hil-bench-interface-1}" '
             'description="SUGAR bench over the HIL serial link (hil.bridge:BenchComponent); interface only" '
             'generationTool="python -m hil.bridge interface" variableNamingConvention="flat" numberOfEventIndicators="0">',
             '  <CoSimulation modelIdentifier="HILBench" canHandleVariableCommunicationStepSize="false"/>',
             "  <UnitDefinitions>"]
    units = sorted({v.unit for v in variables().values() if v.unit})
    lines += [f'    <Unit name="{u}"/>' for u in units]
    lines += ["  </UnitDefinitions>", "  <ModelVariables>"]
    outputs = []
    for i, v in enumerate(variables().values(), start=1):
        attrs = f'name="{v.name}" valueReference="{i}" causality="{v.causality}" variability="{v.variability}"'
        if v.initial and v.causality != "input":
            attrs += f' initial="{v.initial}"'
        attrs += f" description={quoteattr(v.description)}"
        inner = ""
        if v.type == "Real":
            inner = f' unit="{v.unit}"' if v.unit else ""
            if v.start is not None:
                inner += f' start="{v.start!r}"'
        elif v.start is not None:
            inner = f' start="{v.start}"'
        lines.append(f"    <ScalarVariable {attrs}>\n      <{v.type}{inner}/>\n    </ScalarVariable>")
        if v.causality == "output":
            outputs.append(i)
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)
