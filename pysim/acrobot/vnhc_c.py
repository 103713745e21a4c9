"""The VNHC torque law (eq. 14) as generated C, through the CasADi path the FMU exporter uses.

Why: the Python controller's step is ~85 float operations of interpreted arithmetic, the largest
cost left in the Fig. 5 loop once the FMU calls are in C (see pysim.cosim.native).  The same
lines of :func:`pysim.acrobot.vnhc._constraint_terms`,
given CasADi's cos/sin/atan instead of math's, build a symbolic expression; CasADi writes it as
plain C, compiled once per set of constants and cached under ``build/vnhc/``.  The Python
controller stays the reference (tests compare the two); this one is used only when asked for
(``parameters = { mode = "torque", generated = true }``).
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from pysim.acrobot.vnhc import _constraint_terms

CACHE_DIR = Path(__file__).resolve().parents[2] / "build" / "vnhc"
NAME = "vnhc_torque"
CFLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off"]


def torque_law(plant: tuple[float, ...], qbar: float, kp: float, kd: float, tau_max: float) -> Any:
    """CasADi function u = (q_u, q_a, dq_u, dq_a, I) -> (tau, p_u, e), the block's torque mode."""
    import casadi as ca

    u = ca.SX.sym("u", 5)
    q_u, q_a, dq_u, dq_a, I = (u[i] for i in range(5))
    k0, k1, k2, gu, ga = plant
    e, de, E, H, p_u = _constraint_terms(k0, k1, k2, gu, ga, qbar, I, q_u, q_a, dq_u, dq_a,
                                         cos=ca.cos, sin=ca.sin, atan=ca.atan)
    tau = -(E + kp * e + kd * de) / H
    if math.isfinite(tau_max):
        tau = ca.fmin(ca.fmax(tau, -tau_max), tau_max)
    return ca.Function(NAME, [u], [ca.vertcat(tau, p_u, e)])


def compiled(fn: Any) -> Path:
    """The shared library of ``fn``'s generated C (built once, cached by the source's hash)."""
    import casadi as ca

    from fmus.build import BuildError, c_compiler

    with tempfile.TemporaryDirectory(prefix="pysim-vnhc-") as tmp:
        gen = ca.CodeGenerator(f"{NAME}.c", {"with_header": False, "casadi_int": "long long",
                                             "casadi_real": "double"})
        gen.add(fn)
        gen.generate(tmp + "/")
        source = Path(tmp) / f"{NAME}.c"
        digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
        lib = CACHE_DIR / f"{NAME}-{digest}.so"
        if lib.is_file():
            return lib
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        partial = lib.with_name(f".{lib.name}.{os.getpid()}.partial")
        proc = subprocess.run([c_compiler(), *CFLAGS, str(source), "-o", str(partial)], capture_output=True, text=True)
        if proc.returncode != 0:
            partial.unlink(missing_ok=True)
            raise BuildError(f"compiling the generated VNHC controller failed:\n{proc.stderr}")
        os.replace(partial, lib)  # atomic: parallel runs never load half a library
    return lib


class GeneratedTorqueLaw:
    """The compiled law bound to one pair of numpy buffers: each call is one foreign call."""

    def __init__(self, plant: tuple[float, ...], qbar: float, kp: float, kd: float, tau_max: float) -> None:
        fn = torque_law(plant, qbar, kp, kd, tau_max)
        self._lib = ctypes.CDLL(str(compiled(fn)))
        self._fn = ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(getattr(self._lib, NAME), ctypes.c_void_p).value)
        self._arg = (ctypes.c_void_p * max(1, fn.sz_arg()))()
        self._res = (ctypes.c_void_p * max(1, fn.sz_res()))()
        self._iw = (ctypes.c_longlong * max(1, fn.sz_iw()))()
        self._w = (ctypes.c_double * max(1, fn.sz_w()))()
        self._args = (ctypes.c_void_p(ctypes.addressof(self._arg)), ctypes.c_void_p(ctypes.addressof(self._res)),
                      ctypes.c_void_p(ctypes.addressof(self._iw)), ctypes.c_void_p(ctypes.addressof(self._w)),
                      ctypes.c_int(0))
        self.u: Any = None
        self.y: Any = None

    def bind(self, u: Any, y: Any) -> None:
        """Read from ``u`` and write to ``y`` (float64 numpy buffers, kept alive by the caller)."""
        self.u, self.y = u, y
        self._arg[0] = u.ctypes.data
        self._res[0] = y.ctypes.data

    def __call__(self) -> None:
        if self._fn(*self._args):
            raise RuntimeError("the generated VNHC controller returned an error")
