"""Every error the engine raises, in one place, each able to cross a process boundary.

Why pickling matters: a batch worker sends a failed run's error back to the parent.  Python
pickles an exception as ``cls(*self.args)``, which breaks for any exception whose ``__init__``
takes other arguments than its message; each class here therefore reduces to its own
constructor arguments, so it unpickles intact (message, component, time and FMU log included).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class SystemFileError(ValueError):
    """The system description is invalid; the message lists every problem found."""

    def __init__(self, source: str, problems: Sequence[str]) -> None:
        self.source = source
        self.problems = list(problems)
        head = f"invalid system description {source}:" if source else "invalid system description:"
        super().__init__(head + "".join(f"\n  - {p}" for p in self.problems))

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.source, self.problems))


class ComponentError(RuntimeError):
    """A component call failed; says which component, when, and what it logged."""

    def __init__(self, component: str, time: float | None, function: str, status: int, log: Sequence[str],
                 detail: str = "") -> None:
        self.component = component
        self.time = time
        self.function = function
        self.status = status
        self.log = list(log)
        self.detail = detail
        status_name = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
        when = f" at t={time:.6g} s" if time is not None else ""
        prefix = function[:4] if function[:3] == "fmi" and function[3:4] in ("1", "3") else "fmi2"
        text = f"component '{component}': {function} returned {prefix}{status_name}{when}"
        if detail:
            text += f": {detail}"
        if self.log:
            text += "\n  log (last messages):\n    " + "\n    ".join(self.log[-20:])
        else:
            text += " (the component logged nothing)"
        super().__init__(text)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.component, self.time, self.function, self.status, self.log, self.detail))


class BlockError(RuntimeError):
    """A Python block raised; names the block, the time and the original exception."""

    def __init__(self, component: str, time: float, exc: BaseException | str) -> None:
        self.component = component
        self.time = time
        self.cause_text = exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}"
        super().__init__(f"block '{component}' raised at t={time:.6g} s: {self.cause_text}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.component, self.time, self.cause_text))


class RunFolderError(RuntimeError):
    """The output folder cannot take this run (in use, holds another run, not writable, disk full)."""

    def __init__(self, folder: str, problem: str) -> None:
        self.folder = folder
        self.problem = problem
        super().__init__(f"output folder {folder}: {problem}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.folder, self.problem))


class RunInterrupted(BaseException):
    """Ctrl-C, SIGTERM or SIGHUP during a run: handled like KeyboardInterrupt (a BaseException,
    so no ``except Exception`` in user code swallows it)."""

    def __init__(self, signal_name: str = "SIGINT") -> None:
        self.signal_name = signal_name
        super().__init__(f"interrupted by {signal_name}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.signal_name,))
