"""Wall time spent inside chosen functions while a benchmark runs, by wrapping them for a while.

Why: a benchmark that splits a run into its parts (bench_batch.py's per-run overhead, bench_gym.py's
share of a reset that instance reuse could save) times the parts where the engine calls them,
without instrumenting the engine itself.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def timed_calls(targets: Iterable[tuple[str, Any, str]]) -> Iterator[dict[str, float]]:
    """Wrap ``getattr(owner, attr)`` for each (key, owner, attr) so that its calls add their wall
    time to ``spent[key]`` (several targets may share a key); yields ``spent`` and restores every
    original on exit."""
    spent: dict[str, float] = {}
    saved: list[tuple[Any, str, Any]] = []

    def wrap(key: str, fn: Any) -> Any:
        def timed(*args: object, **kwargs: object) -> object:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[key] = spent.get(key, 0.0) + time.perf_counter() - t0

        return timed

    try:
        for key, owner, attr in targets:
            fn = getattr(owner, attr)
            saved.append((owner, attr, fn))
            setattr(owner, attr, wrap(key, fn))
        yield spent
    finally:
        for owner, attr, fn in reversed(saved):
            setattr(owner, attr, fn)
