"""The VNHC controller as generated C, a native block, through the CasADi path the FMU exporter uses.

Why: the Python controller's step is ~85 float operations of interpreted arithmetic, the largest
cost left in the Fig. 5 loop once the FMU calls are in C.  The same lines of
:func:`pysim.acrobot.vnhc._constraint_terms` (torque mode) and
:func:`pysim.acrobot.vnhc._setpoint_terms` (setpoint mode), given CasADi's cos/sin/atan instead
of math's, build a symbolic expression; CasADi writes it as plain C, compiled with the block's
bookkeeping (``vnhc_block.c``) once per set of constants and cached under ``build/vnhc/``.  The
result is a :class:`pysim.cosim.native_block.NativeStep`: the native core calls it with no
Python, the Python loop through ctypes.  The Python controller stays the reference (tests
compare the two); this one is used when asked for (``parameters = { generated = true }``).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import math
import os
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pysim.acrobot.vnhc import _constraint_terms, _setpoint_terms
from pysim.cosim.native_block import NativeStep, library

HERE = Path(__file__).resolve().parent
BLOCK_SOURCE = HERE / "vnhc_block.c"
CACHE_DIR = HERE.parents[1] / "build" / "vnhc"
NAME = "vnhc_law"  # the generated function's name, which vnhc_block.c calls
SYMBOLS = {"torque": "vnhc_torque_step", "setpoint": "vnhc_setpoint_step"}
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


def setpoint_law(plant: tuple[float, ...], qbar: float) -> Any:
    """CasADi function (u, p_u_prev) -> (q_a_ref before the servo's range, p_u, h), setpoint mode."""
    import casadi as ca

    u = ca.SX.sym("u", 5)
    p_u_prev = ca.SX.sym("p_u_prev")
    _, q_a, dq_u, dq_a, I = (u[i] for i in range(5))
    k0, k1, k2, _, _ = plant
    ref, p_u, h = _setpoint_terms(k0, k1, k2, qbar, I, q_a, dq_u, dq_a, p_u_prev, cos=ca.cos, atan=ca.atan)
    return ca.Function(NAME, [u, p_u_prev], [ca.vertcat(ref, p_u, h)])


def compiled(fn: Any, lib: Path) -> Path:
    """``lib``: the shared library of ``fn``'s generated C and vnhc_block.c (built once)."""
    import casadi as ca

    from fmus.build import BuildError, c_compiler

    with tempfile.TemporaryDirectory(prefix="pysim-vnhc-") as tmp:
        gen = ca.CodeGenerator(f"{NAME}.c", {"with_header": False, "casadi_int": "long long",
                                             "casadi_real": "double"})
        gen.add(fn)
        gen.generate(tmp + "/")
        source = Path(tmp) / f"{NAME}.c"
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        partial = lib.with_name(f".{lib.name}.{os.getpid()}.partial")
        cmd = [c_compiler(), *CFLAGS, str(source), str(BLOCK_SOURCE), "-o", str(partial)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            partial.unlink(missing_ok=True)
            raise BuildError(f"compiling the generated VNHC controller failed:\n{' '.join(cmd)}\n{proc.stderr}")
        os.replace(partial, lib)  # atomic: parallel runs never load half a library
    return lib


def library_path(mode: str, constants: tuple[float, ...]) -> Path:
    """Where the law of ``mode`` with these constants is cached: named by a hash of everything the
    C is made from (the constants, this module, vnhc.py, vnhc_block.c, CasADi's version), so a
    process that finds it imports no CasADi (~0.4 s) and generates no C (~0.4 s)."""
    from importlib.metadata import version

    from pysim.acrobot import vnhc

    digest = hashlib.sha256(repr((mode, constants, version("casadi"))).encode())
    for path in (Path(__file__), Path(vnhc.__file__), BLOCK_SOURCE):
        digest.update(path.read_bytes())
    return CACHE_DIR / f"{NAME}-{mode}-{digest.hexdigest()[:16]}.so"


@functools.lru_cache(maxsize=64)
def _library(mode: str, plant: tuple[float, ...], qbar: float, kp: float, kd: float,
             tau_max: float) -> tuple[Path, int, int]:
    """(library, work doubles, work ints) of one law, once per process (then once per machine:
    :func:`library_path`); the sizes from the generated C's own ``vnhc_law_work``."""
    lib = library_path(mode, (*plant, qbar, kp, kd, tau_max))
    if not lib.is_file():
        compiled(torque_law(plant, qbar, kp, kd, tau_max) if mode == "torque" else setpoint_law(plant, qbar), lib)
    sizes = [ctypes.c_longlong() for _ in range(4)]  # sz_arg, sz_res, sz_iw, sz_w
    getattr(library(lib), f"{NAME}_work")(*map(ctypes.byref, sizes))
    return lib, sizes[3].value, sizes[2].value


class VnhcState(ctypes.Structure):
    """vnhc_block.c's VnhcState, field for field."""

    _fields_ = [("w", ctypes.c_void_p), ("iw", ctypes.c_void_p), ("p_u_prev", ctypes.c_double),
                ("t_last", ctypes.c_double), ("p_u_last", ctypes.c_double), ("limit", ctypes.c_double)]


def native_step(mode: str, plant: tuple[float, ...], qbar: float, kp: float, kd: float, tau_max: float,
                q_a_limit: float, error: Callable[[int, np.ndarray], BaseException]) -> NativeStep:
    """The controller's C step, with its own state (work arrays, setpoint memory) for one block."""
    lib, n_w, n_iw = _library(mode, plant, qbar, kp, kd, tau_max)
    w, iw = (ctypes.c_double * max(1, n_w))(), (ctypes.c_longlong * max(1, n_iw))()
    state = VnhcState(ctypes.addressof(w), ctypes.addressof(iw), 0.0, -math.inf, 0.0, q_a_limit)
    state.arrays = (w, iw)  # alive as long as the state that points at them
    return NativeStep(lib, SYMBOLS[mode], state, error)
