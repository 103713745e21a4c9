"""Minimal TOML writer for the resolved system description.

Why our own: the standard library reads TOML (``tomllib``) but cannot write
it, and the run folder must contain the exact system that was simulated
(``system.toml``, after CLI overrides and path resolution) in the same format
the user wrote, so it can be re-run as is.  Only what a system description
contains is supported: tables, arrays of tables, and values that are strings,
booleans, ints, floats (including nan/inf), arrays and inline tables of those.
"""

from __future__ import annotations

import math
from typing import Any

_BARE_KEY = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")


def _key(k: str) -> str:
    return k if k and set(k) <= _BARE_KEY else _string(k)


def _string(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
    return f'"{out}"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # shortest round-trip form
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML: {v!r}")


def dumps(data: dict[str, Any], header: str = "") -> str:
    """Serialise ``data``: scalar/inline keys first, then sub-tables, then arrays of tables."""
    lines: list[str] = [f"# {line}" for line in header.splitlines()]

    def emit(table: dict[str, Any], prefix: str) -> None:
        top = not prefix  # top-level sections are always [tables], for readability
        scalars = {k: v for k, v in table.items()
                   if not (_is_table(v) or (top and isinstance(v, dict))) and not _is_table_array(v)}
        for k, v in scalars.items():
            lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in table.items():
            if _is_table(v) or (top and isinstance(v, dict)):
                name = f"{prefix}{_key(k)}"
                if any(not _is_table(x) for x in v.values()) or not v:
                    # a header only when it has own keys: [components] alone would just be noise
                    lines.append("")
                    lines.append(f"[{name}]")
                emit(v, name + ".")
        for k, v in table.items():
            if _is_table_array(v):
                name = f"{prefix}{_key(k)}"
                for item in v:
                    lines.append("")
                    lines.append(f"[[{name}]]")
                    emit(item, name + ".")

    emit(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def _is_table(v: Any) -> bool:
    # Small flat dicts (parameters = {...}) read better inline; nested dicts become tables.
    return isinstance(v, dict) and (len(v) > 4 or any(isinstance(x, dict) for x in v.values()))


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)
