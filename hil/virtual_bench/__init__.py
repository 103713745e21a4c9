"""The virtual bench: the SUGAR bench's stand-in on a pseudo-terminal (``python -m hil.virtual_bench``).
``spawn(...)`` starts one as a child process and returns its pty path (for the bridge and tests)."""

from .spawn import BenchProcess, spawn

__all__ = ["BenchProcess", "spawn"]
