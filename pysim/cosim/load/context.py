"""What every loading stage shares: the raw tables, the problems found so far, the components
loaded, and the few helpers more than one stage uses.

Why one object passed around rather than a class with a method per check: each stage (a kind of
component, the wiring, the recording) lives in its own module and reads what the earlier ones
left here; problems are collected, not raised one by one, so that a file with three mistakes
gets one message listing all three.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pysim.cosim.component import Variable
from pysim.cosim.errors import SystemFileError
from pysim.cosim.plugins import import_target, listing
from pysim.cosim.spec import BlockSpec, ClassSpec, FMUSpec


class Context:
    """The loader's state.  ``components`` holds the stepped components first (FMUs and Python
    component classes, in file order), then the blocks (in file order): blocks load second, as a
    block's model_from may name a component declared after it.  ``stepped`` and ``blocks`` are the
    same specs split by kind, filled as they load, so no stage has to sort them again."""

    def __init__(self, data: dict[str, Any], base_dir: Path, source: str, fmu_dir: Path) -> None:
        self.data = data
        self.base_dir = base_dir
        self.source = source
        self.fmu_dir = fmu_dir
        self.problems: list[str] = []
        self.warnings: list[str] = []
        self.components: dict[str, FMUSpec | BlockSpec | ClassSpec] = {}
        self.stepped: dict[str, FMUSpec | ClassSpec] = {}
        self.blocks: dict[str, BlockSpec] = {}
        self.broken: set[str] = set()  # declared but failed to load: no follow-on errors about them
        self.overridden: set[tuple[str, str]] = set()  # (component, key) given as overrides (--set)
        self.from_ssp: set[tuple[str, str, str]] = set()  # (component, table, key) only an included SSP gives

    def add_stepped(self, spec: FMUSpec | ClassSpec) -> None:
        self.components[spec.name] = self.stepped[spec.name] = spec

    def add_block(self, spec: BlockSpec) -> None:
        self.components[spec.name] = self.blocks[spec.name] = spec

    def fail_if_new(self, mark: int) -> None:
        if len(self.problems) > mark:
            self.fail_if_problems()

    def fail_if_problems(self) -> None:
        if self.problems:
            raise SystemFileError(self.source, self.problems)

    def unknown_keys(self, name: str, table: Mapping[str, Any], keys: set[str], kind: str,
                     hints: Mapping[str, str] | None = None) -> None:
        """A component table's keys its kind does not take, listed with the ones it does, and the
        hint for each unknown key that has one (a key another kind takes, say)."""
        unknown = set(table) - keys
        if unknown:
            extra = "".join(text for key, text in (hints or {}).items() if key in unknown)
            self.problems.append(f"component '{name}': unknown keys {sorted(unknown)}; allowed for {kind}: "
                                 f"{listing(keys)}{extra}")

    def values(self, where: str, values: Any, numbers_only: bool = False) -> dict[str, Any]:
        """A table of name = value (floats only if ``numbers_only``), or a problem noted."""
        if not isinstance(values, dict):
            self.problems.append(f"{where} must be a table of name = value")
            return {}
        if numbers_only:
            out = {}
            for k, v in values.items():
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    self.problems.append(f"{where}.{k} must be a number, got {v!r}")
                else:
                    out[k] = float(v)
            return out
        return dict(values)

    def plugin(self, table: Any, section: str, key: str, rest: str, what: str) -> tuple[str, type] | None:
        """(target, class) of a table naming its class with ``key = "module:Class"``, or a problem noted."""
        if not isinstance(table, dict):
            self.problems.append(f"[{section}] must be a table: {key} = \"module:Class\", {rest}")
            return None
        if key not in table:
            self.problems.append(f"[{section}] needs {key} = \"module:Class\" ({what}) and {rest} "
                                 "(see docs/system-format.md)")
            return None
        cls, problem = import_target(table[key], f"[{section}] {key}")
        if problem:
            self.problems.append(f"[{section}]: {problem}")
            return None
        return table[key], cls

    def component_ref(self, text: Any, where: str, what: str) -> tuple[str, str, Any] | None:
        """``"component.variable"`` -> (component, variable, its spec), or a problem noted."""
        if not isinstance(text, str) or "." not in text:
            self.problems.append(f"{where}: {what} \"component.variable\", got {text!r}")
            return None
        comp, name = split_ref(text, list(self.components)) or text.partition(".")[::2]
        spec = self.components.get(comp)
        if spec is None:
            self.problems.append(f"{where}: no component '{comp}'; components: {listing(self.components)}")
            return None
        return comp, name, spec


def split_ref(text: str, names: Sequence[str]) -> tuple[str, str] | None:
    """``"component.variable"`` -> (component, variable), the longest component name winning:
    component names may hold dots (an SSP's nested systems flattened: ``Sub.Motor``), variable
    names too (``body.frame_a.r[1]``)."""
    best = None
    for name in names:
        if text.startswith(name + ".") and len(text) > len(name) + 1 and (best is None or len(name) > len(best)):
            best = name
    if best is None:
        comp, dot, rest = text.partition(".")
        return (comp, rest) if dot and comp and rest else None
    return best, text[len(best) + 1:]


def array_hint(variables: Mapping[str, Variable], name: str) -> str:
    """`` ('w' is an array: name its elements, w[1] .. w[3])`` when ``name`` is one (FMI 3.0), else ""."""
    elements = [v for v in variables if v.startswith(f"{name}[")]
    return f" ('{name}' is an array: name its elements, {elements[0]} .. {elements[-1]})" if elements else ""
