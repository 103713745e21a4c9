"""Modelica unit strings -> SI base-unit exponents, for the FMU's <UnitDefinitions>.

FMI tools compare units by their base-unit exponents, so "N.m" and "J" are told apart only by
name while both map to kg.m2.s-2. Modelica's unit syntax: factors joined by '.', one '/',
parentheses, integer exponents written after the symbol ("m2", "s-1").
"""

from __future__ import annotations

import re

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# Derived units used in mechanics and controls, in base-unit exponents.
DERIVED: dict[str, dict[str, int]] = {
    "N": {"kg": 1, "m": 1, "s": -2},
    "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "Hz": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "1": {},
}

_FACTOR = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


class UnitError(ValueError):
    """A unit string the exporter cannot read; the message names it."""


def _parse(text: str, unit: str) -> dict[str, int]:
    text = text.strip()
    if text.startswith("(") and text.endswith(")") and text.count("(") == 1:
        text = text[1:-1]
    if "/" in text:
        num, _, den = text.partition("/")
        result = _parse(num, unit) if num.strip() not in ("", "1") else {}
        for k, v in _parse(den, unit).items():
            result[k] = result.get(k, 0) - v
        return result
    result: dict[str, int] = {}
    for factor in text.split("."):
        if factor == "1":
            continue
        match = _FACTOR.match(factor)
        if not match:
            raise UnitError(f"cannot read unit {unit!r}: bad factor {factor!r}")
        symbol, exponent = match.group(1), int(match.group(2) or 1)
        if symbol in BASE:
            exps = {symbol: 1}
        elif symbol in DERIVED:
            exps = DERIVED[symbol]
        else:
            raise UnitError(f"cannot read unit {unit!r}: unknown symbol {symbol!r} (known: {', '.join(BASE + tuple(DERIVED))})")
        for k, v in exps.items():
            result[k] = result.get(k, 0) + v * exponent
    return result


def base_exponents(unit: str) -> dict[str, int]:
    """Exponents of the SI base units (plus rad) of a Modelica unit string, zeros dropped."""
    return {k: v for k, v in _parse(unit, unit).items() if v}


def per_second(unit: str) -> str:
    """The unit of a time derivative, written from base exponents ("rad" -> "rad/s", "rad/s" -> "rad/s2")."""
    exps = base_exponents(unit)
    exps["s"] = exps.get("s", 0) - 1
    num = ".".join(k if v == 1 else f"{k}{v}" for k, v in exps.items() if v > 0) or "1"
    den = ".".join(k if v == -1 else f"{k}{-v}" for k, v in exps.items() if v < 0)
    return f"{num}/{den}" if den else num
