"""The supervisors' step as compiled C, a native block (``supervisor_block.c``).

Why C written by hand and not generated: a supervisor is bookkeeping of sampled crossings and a
three-way rule, with no equations for CasADi to write out; its C is the Python step's lines with
Python's float semantics kept (see the C file).  The Python supervisor stays the reference, and
tests/test_native_blocks.py holds the two to the same decisions and traces bit for bit.  Built once
per machine under ``build/supervisor/`` (named by a hash of the C and the compiler), loaded once
per process.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pysim.cosim.native_block import NativeStep, library

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "supervisor_block.c"
CACHE_DIR = HERE.parents[1] / "build" / "supervisor"
CFLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror"]
KINDS = ("oscillation", "rotation")
MODES = ("inject", "dissipate", "straight")
TRIGGERS = ("p_u=0", "|q_u|=pi", "q_u=0")
LOG_FIELDS = 6


class SupState(ctypes.Structure):
    """supervisor_block.c's SupState, field for field."""

    _fields_ = [("kind", ctypes.c_int32), ("mode", ctypes.c_int32), ("delta", ctypes.c_double),
                ("target", ctypes.c_double), ("I_mode", ctypes.c_double * 3), ("I", ctypes.c_double),
                ("t", ctypes.c_double), ("q_raw", ctypes.c_double), ("q", ctypes.c_double), ("p", ctypes.c_double),
                ("log", ctypes.POINTER(ctypes.c_double)), ("n_log", ctypes.c_int64), ("cap_log", ctypes.c_int64)]


@functools.lru_cache(maxsize=1)
def shared_object() -> Path:
    """The compiled supervisor_block.c (built once per machine, atomically)."""
    from fmus.build import BuildError, c_compiler

    cc = c_compiler()
    digest = hashlib.sha256(SOURCE.read_bytes() + repr((cc, CFLAGS)).encode()).hexdigest()[:16]
    lib = CACHE_DIR / f"supervisor-{digest}.so"
    if not lib.is_file():
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        partial = lib.with_name(f".{lib.name}.{os.getpid()}.partial")
        cmd = [cc, *CFLAGS, str(SOURCE), "-o", str(partial), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            partial.unlink(missing_ok=True)
            raise BuildError(f"compiling the native supervisor failed:\n{' '.join(cmd)}\n{proc.stderr}")
        os.replace(partial, lib)
    return lib


class NativeSupervisor:
    """One supervisor's C state and step; frees the decision log the C grew when it goes."""

    def __init__(self, kind: str, delta: float, target: float, I_by_mode: dict[str, float],
                 error: Callable[[int, np.ndarray], BaseException]) -> None:
        path = shared_object()
        self._free = library(path).supervisor_free
        self._free.argtypes, self._free.restype = [ctypes.c_void_p], None
        self.state = SupState(KINDS.index(kind), MODES.index("straight"), delta, target,
                              (ctypes.c_double * 3)(*(I_by_mode[m] for m in MODES)))
        self.step = NativeStep(path, "supervisor_step", self.state, error)

    def restart(self, t: float, q_raw: float, q: float, p: float, mode: str, I: float) -> None:
        """The state after the Python reset's initial decision; the log emptied."""
        st = self.state
        self._free(ctypes.byref(st))
        st.t, st.q_raw, st.q, st.p, st.mode, st.I = t, q_raw, q, p, MODES.index(mode), I

    def decisions(self) -> list[dict[str, Any]]:
        """The C's log as _Supervisor's log entries."""
        st = self.state
        rows = np.ctypeslib.as_array(st.log, shape=(st.n_log * LOG_FIELDS,)).reshape(-1, LOG_FIELDS) if st.n_log else []
        I_mode = list(st.I_mode)
        return [{"t": float(t), "q_u": float(q), "p_u": float(p), "mode": MODES[int(m)], "I": I_mode[int(m)],
                 "trigger": TRIGGERS[int(g)], "value": float(v)} for t, q, p, m, g, v in rows]

    def __del__(self) -> None:
        try:
            self._free(ctypes.byref(self.state))
        except Exception:  # pragma: no cover - interpreter shutdown
            pass
