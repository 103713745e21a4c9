"""The native stepping core (``core.c``) and its thin ctypes binding; the master's fast loop.

Why: see ``core.c``.  The master's semantics are not re-implemented here, only re-scheduled:
the C core does what each FMUComponent's ``do_step``/``read_outputs``/``write_inputs`` would do,
in the same order, on the same buffers, and everything else (Python blocks, Python components
such as the HIL bench, initialization, flushing, progress) stays in Python.  Three schedules:

* only FMUs: ``pysim_run`` over stretches of ticks up to the next flush/progress point, with
  the GIL released (ctypes.CDLL releases it around every call);
* FMUs and Python blocks: per tick the blocks in Python, then one ``pysim_between`` call
  (record k, set inputs, step to k+1, delays, get outputs at t_{k+1});
* FMUs and Python stepped components: per tick the phases in file order, consecutive FMUs in
  one C call per phase, the others through their Python methods.

The pure-Python loop stays the reference and the fallback: used when the library is not built,
or when asked for (``PYSIM_NATIVE=0`` or ``pysim.simulate(..., native=False)``).  Build with
``python -m pysim.cosim.native build`` (setup.sh and the tests do).
"""

from __future__ import annotations

import ctypes
import os
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pysim.cosim.checkpoints import Checkpoints

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "core.c"
LIB_PATH = HERE.parents[2] / "build" / "native" / "libpysim_core.so"
ENV = "PYSIM_NATIVE"
KINDS = ("Real", "Integer", "Boolean")
FUNCTIONS = ["fmi2DoStep"] + [f"fmi2Get{k}" for k in KINDS] + [f"fmi2Set{k}" for k in KINDS]
CFLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror"]

_p, _i64, _i32, _f64 = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int32, ctypes.c_double


class _Unit(ctypes.Structure):
    _fields_ = [("instance", _p), ("do_step", _p), ("get", _p * 3), ("set", _p * 3),
                ("out_start", _i64), ("n_out", _i64 * 3), ("out_vr", _p * 3), ("out_buf", _p * 3),
                ("n_in", _i64 * 3), ("in_vr", _p * 3), ("in_slot", _p * 3), ("in_buf", _p * 3)]


class _Core(ctypes.Structure):
    _fields_ = [("n_units", _i64), ("units", _p), ("s", _p), ("n_delays", _i64), ("delay_src", _p),
                ("delay_start", _i64), ("n_rec", _i64), ("rec_idx", _p), ("data", _p), ("n_cols", _i64),
                ("n_pre", _i64), ("pre_dst", _p), ("pre_src", _p), ("h", _f64), ("n_ticks", _i64), ("ticks_done", _i64), ("rows_done", _i64),
                ("fail_unit", _i64), ("fail_function", _i32), ("fail_status", _i32), ("fail_time", _f64)]


def build(out: Path = LIB_PATH) -> Path:
    """Compile core.c with the system C compiler against fmpy's FMI 2.0 headers (as the FMUs)."""
    from fmus.build import BuildError, c_compiler, fmi2_headers

    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.{os.getpid()}.partial")
    cmd = [c_compiler(), *CFLAGS, "-I", str(fmi2_headers()), str(SOURCE), "-o", str(partial)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        partial.unlink(missing_ok=True)
        raise BuildError(f"building the native core failed:\n{' '.join(cmd)}\n{proc.stderr}")
    os.replace(partial, out)  # atomic: a parallel session never loads half a library
    return out


def is_stale(lib: Path | None = None) -> bool:
    """Missing, or older than core.c (then the Python loop runs: never a stale core)."""
    lib = LIB_PATH if lib is None else lib
    return not lib.is_file() or lib.stat().st_mtime_ns < SOURCE.stat().st_mtime_ns


_lib: Any = None


def library() -> Any:
    """The loaded core, or None when it is not built (or is older than core.c)."""
    global _lib
    if _lib is None and not is_stale():
        lib = ctypes.CDLL(str(LIB_PATH))
        core = ctypes.POINTER(_Core)
        for name, args in {"pysim_step": [core, _i64, _i64, _i64], "pysim_read": [core, _i64, _i64, _i64],
                           "pysim_write": [core, _i64, _i64, _i64], "pysim_advance": [core, _i64],
                           "pysim_run": [core, _i64, _i64]}.items():
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, ctypes.c_int
        lib.pysim_delays.argtypes, lib.pysim_delays.restype = [core], None
        lib.pysim_record.argtypes, lib.pysim_record.restype = [core, _i64], None
        _lib = lib
    return _lib


def wanted(native: bool | None) -> bool:
    """Use the core?  ``native`` from the caller wins; else ``PYSIM_NATIVE`` (default on, if built).

    Asking for it explicitly when it is not built is an error, not a silent fallback."""
    if native is None:
        return os.environ.get(ENV, "1").strip().lower() not in ("0", "false", "no", "off") and library() is not None
    if native and library() is None:
        raise RuntimeError(f"the native core is not built ({LIB_PATH} is missing or older than {SOURCE.name}); "
                           "build it with `python -m pysim.cosim.native build`, or run with native=False")
    return bool(native)


def _addr(obj: Any) -> int:
    if obj is None:
        return 0
    if isinstance(obj, np.ndarray):
        return obj.ctypes.data
    return ctypes.addressof(obj)


class NativeLoop:
    """The master's ``_loop`` with the FMU work in C (see module docstring).

    Built after :meth:`Master._layout` (the components are bound, the buffers exist)."""

    def __init__(self, master: Any, data: np.ndarray) -> None:
        self.lib = library()
        self.master = master
        comps = list(master.components.values())
        self.fmus = [c for c in comps if callable(getattr(c, "native_unit", None))]
        self.others = [c for c in comps if c not in self.fmus]
        units = (_Unit * max(1, len(self.fmus)))()
        self._keep: list[Any] = [units, data]
        for unit, comp in zip(units, self.fmus):
            info = comp.native_unit()
            unit.instance, unit.do_step, unit.out_start = info["instance"], info["do_step"], info["out_start"]
            for j, kind in enumerate(KINDS):
                unit.get[j], unit.set[j] = info["get"][kind], info["set"][kind]
            for kind, n, vr, buf in info["outputs"]:
                j = KINDS.index(kind)
                unit.n_out[j], unit.out_vr[j], unit.out_buf[j] = n, _addr(vr), _addr(buf)
            for kind, n, vr, slots, buf in info["inputs"]:
                j = KINDS.index(kind)
                slots = np.ascontiguousarray(slots, dtype=np.int64)
                self._keep.append(slots)
                unit.n_in[j], unit.in_vr[j], unit.in_slot[j], unit.in_buf[j] = n, _addr(vr), _addr(slots), _addr(buf)
        s = master.s
        delay_src = np.ascontiguousarray(master._delay_src, dtype=np.int64)
        rec_idx = np.ascontiguousarray(master._rec_idx, dtype=np.int64)
        if not (data.flags.c_contiguous and data.dtype == np.float64 and s.flags.c_contiguous):
            raise ValueError("the native core needs C-contiguous float64 signals and trace")
        self._keep += [delay_src, rec_idx, s]
        # Blocks whose inputs come from no block (FMU outputs, constants, delays) get them from C,
        # only when no Python stepped component is there (its outputs arrive after the C reads).
        block_slots = set()
        for block in master.blocks.values():
            start, n_out = block.native_outputs()
            block_slots.update(range(start, start + n_out))
        self.pre_gathered: set[str] = set()
        dst: list[int] = []
        src: list[int] = []
        if not self.others:
            for name, block in master.blocks.items():
                u, slots = block.native_inputs()
                if not block_slots.intersection(int(i) for i in slots):
                    self.pre_gathered.add(name)
                    dst += [u.ctypes.data + 8 * j for j in range(len(u))]
                    src += [int(i) for i in slots]
        pre_dst = (ctypes.c_void_p * max(1, len(dst)))(*dst)
        pre_src = np.array(src, dtype=np.int64)
        self._keep += [pre_dst, pre_src]
        sysd = master.system
        self.core = _Core(len(self.fmus), ctypes.addressof(units), s.ctypes.data, len(delay_src),
                          _addr(delay_src), master._delay_start, len(rec_idx), _addr(rec_idx), data.ctypes.data,
                          data.shape[1], len(dst), ctypes.addressof(pre_dst), _addr(pre_src), sysd.step,
                          sysd.n_ticks, 0, 0, -1, 0, 0, 0.0)
        self.ref = ctypes.byref(self.core)
        self.ptr = ctypes.c_void_p(ctypes.addressof(self.core))  # for the untyped per-tick call

    # ------------------------------------------------------------ failures and bookkeeping
    def _check(self, rc: int) -> None:
        if rc:
            core = self.core
            self._sync()
            self.fmus[core.fail_unit].native_failed(core.fail_status, FUNCTIONS[core.fail_function], core.fail_time)
            raise RuntimeError(f"native core: {FUNCTIONS[core.fail_function]} failed with status "
                               f"{core.fail_status} but the component raised nothing")  # pragma: no cover

    def _sync(self) -> None:
        """The master's counters and each FMU's clock, as the Python path leaves them."""
        m, core = self.master, self.core
        m._ticks_done, m._rows_done = max(m._ticks_done, core.ticks_done), max(m._rows_done, core.rows_done)
        if core.ticks_done and core.fail_unit < 0:  # else native_failed set the failing FMU's clock
            t_last = (core.ticks_done - 1) * m.system.step
            for comp in self.fmus:
                comp._time = t_last

    # ------------------------------------------------------------ the loops
    def run(self, points: Checkpoints) -> None:
        m = self.master
        m._ticks_done = 0
        try:
            if self.others:
                self._run_mixed(points)
            elif m.blocks:
                self._run_blocks(points)
            else:
                self._run_c(points)
        finally:
            self._sync()
        points.finish()

    def _run_c(self, points: Checkpoints) -> None:
        """No Python between the FMUs: C runs up to the next flush or progress point."""
        n = self.master.system.n_ticks
        run, ref, check = self.lib.pysim_run, self.ref, self._check
        k = 1
        while k <= n:
            stop = min(n, points.next)
            check(run(ref, k, stop))
            k = stop + 1
            if stop >= points.next:
                points.reach(stop)

    def _run_blocks(self, points: Checkpoints) -> None:
        """FMUs and Python blocks: one C call per tick between the blocks."""
        m = self.master
        h, n = m.system.step, m.system.n_ticks
        calls: list[Callable[[float], None]] = []  # the blocks in order: gather (unless C did) and evaluate
        for name, b in m.blocks.items():
            calls += [b.read_outputs] if name in self.pre_gathered else [b.write_inputs, b.read_outputs]
        # untyped handle, argument prebuilt: the cheapest foreign call ctypes makes
        between = ctypes.CFUNCTYPE(ctypes.c_int)(ctypes.cast(self.lib.pysim_between, ctypes.c_void_p).value)
        ptr, check = self.ptr, self._check
        next_point = points.next
        check(self.lib.pysim_advance(self.ref, 1))
        for k in range(1, n + 1):
            t = k * h
            for call in calls:
                call(t)
            if between(ptr):  # record k; set inputs, step to k+1, delays, get outputs at t_{k+1}
                check(1)
            if k >= next_point:
                next_point = points.reach(k)

    def _run_mixed(self, points: Checkpoints) -> None:
        """Python stepped components among the FMUs: each phase in file order, consecutive FMUs
        in one C call, the others through their own methods."""
        m, lib, ref, check, core = self.master, self.lib, self.ref, self._check, self.core
        h, n = m.system.step, m.system.n_ticks
        unit_of = {id(c): i for i, c in enumerate(self.fmus)}
        segments: list[tuple[int, int] | Any] = []
        for comp in m.components.values():
            i = unit_of.get(id(comp))
            if i is not None and segments and isinstance(segments[-1], tuple):
                segments[-1] = (segments[-1][0], i + 1)
            else:
                segments.append((i, i + 1) if i is not None else comp)

        def phase(c_fn: Any, method: str) -> list[Callable[[int, float, float, float], None]]:
            """Calls taking (k, t_prev, t, dt), as the Python loop makes them."""
            calls: list[Callable[[int, float, float, float], None]] = []
            for seg in segments:
                if isinstance(seg, tuple):
                    u0, u1 = seg
                    calls.append(lambda k, tp, t, dt, u0=u0, u1=u1: check(c_fn(ref, u0, u1, k)))
                elif method == "do_step":
                    calls.append(lambda k, tp, t, dt, f=seg.do_step: f(tp, dt))
                else:
                    calls.append(lambda k, tp, t, dt, f=getattr(seg, method): f(t))
            return calls

        steps, reads, writes = phase(lib.pysim_step, "do_step"), phase(lib.pysim_read, "read_outputs"), \
            phase(lib.pysim_write, "write_inputs")
        blocks = [(b.write_inputs, b.read_outputs) for b in m.blocks.values()]
        next_point = points.next
        t_prev = 0.0
        for k in range(1, n + 1):
            t = k * h
            dt = t - t_prev
            for call in steps:
                call(k, t_prev, t, dt)
            m._ticks_done = core.ticks_done = k
            lib.pysim_delays(ref)
            for call in reads:
                call(k, t_prev, t, dt)
            for gather, evaluate in blocks:
                gather(t)
                evaluate(t)
            lib.pysim_record(ref, k)
            m._rows_done = k + 1
            if k < n:
                for call in writes:
                    call(k, t_prev, t, dt)
            if k >= next_point:
                next_point = points.reach(k)
            t_prev = t
