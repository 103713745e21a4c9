"""Native blocks: a block whose step is a C function, which the native core calls with no Python.

Why: in the native core (:mod:`pysim.cosim.native`) a tick of FMUs costs about 2 us; a Python
block's step, however cheap its arithmetic, adds its interpreter's call and its ``u.tolist()``,
and generated C called through ctypes adds a foreign call (~1.5 us for a controller's law).  A
native block gives the core a C function and the address of its state; the core gathers ``u``
and calls it in its stretch of ticks, and a stretch without Python blocks runs with the GIL
released.

The engine knows nothing of what the function computes.  A block offers one by an optional
method of the block protocol (:mod:`pysim.cosim.blocks`)::

    def native_step(self) -> NativeStep | None   # after reset: the C step, or None (stay Python)

and the C function has one signature::

    int step(void *state, double t, const double *u, double *y);  /* 0, or an error code */

with ``u``/``y`` ordered like the block's ``inputs``/``outputs`` and ``y`` written in place, as
the Python ``step``.  ``state`` is the block's own C struct (parameters and memory), owned by
the block as a ctypes object.  A nonzero code stops the run: the caller raises the exception the
block's ``error(code, u)`` makes, as a :class:`~pysim.cosim.errors.BlockError` naming the block
and the time, so a native block fails with the same message as its Python twin.

The block's Python ``step`` should call the same function (``NativeStep.__call__``): then the
Python loop (``native=False``), the master's initialization and the native core run one code
and one state, and the traces are the same bit for bit.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

_LIBRARIES: dict[str, Any] = {}  # one CDLL per shared object and process: loading is not per run


def library(path: Path) -> Any:
    """The shared object at ``path``, loaded once per process."""
    key = str(path)
    lib = _LIBRARIES.get(key)
    if lib is None:
        lib = _LIBRARIES[key] = ctypes.CDLL(key)
    return lib


@dataclass(eq=False)
class NativeStep:
    """A block's C step: ``symbol`` of ``library``, called on ``state`` (see module docstring)."""

    library: Path
    symbol: str
    state: Any  # a ctypes object (Structure or array): its address is the function's first argument
    error: Callable[[int, np.ndarray], BaseException]
    _fn: Any = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lib = library(self.library)
        try:
            fn = getattr(lib, self.symbol)
        except AttributeError:
            raise ValueError(f"native block: {self.library} has no function '{self.symbol}'") from None
        fn.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p]
        fn.restype = ctypes.c_int
        self._fn = fn
        self._state = ctypes.addressof(self.state)
        self._bound: tuple[Any, Any, int, int] = (None, None, 0, 0)

    @property
    def function(self) -> int:
        """The C function's address (what the native core calls)."""
        return int(ctypes.cast(self._fn, ctypes.c_void_p).value or 0)

    @property
    def state_address(self) -> int:
        return self._state

    def __call__(self, t: float, u: np.ndarray, y: np.ndarray) -> None:
        """The block protocol's ``step`` through ctypes: the Python loop's way to the same C."""
        bu, by, pu, py = self._bound
        if u is not bu or y is not by:  # the master passes the same two buffers every tick
            bu, by, pu, py = self._bound = (u, y, u.ctypes.data, y.ctypes.data)
        rc = self._fn(self._state, t, pu, py)
        if rc:
            raise self.error(rc, u)
