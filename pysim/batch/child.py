"""The worker process: ``python -m pysim.batch.child``, driven over its stdin/stdout.

Why a separate interpreter per worker (``subprocess``, not a thread or a fork
of the parent): an FMU that segfaults, aborts or spins forever takes only
this process with it; the supervisor (:mod:`pysim.batch.worker`) sees the
signal or the missed deadline, records the run and starts a fresh worker.
The same child runs under a Dask worker, whose processes are daemonic and may
not use multiprocessing, but may use subprocess.

Protocol: length-prefixed pickles.  The parent sends ``("init", study,
payload)`` then ``("run", case)`` messages; the child answers ``("ready",
info)`` once, then ``("row", row, trace_bytes_or_None, rss_mb, cpu_s)`` per case (cpu_s: the
process's CPU time so far, which a shared machine does not inflate as it does wall time), or
``("error", text)`` if the base system cannot be loaded.  The protocol uses a
private duplicate of fd 1; fd 1 itself is pointed at stderr so that an FMU's
printf can never corrupt a message.
"""

from __future__ import annotations

import ctypes
import os
import pickle
import signal
import struct
import sys
import threading
import time
import traceback
from typing import Any, BinaryIO

_HEADER = struct.Struct("<Q")

# glibc's mallopt parameters (malloc.h) and the values its own heuristic reaches at most
# (DEFAULT_MMAP_THRESHOLD_MAX on 64-bit, and twice that for the trim threshold).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD_BYTES = 32 * 2**20
TRIM_THRESHOLD_BYTES = 64 * 2**20


def send(f: BinaryIO, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    f.write(_HEADER.pack(len(data)) + data)
    f.flush()


def _read_exact(f: BinaryIO, n: int) -> bytes | None:
    chunks = []
    while n:
        chunk = f.read(n)
        if not chunk:
            return None
        chunks.append(chunk)
        n -= len(chunk)
    return b"".join(chunks)


def recv(f: BinaryIO) -> Any:
    """The next message, or None at end of file (the other side is gone)."""
    head = _read_exact(f, _HEADER.size)
    if head is None:
        return None
    body = _read_exact(f, _HEADER.unpack(head)[0])
    return None if body is None else pickle.loads(body)


def rss_mb() -> float:
    """Resident set size now (not the peak), from /proc: what 'memory stays flat' is about."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:  # pragma: no cover - not Linux
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def keep_freed_memory() -> bool:
    """Let the worker re-use the memory its last run freed, instead of faulting fresh pages in.

    Why: a 50 s Fig. 6 run allocates ~5 MB in blocks of 0.4-2.4 MB (trace chunks, the joined
    trace, the summary's arrays).  glibc serves blocks above its mmap threshold (128 KiB at
    start) with fresh mappings and unmaps them on free, so every run took ~1200 page faults
    (measured in the workers of a 60-run batch) costing 3-5 ms of a ~55 ms run.  glibc raises
    the threshold itself once it frees such a block, but not reliably (one worker of two did,
    after five runs).  This sets, from the start, the values that heuristic goes up to: blocks
    below 32 MiB come from the heap, and up to 64 MiB freed at its top stay there.  The cost is
    that a worker keeps the memory of its largest run (a few MB here) until it exits; a block
    of 32 MiB or more (a long kept trace) is still mapped and returned.  Elsewhere (musl, macOS)
    this does nothing; returns whether glibc took both settings."""
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))


def _exit_when_orphaned(parent: int) -> None:
    """A run hung in C code never reads stdin again; this thread ends the process if the parent dies.

    ctypes releases the GIL during foreign calls, so the thread runs even while an FMU spins.
    """
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os._exit(3)


def main() -> None:
    proto_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's business: it stops us
    threading.Thread(target=_exit_when_orphaned, args=(os.getppid(),), daemon=True).start()
    proto_in = sys.stdin.buffer
    keep_freed_memory()
    msg = recv(proto_in)
    if msg is None:
        return
    _, study, payload = msg
    from pysim.batch.case import CaseRunner
    from pysim.batch.engine import SystemFileError

    try:
        runner = CaseRunner(study, payload)
        info = runner.probe()
    except SystemFileError as exc:
        send(proto_out, ("error", str(exc)))
        return
    except Exception:
        send(proto_out, ("error", traceback.format_exc()))
        return
    send(proto_out, ("ready", {**info, "pid": os.getpid(), "rss_mb": rss_mb(), "cpu_s": time.process_time()}))
    while True:
        msg = recv(proto_in)
        if msg is None or msg[0] == "stop":
            return
        row, trace = runner.run(msg[1])
        send(proto_out, ("row", row, trace, rss_mb(), time.process_time()))


if __name__ == "__main__":
    main()
