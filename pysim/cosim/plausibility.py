"""Load-time plausibility: the checks a value's type cannot make.

Why here and not in the system builder: these are about what a run *will do* with values that
are each well-typed (a start of NaN, a stop_time of 1e12 s), and they sit in front of the
builder so that its own error (a provider's "math domain error" on an infinite start) never
is the first word the user sees.

* Starts must be finite: ``[initial]`` settings (from the file or ``initial.X`` overrides) and
  every FMU start value after the build (the file's ``start`` tables, overrides, and what an
  ``[initial]`` provider computed).  A NaN or infinite state is never a meaningful start.
* A run whose trace would take more than ``TRACE_MEMORY_WARN_BYTES`` of memory is warned about
  (not refused: a soak run may mean it), naming the tick count and the estimate; the whole trace
  is held in memory for the result, 8 bytes per recorded value and row.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from pysim.cosim.errors import SystemFileError

TRACE_MEMORY_WARN_BYTES = 1 << 30  # 1 GiB: a 500 Hz run of 12 signals reaches it after ~39 h simulated
CSV_BYTES_PER_VALUE = 20  # a shortest round-trip double and its comma, on average (Fig. 5's trace.csv: 19.6)


def checked_overrides(overrides: Any) -> dict[str, Any]:
    """``overrides`` as a dict, or TypeError naming what was given and the form expected."""
    if overrides is None:
        return {}
    if not isinstance(overrides, Mapping):
        hint = (" (the CLI's --set syntax; in Python write {\"a\": 1})" if isinstance(overrides, str) and "=" in overrides
                else "")
        raise TypeError(f"overrides must be a mapping of \"component.name\" to a value, e.g. "
                        f"{{\"plant.b_u\": 0.001}}; got {type(overrides).__name__} {overrides!r:.60}{hint}")
    bad = [k for k in overrides if not isinstance(k, str)]
    if bad:
        raise TypeError(f"override keys must be strings \"component.name\"; got {bad!r:.80}")
    return dict(overrides)


def _non_finite(value: Any) -> bool:
    return isinstance(value, float) and not math.isfinite(value)


def check_initial_settings(source: str, data: Mapping[str, Any] | None, overrides: Mapping[str, Any]) -> None:
    """Refuse non-finite ``[initial]`` settings (file or ``initial.X`` overrides) before the provider sees them."""
    problems = []
    table = data.get("initial") if isinstance(data, Mapping) else None
    if isinstance(table, Mapping):
        for key, value in table.items():
            if _non_finite(value) and f"initial.{key}" not in overrides:
                problems.append(f"[initial] {key} = {value}: a start must be a finite number")
    for key, value in overrides.items():
        if key.startswith("initial.") and _non_finite(value):
            problems.append(f"override {key} = {value}: a start must be a finite number")
    if problems:
        raise SystemFileError(source, problems)


def check_starts(system: Any) -> None:
    """Refuse non-finite start values of the built system's FMUs (whoever set them)."""
    problems = [f"component '{name}': start {var} = {value} is not a finite number (from the file's start table, "
                f"an override or the [initial] provider); give a finite start"
                for name, spec in system.fmus.items() for var, value in spec.start.items() if _non_finite(value)]
    if problems:
        raise SystemFileError(system.source, problems)


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def size_warning(system: Any) -> str | None:
    """A warning when the trace would take more than TRACE_MEMORY_WARN_BYTES (see module docstring)."""
    columns = 1 + len(system.recording)
    values = (system.n_ticks + 1) * columns
    memory = values * 8
    if memory <= TRACE_MEMORY_WARN_BYTES:
        return None
    return (f"{system.n_ticks:.4g} ticks (stop_time {system.stop_time:g} s / step {system.step:g} s): the trace would "
            f"take {_size(memory)} of memory ({columns} columns of 8 bytes a tick) and about "
            f"{_size(values * CSV_BYTES_PER_VALUE)} as trace.csv, more than the {_size(TRACE_MEMORY_WARN_BYTES)} this "
            "warning starts at; if that is not meant, shorten stop_time, lengthen step or record fewer signals")
