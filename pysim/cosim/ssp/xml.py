"""The SSP namespaces and the small XML helpers every SSP module shares.

Why line numbers everywhere: a refused SSP is usually a file from another tool, opened in an
editor to be fixed; "SystemStructure.ssd line 42: ..." takes the user to the element."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lxml import etree

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}
PREFIX_OF = {uri: p for p, uri in NS.items()}
VERSIONS = ("1.0", "2.0")

REAL_TYPES = {"Real", "Float64", "Float32"}
INTEGER_TYPES = {"Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"}
VALUE_TYPES = REAL_TYPES | INTEGER_TYPES | {"Boolean", "String", "Enumeration"}


def q(tag: str) -> str:
    """``"ssd:System"`` -> lxml's ``{uri}System``."""
    prefix, _, local = tag.partition(":")
    return f"{{{NS[prefix]}}}{local}"


def name_of(el: Any) -> str:
    """An element's tag as written in SSP files (``ssd:System``), whatever prefix the file used."""
    tag = el.tag if isinstance(el.tag, str) else ""
    if tag.startswith("{"):
        uri, _, local = tag[1:].partition("}")
        return f"{PREFIX_OF.get(uri, uri)}:{local}"
    return tag


def parse(path: Path) -> Any:
    """The root element; raises ValueError naming the XML problem and its line."""
    try:
        return etree.parse(str(path)).getroot()
    except etree.XMLSyntaxError as exc:
        raise ValueError(f"{path.name} is not well-formed XML: {exc}") from None
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None


def at(path: Path | str, el: Any) -> str:
    """``"SystemStructure.ssd line 12"``."""
    return f"{Path(path).name} line {el.sourceline}"


def typed_value(type_name: str, text: str | None) -> Any:
    """An ssv value as the Python value an override takes; raises ValueError."""
    if text is None:
        raise ValueError("has no value attribute")
    if type_name in REAL_TYPES:
        return float(text)
    if type_name in INTEGER_TYPES:
        return int(text)
    if type_name == "Boolean":
        if text.strip() in ("true", "1"):
            return True
        if text.strip() in ("false", "0"):
            return False
        raise ValueError(f"Boolean value must be true or false, got {text!r}")
    return text
