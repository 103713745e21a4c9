"""Firmware in the loop: the bench firmware's ELF on an emulated ATmega2560 (simavr), its encoder and
Dynamixel servo emulated at the pins, the plant from the project's FMUs; the host sees a pty.

``spawn(q_u=0.39, stall_after=1.0)`` starts one as a child process and returns an
``EmulatorProcess`` with the same interface as the virtual bench's ``BenchProcess`` (``path``,
``log_text()``, ``stop()``, a context manager): what ``port = "emulated"`` starts for a run.
"""

__all__ = ["EmulatorProcess", "emulator_available", "spawn"]


def __getattr__(name: str):
    # lazy, so that ``python -m hil.emulator.build`` does not import its own module twice
    if name in __all__:
        from . import launcher

        return getattr(launcher, name)
    raise AttributeError(f"module 'hil.emulator' has no attribute {name!r}")
