"""``[include] ssp = "plant.ssp"``: a TOML system built around an SSP.

The SSP's components, connections and parameter values come first; the TOML file adds its own
components (the Python controller, say) and connections to the SSP's components by their SSP
names, and may add to an SSP component's table (``roles``, ``starts``, ``parameters``, ``start``,
how it runs), its values winning over the SSP's.  Its [simulation] wins over the SSP's
DefaultExperiment.  The FMU itself stays the SSP's: swap it with ``--fmu NAME=path.fmu``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pysim.cosim.errors import SystemFileError
from pysim.cosim.ssp.reader import read_ssp

INCLUDE_KEYS = {"ssp"}
MERGED_TABLES = ("parameters", "start", "roles", "starts")


def include(data: dict[str, Any], base_dir: Path, source: str) -> tuple[dict[str, Any], set[tuple[str, str, str]]]:
    """``data`` with its [include] replaced by what the SSP brings (see module docstring), and the
    (component, table, key) of each value that only the SSP gives: like an FMU's own start values,
    a start provider ([initial]) may replace them without the refusal a value set by hand gets."""
    table = data.pop("include")
    if not isinstance(table, dict) or set(table) != INCLUDE_KEYS or not isinstance(table.get("ssp"), str):
        raise SystemFileError(source, [f"[include] takes one key, ssp = \"path/to/system.ssp\" (relative to this file); "
                                       f"got {table!r}"])
    path = Path(table["ssp"]).expanduser()
    path = path if path.is_absolute() else base_dir / path
    if not path.exists():
        raise SystemFileError(source, [f"[include] ssp: {path} not found"])
    ssp, _ = read_ssp(path)
    problems: list[str] = []
    own = data.get("components", {})
    if not isinstance(own, dict):
        own = {}
    comps: dict[str, Any] = {}
    brought: set[tuple[str, str, str]] = set()
    for name, entry in ssp["components"].items():
        for table_name in ("start", "parameters"):
            if isinstance(entry.get(table_name), dict):
                brought |= {(name, table_name, key) for key in entry[table_name]}
        extra = own.get(name)
        if isinstance(extra, dict):
            if "fmu" in extra or "block" in extra or "component" in extra:
                problems.append(f"components.{name}: '{name}' is a component of {path.name}; add to its table "
                                f"({', '.join(MERGED_TABLES)}, interface options) but do not redeclare it "
                                f"(swap its FMU with --fmu {name}=path.fmu)")
                continue
            entry = dict(entry)
            for key, value in extra.items():
                if isinstance(value, dict):
                    brought -= {(name, key, k) for k in value}
                if key in MERGED_TABLES and isinstance(value, dict) and isinstance(entry.get(key, {}), dict):
                    entry[key] = {**entry.get(key, {}), **value}
                else:
                    entry[key] = value
        comps[name] = entry
    if problems:
        raise SystemFileError(source, problems)
    comps.update({k: v for k, v in own.items() if k not in comps})
    data["components"] = comps
    own_connections = data.get("connections", [])
    data["connections"] = ssp["connections"] + (own_connections if isinstance(own_connections, list) else [own_connections])
    if "order" in ssp:
        blocks = [k for k, v in own.items() if isinstance(v, dict) and "block" in v]
        data["order"] = ssp["order"] + list(data.get("order", blocks))
    sim = data.setdefault("simulation", {})
    if isinstance(sim, dict):
        for key, value in ssp.get("simulation", {}).items():
            sim.setdefault(key, value)
    return data, brought
