"""Parameter values of an SSP: ``ssd:ParameterBindings`` with their values inline or in ``.ssv``
files, each binding's ``prefix`` prepended to the names in its source (SSP 1.0: "allows the user
to apply a parameter set normally intended for a component ... at a system level").

A binding's names are resolved by the reader (pysim.cosim.ssp.reader) against the element it
sits on; here they are only read, typed, and given their file and line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from pysim.cosim.ssp.xml import VALUE_TYPES, at, name_of, parse, q, typed_value


@dataclass(frozen=True)
class Value:
    name: str  # with the binding's prefix prepended
    value: Any
    where: str  # "file line N"


def bindings(element: Any, ssd: Path, base: Path, problems: list[str]) -> list[Value]:
    """Every value bound on ``element`` (a component or a system), in file order (a later binding
    of the same name wins, as a later entry in a table would)."""
    out: list[Value] = []
    holder = element.find(q("ssd:ParameterBindings"))
    if holder is None:
        return out
    for binding in holder:
        if name_of(binding) != "ssd:ParameterBinding":
            continue
        prefix = binding.get("prefix", "")
        if binding.find(q("ssd:ParameterMapping")) is not None:
            problems.append(f"{at(ssd, binding.find(q('ssd:ParameterMapping')))}: ssd:ParameterMapping (.ssm parameter "
                            "mappings) is not supported; rename the parameters in the .ssv file instead")
            continue
        kind = binding.get("type", "application/x-ssp-parameter-set")
        if kind != "application/x-ssp-parameter-set":
            problems.append(f"{at(ssd, binding)}: parameter binding of type '{kind}' is not supported; "
                            "only SSP parameter sets (.ssv, application/x-ssp-parameter-set)")
            continue
        inline = binding.find(q("ssd:ParameterValues"))
        if inline is not None:
            sets = inline.findall(q("ssv:ParameterSet"))
            out += [v for s in sets for v in _parameter_set(s, ssd, prefix, problems)]
            continue
        source = unquote(binding.get("source", ""))  # a URI reference: a space is %20
        if not source:
            problems.append(f"{at(ssd, binding)}: ssd:ParameterBinding has neither a source nor ssd:ParameterValues")
            continue
        if ":" in source.split("/")[0]:
            problems.append(f"{at(ssd, binding)}: parameter source '{source}' is a URI; only files inside the SSP are read")
            continue
        path = (base / source).resolve()
        if not path.is_file():
            problems.append(f"{at(ssd, binding)}: parameter source '{source}' not found in the SSP")
            continue
        try:
            root = parse(path)
        except ValueError as exc:
            problems.append(f"{at(ssd, binding)}: {exc}")
            continue
        if name_of(root) != "ssv:ParameterSet":
            problems.append(f"{at(path, root)}: expected an ssv:ParameterSet, found {name_of(root)}")
            continue
        out += _parameter_set(root, path, prefix, problems)
    return out


def _parameter_set(pset: Any, file: Path, prefix: str, problems: list[str]) -> list[Value]:
    values: list[Value] = []
    params = pset.find(q("ssv:Parameters"))
    for p in params if params is not None else []:
        if name_of(p) != "ssv:Parameter":
            continue
        name = p.get("name", "")
        typed = [c for c in p if name_of(c).startswith("ssv:") and name_of(c)[4:] in VALUE_TYPES]
        if not typed:
            kinds = [name_of(c) for c in p if isinstance(c.tag, str)]
            problems.append(f"{at(file, p)}: parameter '{name}' has no value of a supported type "
                            f"(found {kinds}; supported: {', '.join(sorted(VALUE_TYPES))})")
            continue
        try:
            value = typed_value(name_of(typed[0])[4:], typed[0].get("value"))
        except ValueError as exc:
            problems.append(f"{at(file, typed[0])}: parameter '{name}': {exc}")
            continue
        values.append(Value(prefix + name, value, at(file, p)))
    return values
