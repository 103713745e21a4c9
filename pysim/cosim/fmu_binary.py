"""Is an FMU's shared library loadable here? Answered before anything loads it.

A damaged library does not fail politely: loading a truncated ``.so`` maps pages past the end
of the file and the process dies by SIGBUS, in ``pysim check`` as much as in a run. So the
engine asks :func:`binary_problems` at load time and reports, naming the file inside the
FMU and the platform:

1. no ``binaries/<platform>/`` folder (listing the platforms the FMU has);
2. no ``<modelIdentifier>.so`` in it (listing what is there);
3. a file that is not an ELF shared library, or one for another word size, byte order or
   machine (an aarch64 build on x86_64), read from its ELF header;
4. a truncated ELF file: program headers, loadable segments or section headers that end
   beyond the file's size;
5. only if all of that passes: a ``dlopen`` probe in a *child* process, which reports the
   loader's own error text (a missing dependency, an undefined symbol), a library that
   kills the loader by a signal, and FMI functions the library does not export. A child,
   because nothing that happens inside ``dlopen`` (a constructor crashing, a bad mapping)
   can then kill the caller.

Measured on this machine (2 shared cores, noisy; ``python -m pysim.cosim.fmu_binary FMU``
prints both numbers): the zip and ELF header checks take 0.1-0.4 ms per FMU; the child
probe 17-31 ms, of which about 12 ms is starting ``python -I -S`` (22 ms with ``site``). A
forked child would cost 4.5 ms, but ``fork`` in a process with threads (Dask workers,
progress bars) can deadlock in the very loader lock ``dlopen`` takes, so the probe spawns a
fresh interpreter. The ELF checks alone
catch every truncation tried, and more of them than the probe: an exported FMU's library
(45848 bytes) cut to 1000 or 22924 bytes kills a probing ``dlopen`` with SIGBUS and fails the
loadable-segment check; cut by 1 or 2000 bytes it still loads (only the section header
table, which the linker writes last, is lost) but fails the section-header check. So the
probe runs only when the ELF checks pass: it is then the one check that can find a missing
dependency or symbol. Results are cached per (path, size, mtime), so a batch that loads one system many
times pays once; and a library that passed the probe is remembered on disk by the SHA-256 of its
bytes (with the FMI functions and this interpreter), so the next process, e.g. the next
``pysim run``, skips the child: 37 ms of a 0.6-0.8 s CLI run of Fig. 5 here, 110 ms for the
3-FMU bench chain.  Only passes are remembered: a library that failed is probed again each time,
and a changed file has another hash.  The folder is ``$PYSIM_PROBE_CACHE``, else
``$XDG_CACHE_HOME/pysim/loadable`` (``~/.cache/pysim/loadable``); deleting it is always safe.

The ELF header is read with ``struct``: the checks need only its fixed fields (the ELF
specification's 52/64-byte layout) and the program header table, and they must work on
exactly the damaged files an ELF library raises on.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import signal
import struct
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import fmpy
from fmpy.fmi1 import FMU1Model, FMU1Slave
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave

PROBE_TIMEOUT_S = 30.0
PROBE_CACHE_ENV = "PYSIM_PROBE_CACHE"

# e_machine values (ELF specification / <elf.h>) of the machines Linux FMUs are built for.
MACHINES = {3: "x86 (i386)", 8: "MIPS", 20: "PowerPC", 21: "PowerPC64", 22: "IBM S/390", 40: "ARM (32-bit)",
            62: "x86-64", 183: "AArch64 (64-bit ARM)", 243: "RISC-V", 258: "LoongArch"}
HOST_MACHINES = {"x86_64": 62, "amd64": 62, "i386": 3, "i686": 3, "aarch64": 183, "arm64": 183, "armv7l": 40,
                 "ppc64le": 21, "ppc64": 21, "s390x": 22, "riscv64": 243, "loongarch64": 258}
ET_DYN = 3
PT_LOAD = 1
ELF_TYPES = {0: "no file type", 1: "a relocatable object (.o)", 2: "an executable", 3: "a shared library", 4: "a core dump"}

# The child: load the library the way fmpy does (ctypes.CDLL: dlopen with RTLD_NOW), then look
# up every FMI function fmpy binds. -I -S: no site, no PYTHONPATH, nothing but ctypes.
_PROBE = """
import ctypes, sys
try:
    lib = ctypes.CDLL(sys.argv[1])
except OSError as e:
    sys.stdout.write(str(e)); sys.exit(2)
missing = [s for s in sys.argv[2:] if not hasattr(lib, s)]
sys.stdout.write(" ".join(missing)); sys.exit(3 if missing else 0)
"""


def binary_problems(fmu_path: Path, model_description, model_exchange: bool = False) -> list[str]:
    """Every reason why ``fmu_path``'s shared library for this platform cannot be loaded here;
    an empty list when it can. ``model_description`` is fmpy's ``ModelDescription`` of the
    FMU (it names the library). The Co-Simulation library is checked, or the Model Exchange
    one for an FMU without Co-Simulation or run as Model Exchange (``model_exchange``: the two
    may be different libraries). Never loads the library into this process.
    ``fmu_path`` must exist (the caller reports a missing file with its own context)."""
    fmu_path = Path(fmu_path)
    st = fmu_path.stat()
    cs = None if model_exchange else model_description.coSimulation
    interface = cs if cs is not None else model_description.modelExchange
    if interface is None:
        return [f"{fmu_path.name}: the modelDescription.xml declares neither <CoSimulation> nor <ModelExchange>, "
                "so there is no library to load"]
    functions = _fmi_functions(model_description.fmiVersion, cs is not None, interface.modelIdentifier)
    return list(_cached(str(fmu_path.resolve()), st.st_size, st.st_mtime_ns, interface.modelIdentifier, functions,
                        platform_folder(model_description.fmiVersion)))


def platform_folder(fmi_version: str) -> str:
    """The binaries/ folder of this platform: FMI 3.0 names it by a platform tuple (x86_64-linux),
    FMI 1.0 and 2.0 by word size (linux64)."""
    return fmpy.platform_tuple if str(fmi_version).startswith("3.") else fmpy.platform


def _fmi_functions(fmi_version: str, co_simulation: bool, identifier: str = "") -> tuple[str, ...]:
    """The functions fmpy looks up when it opens the FMU (it fails on the first one missing)."""
    if fmi_version == "2.0":
        cls, prefix = (FMU2Slave if co_simulation else FMU2Model), "fmi2"
    elif fmi_version.startswith("3."):
        cls, prefix = (FMU3Slave if co_simulation else FMU3Model), "fmi3"
    elif fmi_version == "1.0":  # exported as <modelIdentifier>_fmiDoStep etc.
        cls, prefix = (FMU1Slave if co_simulation else FMU1Model), "fmi1"
        return tuple(sorted(f"{identifier}_fmi{n[4:]}" for n in dir(cls) if n.startswith(prefix)))
    else:
        return ()
    return tuple(sorted(n for n in dir(cls) if n.startswith(prefix)))


@functools.lru_cache(maxsize=256)
def _cached(path: str, size: int, mtime_ns: int, identifier: str, functions: tuple[str, ...],
            plat: str) -> tuple[str, ...]:
    return tuple(_problems(Path(path), identifier, functions, plat))


def _problems(fmu: Path, identifier: str, functions: tuple[str, ...], plat: str) -> list[str]:
    folder = f"binaries/{plat}/"
    member = f"{folder}{identifier}{fmpy.sharedLibraryExtension}"
    where = f"{fmu.name}: {member}"
    host = f"this platform is {plat} ({platform.machine()})"
    try:
        with zipfile.ZipFile(fmu) as zf:
            names = [i.filename for i in zf.infolist() if not i.is_dir()]
            if not any(n.startswith(folder) for n in names):
                others = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
                has = f"it has binaries for {', '.join(others)}" if others else "it has no binaries at all (a source-only FMU)"
                return [f"{fmu.name} has no {folder} folder, so it cannot run here ({host}); {has}. "
                        f"Export the FMU for {plat}"]
            if member not in names:
                there = sorted(n[len(folder):] for n in names if n.startswith(folder))
                return [f"{fmu.name} has no {member} (the modelIdentifier is '{identifier}'); "
                        f"{folder} holds: {', '.join(there)}"]
            try:
                data = zf.read(member)
            except (zipfile.BadZipFile, OSError, EOFError) as err:
                return [f"{where} cannot be read from the zip archive: {err} (the FMU file is damaged; export it again)"]
    except zipfile.BadZipFile as err:
        return [f"{fmu.name} is not a valid zip archive ({err}); an FMU is a zip file: export or copy it again"]
    if fmpy.sharedLibraryExtension == ".so" and sys.platform.startswith("linux"):
        problems = _elf_problems(data, where, fmpy.platform, host)  # linux64: the word size
        if problems:
            return problems
    return _remembered_probe(data, where, host, functions)


def probe_cache_dir() -> Path:
    """Where libraries that passed the probe are remembered (see module docstring)."""
    if os.environ.get(PROBE_CACHE_ENV):
        return Path(os.environ[PROBE_CACHE_ENV])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pysim" / "loadable"


def _remembered_probe(data: bytes, where: str, host: str, functions: tuple[str, ...]) -> list[str]:
    """:func:`_probe`, skipped for bytes that passed it before with this interpreter."""
    key = hashlib.sha256(b"\0".join([data, sys.executable.encode(), fmpy.platform.encode(),
                                      " ".join(functions).encode()])).hexdigest()
    mark = probe_cache_dir() / key
    if mark.is_file():
        return []
    problems = _probe(data, where, host, functions)
    if not problems:
        try:  # a cache that cannot be written only costs the next run its probe
            mark.parent.mkdir(parents=True, exist_ok=True)
            partial = mark.with_name(f".{key}.{os.getpid()}")
            partial.write_text(where + "\n")
            os.replace(partial, mark)
        except OSError:
            pass
    return problems


def _elf_problems(data: bytes, where: str, plat: str, host: str) -> list[str]:
    size = len(data)
    if data[:4] != b"\x7fELF":
        return [f"{where} is not an ELF shared library: {_describe_non_elf(data)}; {host}"]
    if size < 52:
        return [f"{where} is truncated: {size} bytes, shorter than an ELF header"]
    ei_class, ei_data = data[4], data[5]
    if ei_class not in (1, 2) or ei_data not in (1, 2):
        return [f"{where} has a damaged ELF header (class {ei_class}, data encoding {ei_data})"]
    bits = 64 if ei_class == 2 else 32
    want_bits = 64 if plat.endswith("64") else 32
    order = "<" if ei_data == 1 else ">"
    problems = []
    if bits != want_bits:
        problems.append(f"{where} is a {bits}-bit library; {host}, which needs {want_bits}-bit")
    if order != ("<" if sys.byteorder == "little" else ">"):
        problems.append(f"{where} is {'little' if ei_data == 1 else 'big'}-endian; {host}, which is {sys.byteorder}-endian")
    if problems:  # the rest of the header cannot be read in this layout
        return problems
    if bits == 64:
        if size < 64:
            return [f"{where} is truncated: {size} bytes, shorter than a 64-bit ELF header"]
        fields = struct.unpack_from(order + "HHIQQQIHHHHHH", data, 16)
    else:
        fields = struct.unpack_from(order + "HHIIIIIHHHHHH", data, 16)
    e_type, e_machine, _, _, e_phoff, e_shoff, _, _, e_phentsize, e_phnum, e_shentsize, e_shnum, _ = fields
    want_machine = HOST_MACHINES.get(platform.machine().lower())
    if want_machine is not None and e_machine != want_machine:
        problems.append(f"{where} is built for {MACHINES.get(e_machine, f'machine {e_machine}')} (ELF e_machine "
                        f"{e_machine}); {host}, which needs {MACHINES.get(want_machine)}: export the FMU on or for this machine")
    if e_type != ET_DYN:
        problems.append(f"{where} is {ELF_TYPES.get(e_type, f'ELF type {e_type}')}, not a shared library")
    if problems:
        return problems
    truncated = f"{where} is truncated: {size} bytes, but its"
    if e_phoff + e_phnum * e_phentsize > size:
        return [f"{truncated} program headers end at byte {e_phoff + e_phnum * e_phentsize} "
                "(an interrupted copy or a full disk?); export or copy the FMU again"]
    ph = order + ("IIQQQQQQ" if bits == 64 else "IIIIIIII")
    for k in range(e_phnum):
        entry = struct.unpack_from(ph, data, e_phoff + k * e_phentsize)
        p_type, p_offset, p_filesz = (entry[0], entry[2], entry[5]) if bits == 64 else (entry[0], entry[1], entry[4])
        if p_type == PT_LOAD and p_offset + p_filesz > size:
            return [f"{truncated} loadable segment {k} ends at byte {p_offset + p_filesz} "
                    "(an interrupted copy or a full disk?); export or copy the FMU again"]
    if e_shnum and e_shoff + e_shnum * e_shentsize > size:
        return [f"{truncated} section headers end at byte {e_shoff + e_shnum * e_shentsize} "
                "(an interrupted copy or a full disk?); export or copy the FMU again"]
    return []


def _describe_non_elf(data: bytes) -> str:
    if not data:
        return "the file is empty"
    if data[:2] == b"MZ":
        return "it is a Windows DLL (PE)"
    if data[:4] in (b"\xcf\xfa\xed\xfe", b"\xfe\xed\xfa\xcf", b"\xca\xfe\xba\xbe", b"\xce\xfa\xed\xfe"):
        return "it is a macOS (Mach-O) library"
    head = data[:40]
    if all(32 <= b < 127 or b in (9, 10, 13) for b in head):
        return f"it is text ({head.decode().splitlines()[0][:40]!r}...), e.g. a Git LFS pointer checked out as is"
    return f"it starts with bytes {head[:8].hex(' ')}"


def _probe(data: bytes, where: str, host: str, functions: tuple[str, ...]) -> list[str]:
    """dlopen in a child process: whatever the library does while loading, the caller lives."""
    with tempfile.TemporaryDirectory(prefix="pysim-probe-") as tmp:
        so = Path(tmp) / where.rsplit("/", 1)[-1]
        so.write_bytes(data)
        try:
            proc = subprocess.run([sys.executable, "-I", "-S", "-c", _PROBE, str(so), *functions],
                                  capture_output=True, text=True, timeout=PROBE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return [f"{where} did not finish loading within {PROBE_TIMEOUT_S:g} s (its initialization hangs)"]
    out = proc.stdout.strip().replace(str(so), where.split(": ", 1)[1])
    if proc.returncode == 0:
        return []
    if proc.returncode < 0:
        name = signal.Signals(-proc.returncode).name
        return [f"{where} killed the process that loaded it with {name} (the library is damaged or its "
                f"initialization crashes); it was loaded in a separate process, so nothing else was lost"]
    if proc.returncode == 2:
        return [f"{where} cannot be loaded ({host}): {out}"]
    if proc.returncode == 3:
        return [f"{where} does not export the FMI functions {out.replace(' ', ', ')}; it is not a library of "
                "the FMI version its modelDescription.xml declares, or was built with a function prefix"]
    return [f"{where}: the load probe failed (exit code {proc.returncode}): {(proc.stderr or out).strip()[-500:]}"]


def _measure(fmu: Path) -> None:
    """Print what the checks cost (the numbers in the module docstring)."""
    import time

    md = fmpy.read_model_description(str(fmu), validate=False)
    ident = (md.coSimulation or md.modelExchange).modelIdentifier
    functions = _fmi_functions(md.fmiVersion, md.coSimulation is not None, ident)
    member = f"binaries/{platform_folder(md.fmiVersion)}/{ident}{fmpy.sharedLibraryExtension}"
    n = 20
    with zipfile.ZipFile(fmu) as zf:
        data = zf.read(member)
    t0 = time.perf_counter()
    for _ in range(n):
        with zipfile.ZipFile(fmu) as zf:
            zf.read(member)
        _elf_problems(data, "x", fmpy.platform, "")
    t_elf = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n):
        result = _probe(data, f"{fmu.name}: x.so", "", functions)
    t_probe = (time.perf_counter() - t0) / n
    print(f"{fmu.name}: zip + ELF checks {t_elf * 1e3:.2f} ms, child dlopen probe {t_probe * 1e3:.1f} ms "
          f"(mean of {n}; {result or 'loadable'})")


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        _measure(Path(arg))
