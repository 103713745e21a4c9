"""The native stepping core (``core.c``, ``python_blocks.c``) and its thin ctypes binding; the
master's fast loop.

Why: see ``core.c``.  The master's semantics are not re-implemented here, only re-scheduled:
the C core does what each FMUComponent's (FMI 2.0) and FMU3Component's (FMI 3.0)
``do_step``/``read_outputs``/``write_inputs`` and each
BlockComponent's ``write_inputs``/``read_outputs`` would do, in the same order, on the same
buffers, and everything else (initialization, flushing, progress, Python stepped components such
as the HIL bench) stays in Python.  Two schedules:

``pysim_run`` runs a stretch of ticks (up to the next flush, progress or trace-chunk point, or
the stepwise API's next stop) in one foreign call; the blocks are called from C through the C
API, and without blocks the stretch runs with the GIL released.  A system with a stepped
component the core cannot call (a Python component such as the HIL bench, FMI 1.0, Model
Exchange: ``native = False``) runs in the Python schedule; a device clocks those runs, and a
Model Exchange FMU's tick is its CVode integration, so the per-tick calls cost little beside.

The pure-Python loop stays the reference and the fallback: used when the library is not built,
or when asked for (``PYSIM_NATIVE=0`` or ``pysim.simulate(..., native=False)``).  Build with
``python -m pysim.cosim.native build`` (setup.sh and the tests do); it needs the C compiler the
FMUs need and Python's own C headers (``Python.h``, part of every CPython install but Debian's,
where they are the ``python3.11-dev`` package).
"""

from __future__ import annotations

import ctypes
import os
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from pysim.cosim.errors import BlockError
from pysim.cosim.trace_buffer import TraceBuffer

HERE = Path(__file__).resolve().parent
SOURCES = (HERE / "core.c", HERE / "python_blocks.c", HERE / "model_exchange.c")
HEADERS = (HERE / "core.h",)
LIB_PATH = HERE.parents[2] / "build" / "native" / "libpysim_core.so"
ENV = "PYSIM_NATIVE"
KINDS = ("Real", "Integer", "Boolean")
FUNCTIONS = ["fmi2DoStep"] + [f"fmi2Get{k}" for k in KINDS] + [f"fmi2Set{k}" for k in KINDS] + [
    "fmi3DoStep", "fmi3DoStep (terminateSimulation)", "fmi3DoStep (earlyReturn)", "fmi3EnterEventMode",
    "fmi3UpdateDiscreteStates", "fmi3EnterStepMode"]  # core.h's F_* and F3_* codes
F3_GROUP = 100  # a failing FMI 3.0 group: F3_GROUP + its index in the unit's groups
CTYPES = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean")
CFLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror"]

_p, _i64, _i32, _f64 = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int32, ctypes.c_double


class _Unit(ctypes.Structure):
    _fields_ = [("instance", _p), ("do_step", _p), ("get", _p * 3), ("set", _p * 3),
                ("out_start", _i64), ("n_out", _i64 * 3), ("out_vr", _p * 3), ("out_buf", _p * 3),
                ("n_in", _i64 * 3), ("in_vr", _p * 3), ("in_slot", _p * 3), ("in_buf", _p * 3),
                ("fmi3", _i32), ("event_mode", _i32), ("do_step3", _p), ("enter_event", _p), ("update_discrete", _p),
                ("enter_step", _p), ("n_groups", _i64), ("groups", _p)]


class _Group3(ctypes.Structure):
    _fields_ = [("input", _i32), ("ctype", _i32), ("fn", _p), ("vr", _p), ("nvr", _i64), ("buf", _p), ("nvalues", _i64),
                ("n", _i64), ("buf_idx", _p), ("slot", _p)]


class _Core(ctypes.Structure):
    _fields_ = [("n_units", _i64), ("units", _p), ("s", _p), ("n_delays", _i64), ("delay_src", _p),
                ("delay_start", _i64), ("n_rec", _i64), ("rec_idx", _p), ("data", _p), ("row0", _i64),
                ("n_cols", _i64), ("h", _f64), ("n_ticks", _i64), ("ticks_done", _i64), ("rows_done", _i64),
                ("fail_unit", _i64), ("fail_function", _i32), ("fail_status", _i32), ("fail_time", _f64),
                ("n_ops", _i64), ("ops", _p), ("n_final", _i64), ("final_units", _p)]
OP_READ, OP_WRITE, OP_BLOCK = 0, 1, 2  # core.h's OP_*


class _PyBlock(ctypes.Structure):
    _fields_ = [("step", ctypes.py_object), ("u", ctypes.py_object), ("y", ctypes.py_object), ("u_data", _p),
                ("n_in", _i64), ("in_slot", _p), ("native", _p), ("state", _p), ("y_data", _p)]


class _PyBlocks(ctypes.Structure):
    _fields_ = [("n_blocks", _i64), ("blocks", _p), ("fail_block", _i64), ("fail_time", _f64), ("fail_code", _i32),
                ("all_native", _i32)]


def build(out: Path = LIB_PATH) -> Path:
    """Compile the core with the system C compiler against fmpy's FMI 2.0 headers (as the FMUs)
    and this Python's C headers."""
    import sysconfig

    from fmus.build import BuildError, c_compiler, fmi2_headers

    python_include = Path(sysconfig.get_paths()["include"])
    if not (python_include / "Python.h").is_file():
        raise BuildError(f"building the native core needs Python's C headers, and {python_include} has no "
                         "Python.h; install them (Debian/Ubuntu: apt-get install python3.11-dev), or run "
                         "without the core (the Python loop: PYSIM_NATIVE=0)")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.{os.getpid()}.partial")
    cmd = [c_compiler(), *CFLAGS, "-I", str(fmi2_headers()), "-I", str(python_include),
           *map(str, SOURCES), "-o", str(partial)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        partial.unlink(missing_ok=True)
        raise BuildError(f"building the native core failed:\n{' '.join(cmd)}\n{proc.stderr}")
    os.replace(partial, out)  # atomic: a parallel session never loads half a library
    return out


def is_stale(lib: Path | None = None) -> bool:
    """Missing, or older than one of its sources (then the Python loop runs: never a stale core)."""
    lib = LIB_PATH if lib is None else lib
    return not lib.is_file() or any(lib.stat().st_mtime_ns < src.stat().st_mtime_ns for src in SOURCES + HEADERS)


_lib: Any = None


def library() -> Any:
    """The loaded core, or None when it is not built (or is older than its sources).

    Loaded twice, as one library: through ctypes.CDLL for the per-phase calls (which release the
    GIL) and through ctypes.PyDLL for ``pysim_run``, which calls Python blocks and so needs the
    GIL held and any exception they raise passed on (``run``)."""
    global _lib
    if _lib is None and not is_stale():
        lib = ctypes.CDLL(str(LIB_PATH))
        core = ctypes.POINTER(_Core)
        for name, args in {"pysim_step": [core, _i64, _i64, _i64], "pysim_read": [core, _i64, _i64, _i64],
                           "pysim_write": [core, _i64, _i64, _i64]}.items():
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, ctypes.c_int
        lib.pysim_delays.argtypes, lib.pysim_delays.restype = [core], None
        lib.pysim_record.argtypes, lib.pysim_record.restype = [core, _i64], None
        run = ctypes.PyDLL(str(LIB_PATH)).pysim_run
        run.argtypes, run.restype = [core, _i64, _i64, ctypes.POINTER(_PyBlocks)], ctypes.c_int
        lib.run = run
        _lib = lib
    return _lib


def wanted(native: bool | None) -> bool:
    """Use the core?  ``native`` from the caller wins; else ``PYSIM_NATIVE`` (default on, if built).

    Asking for it explicitly when it is not built is an error, not a silent fallback."""
    if native is None:
        return os.environ.get(ENV, "1").strip().lower() not in ("0", "false", "no", "off") and library() is not None
    if native and library() is None:
        raise RuntimeError(f"the native core is not built ({LIB_PATH} is missing or older than its sources); "
                           "build it with `python -m pysim.cosim.native build`, or run with native=False")
    return bool(native)


def _addr(obj: Any) -> int:
    if obj is None:
        return 0
    if isinstance(obj, np.ndarray):
        return obj.ctypes.data
    return ctypes.addressof(obj)


class NativeSchedule:
    """The Python schedule's ticks (:class:`pysim.cosim.schedule.PythonSchedule`) with the FMU
    and block work in C (see module docstring), for stepped components that all declare
    ``native = True``.

    Built after the components are bound and initialized (the blocks have had their first
    evaluation); ``advance(k0, k1, buffer)`` is one foreign call."""

    def __init__(self, layout: Any, plan: Any, stepped: dict[str, Any], blocks: dict[str, Any], h: float,
                 n_ticks: int) -> None:
        self.lib = library()
        fmus = list(stepped.values())
        self.fmus = fmus
        self.h = h
        self.ticks = 0
        self.rows = 1  # row 0 is recorded by the master's initialization
        units = (_Unit * max(1, len(fmus)))()  # >= 1 entry: without FMUs the spare one stays unused
        self._keep: list[Any] = [units]
        for unit, comp in zip(units, fmus, strict=False):
            info = comp.native_unit()
            if info.get("fmi") == 3:
                self._fill_fmi3(unit, info)
                continue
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
        s = layout.s
        delay_src = np.ascontiguousarray(layout.delay_src, dtype=np.int64)
        rec_idx = np.ascontiguousarray(layout.rec_idx, dtype=np.int64)
        if not s.flags.c_contiguous:
            raise ValueError("the native core needs a C-contiguous float64 signal vector")
        self._keep += [delay_src, rec_idx, s]
        self.block_names = list(blocks)
        table = (_PyBlock * max(1, len(blocks)))()  # >= 1 entry, as units
        self.native_steps: list[Any] = []  # per block: its NativeStep (pysim.cosim.native_block) or None
        self._block_list = list(blocks.values())
        for entry, block in zip(table, blocks.values(), strict=False):
            step, u, y, slots = block.native_block()
            if not (u.flags.c_contiguous and u.dtype == np.float64):
                raise ValueError(f"block '{block.name}': the native core needs a C-contiguous float64 input buffer")
            slots = np.ascontiguousarray(slots, dtype=np.int64)
            self._keep.append(slots)
            entry.step, entry.u, entry.y = step, u, y
            entry.u_data, entry.n_in, entry.in_slot = _addr(u), len(u), _addr(slots)
            native = block.native_step()
            self.native_steps.append(native)
            if native is not None:
                self._keep.append(native)
                entry.native, entry.state, entry.y_data = native.function, native.state_address, y.ctypes.data
        all_native = int(bool(self.native_steps) and None not in self.native_steps)
        self.blocks = _PyBlocks(len(blocks), ctypes.addressof(table), -1, 0.0, 0, all_native)
        self._keep.append(table)
        self.core = _Core(len(fmus), ctypes.addressof(units), s.ctypes.data, len(delay_src),
                          _addr(delay_src), layout.delay_start, len(rec_idx), _addr(rec_idx), 0, 0,
                          len(layout.columns), h, n_ticks, 0, 1, -1, 0, 0, 0.0)
        unit, block_at = {name: i for i, name in enumerate(stepped)}, {name: b for b, name in enumerate(blocks)}
        ops = [(OP_READ, unit[name]) for name in plan.early_reads]
        for kind, name in plan.late:
            ops += [(OP_BLOCK, block_at[name])] if kind == "block" else [(OP_WRITE, unit[name]), (OP_READ, unit[name])]
        ops_array = np.ascontiguousarray(np.array(ops, dtype=np.int64).reshape(-1, 2))
        final = np.ascontiguousarray([unit[name] for name in plan.final_writes], dtype=np.int64)
        self._keep += [ops_array, final]
        self.core.n_ops, self.core.ops = len(ops), _addr(ops_array)
        self.core.n_final, self.core.final_units = len(final), _addr(final)
        self.ref = ctypes.byref(self.core)
        self.block_ref = ctypes.byref(self.blocks)

    def _fill_fmi3(self, unit: _Unit, info: dict[str, Any]) -> None:
        """An FMI 3.0 unit: its life-cycle functions and one Group3 per typed get/set (see core.h)."""
        unit.fmi3, unit.event_mode, unit.instance = 1, int(info["event_mode"]), info["instance"]
        unit.do_step3, unit.enter_event = info["do_step"], info["enter_event_mode"]
        unit.update_discrete, unit.enter_step = info["update_discrete_states"], info["enter_step_mode"]
        groups = (_Group3 * max(1, len(info["groups"])))()
        for g, (is_input, call_type, fn, vr, nvr, buf, nvalues, buf_idx, slots) in zip(groups, info["groups"], strict=False):
            buf_idx = np.ascontiguousarray(buf_idx, dtype=np.int64)
            slots = np.ascontiguousarray(slots, dtype=np.int64)
            self._keep += [buf_idx, slots]
            g.input, g.ctype, g.fn, g.vr, g.nvr = int(is_input), CTYPES.index(call_type), fn, _addr(vr), nvr
            g.buf, g.nvalues, g.n, g.buf_idx, g.slot = buf, nvalues, len(buf_idx), _addr(buf_idx), _addr(slots)
        self._keep.append(groups)
        unit.n_groups, unit.groups = len(info["groups"]), ctypes.addressof(groups)

    def advance(self, k0: int, k1: int, buffer: TraceBuffer) -> None:
        """Ticks k0..k1 in one call; their rows lie in ``buffer.current`` (the master stops a
        stretch at a chunk's last row).  A failure is raised as the Python path raises it."""
        chunk = buffer.current
        if not (chunk.flags.c_contiguous and chunk.dtype == np.float64):  # pragma: no cover - TraceBuffer makes them so
            raise ValueError("the native core needs C-contiguous float64 trace chunks")
        core = self.core
        core.data, core.row0 = chunk.ctypes.data, buffer.row0
        try:
            rc = self.lib.run(self.ref, k0, k1, self.block_ref)
        except Exception as exc:  # what BlockComponent.read_outputs does with a block's exception
            raise BlockError(self.block_names[self.blocks.fail_block], self.blocks.fail_time, exc) from exc
        finally:  # a block's KeyboardInterrupt too
            self._sync()
        if rc == 2:
            self._native_failed()
        if rc:
            comp, code = self.fmus[core.fail_unit], core.fail_function
            function = comp.native_group_names[code - F3_GROUP] if code >= F3_GROUP else FUNCTIONS[code]
            comp.native_failed(core.fail_status, function, core.fail_time)
            raise RuntimeError(f"native core: {function} failed with status "
                               f"{core.fail_status} but the component raised nothing")  # pragma: no cover

    def _native_failed(self) -> None:
        """A native block returned an error code: the block's own exception for it, as a BlockError."""
        table = self.blocks
        b = table.fail_block
        exc = self.native_steps[b].error(int(table.fail_code), self._block_list[b].native_block()[1])
        raise BlockError(self.block_names[b], table.fail_time, exc) from exc

    def _sync(self) -> None:
        """The counters the master reads, and each FMU told the start of its last step (its clock
        for error messages, as its own do_step would have set it)."""
        core = self.core
        self.ticks, self.rows = core.ticks_done, core.rows_done
        if core.ticks_done and core.fail_unit < 0:  # else native_failed set the failing FMU's clock
            t_last = (core.ticks_done - 1) * self.h
            for comp in self.fmus:
                comp.native_advanced(t_last)
