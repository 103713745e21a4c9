"""Load-time checks of an FMU's shared library (pysim.cosim.fmu_binary) on real damaged copies
of real FMUs: each names the file inside the FMU and the platform, and nothing crashes."""

from __future__ import annotations

import os
import platform
import subprocess
import zipfile

import fmpy
import pytest

from fmus.build import c_compiler
from pysim.cosim import fmu_binary
from pysim.cosim.fmu_binary import binary_problems
from tests.c_fmus import build_c_fmu, not_elf_copy, rewrite_fmu, truncated_copy, without_binaries, wrong_machine_copy

SO = f"binaries/{fmpy.platform}/TypedIO.so"


@pytest.fixture(scope="module")
def typed_io(tmp_path_factory):
    return build_c_fmu("TypedIO", tmp_path_factory.mktemp("c_fmus"))


def problems(fmu):
    return binary_problems(fmu, fmpy.read_model_description(fmu))


def test_sound_fmus_have_no_problems(typed_io, fmu_dir):
    assert problems(typed_io) == []
    assert problems(fmu_dir / "Acrobot.fmu") == []


@pytest.mark.parametrize("size", [1000, 20000, -1])
def test_a_truncated_library_is_reported_without_loading_it(typed_io, tmp_path, size):
    """Cut to 1000 bytes, dlopen dies by SIGBUS (tried below); cut by one byte it would load.
    The ELF checks catch both, so the report is about truncation, not a signal."""
    full = zipfile.ZipFile(typed_io).getinfo(SO).file_size
    cut = size if size > 0 else full + size
    broken = truncated_copy(typed_io, tmp_path / "TypedIO.fmu", size=cut)
    [msg] = problems(broken)
    assert msg.startswith(f"TypedIO.fmu: {SO} is truncated: {cut} bytes, but its ")
    assert "ends at byte" in msg or "end at byte" in msg


def test_the_probe_survives_a_library_that_kills_dlopen(typed_io):
    """The child-process probe on its own: the 1000-byte library kills the process loading it
    (the issue's SIGBUS), and this process lives to report it."""
    data = zipfile.ZipFile(typed_io).read(SO)[:1000]
    [msg] = fmu_binary._probe(data, f"TypedIO.fmu: {SO}", "here", ())
    assert "killed the process that loaded it with SIG" in msg, msg


def test_no_binaries_for_this_platform_lists_what_the_fmu_has(typed_io, tmp_path):
    [msg] = problems(without_binaries(typed_io, tmp_path / "none.fmu"))
    assert f"none.fmu has no binaries/{fmpy.platform}/ folder" in msg
    assert f"this platform is {fmpy.platform} ({platform.machine()})" in msg and "no binaries at all" in msg
    moved = without_binaries(typed_io, tmp_path / "moved.fmu")
    with zipfile.ZipFile(moved, "a") as zf:  # libraries for other platforms only
        zf.writestr("binaries/win64/TypedIO.dll", b"MZ")
        zf.writestr("binaries/darwin64/TypedIO.dylib", b"\xcf\xfa\xed\xfe")
    [msg] = problems(moved)
    assert "it has binaries for darwin64, win64" in msg


def test_a_library_with_another_name_lists_the_folder(typed_io, tmp_path):
    renamed = tmp_path / "renamed.fmu"
    with zipfile.ZipFile(typed_io) as src, zipfile.ZipFile(renamed, "w") as dst:
        for info in src.infolist():
            dst.writestr(info.filename.replace("TypedIO.so", "typedio.so"), src.read(info))
    [msg] = problems(renamed)
    assert f"has no {SO} (the modelIdentifier is 'TypedIO'); binaries/{fmpy.platform}/ holds: typedio.so" in msg


def test_a_file_that_is_not_elf_is_named(typed_io, tmp_path):
    [msg] = problems(not_elf_copy(typed_io, tmp_path / "lfs.fmu"))
    assert msg.startswith(f"lfs.fmu: {SO} is not an ELF shared library: it is text ('version https://git-lfs")
    windows = rewrite_fmu(typed_io, tmp_path / "pe.fmu", lambda m, d: b"MZ\x90\x00" + bytes(200) if m == SO else d)
    assert "it is a Windows DLL (PE)" in problems(windows)[0]


@pytest.mark.skipif(platform.machine() != "x86_64", reason="the wrong-architecture copy is an aarch64 library on x86_64")
def test_a_library_for_another_architecture_is_named(typed_io, tmp_path):
    [msg] = problems(wrong_machine_copy(typed_io, tmp_path / "arm.fmu"))
    assert msg == (f"arm.fmu: {SO} is built for AArch64 (64-bit ARM) (ELF e_machine 183); this platform is "
                   f"{fmpy.platform} (x86_64), which needs x86-64: export the FMU on or for this machine")


def test_a_32_bit_library_is_named(typed_io, tmp_path):
    broken = rewrite_fmu(typed_io, tmp_path / "w32.fmu", lambda m, d: d[:4] + b"\x01" + d[5:] if m == SO else d)
    assert problems(broken) == [f"w32.fmu: {SO} is a 32-bit library; this platform is {fmpy.platform} "
                                f"({platform.machine()}), which needs 64-bit"]


def _compile(tmp_path, name, code, *args):
    src = tmp_path / f"{name}.c"
    src.write_text(code)
    subprocess.run([c_compiler(), "-shared", "-fPIC", str(src), "-o", str(tmp_path / f"lib{name}.so"), *args],
                   check=True, capture_output=True)
    return tmp_path / f"lib{name}.so"


def test_the_probe_reports_the_loaders_error_for_a_missing_dependency(typed_io, tmp_path):
    """A library linked against one that is not installed here: only dlopen can tell, and its
    own error text is the most useful thing to show."""
    dep = _compile(tmp_path, "gonedep", "int gone(void) { return 1; }\n")
    lib = _compile(tmp_path, "needsdep", "int gone(void);\nint f(void) { return gone(); }\n",
                   f"-L{tmp_path}", "-lgonedep")
    os.remove(dep)
    data = lib.read_bytes()
    broken = rewrite_fmu(typed_io, tmp_path / "dep.fmu", lambda m, d: data if m == SO else d)
    [msg] = problems(broken)
    assert msg.startswith(f"dep.fmu: {SO} cannot be loaded (this platform is {fmpy.platform}")
    assert "libgonedep.so: cannot open shared object file" in msg
    assert str(tmp_path) not in msg.split("cannot be loaded")[0]


def test_the_probe_lists_missing_fmi_functions(typed_io, tmp_path):
    lib = _compile(tmp_path, "partial", "const char *fmi2GetVersion(void) { return \"2.0\"; }\n")
    data = lib.read_bytes()
    [msg] = problems(rewrite_fmu(typed_io, tmp_path / "partial.fmu", lambda m, d: data if m == SO else d))
    assert f"partial.fmu: {SO} does not export the FMI functions fmi2CancelStep, " in msg
    assert "fmi2DoStep" in msg and "fmi2GetVersion" not in msg


def test_a_file_that_is_not_a_zip_is_named(typed_io, tmp_path):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    [msg] = binary_problems(bad, fmpy.read_model_description(typed_io))
    assert msg.startswith("bad.fmu is not a valid zip archive")


def test_results_are_cached_by_path_size_and_mtime(typed_io, tmp_path, monkeypatch):
    calls = []
    real = fmu_binary._problems
    monkeypatch.setattr(fmu_binary, "_problems", lambda *a: calls.append(a) or real(*a))
    fmu_binary._cached.cache_clear()
    copy = tmp_path / "c.fmu"
    copy.write_bytes(typed_io.read_bytes())
    md = fmpy.read_model_description(copy)
    assert binary_problems(copy, md) == binary_problems(copy, md) == []
    assert len(calls) == 1
    truncated_copy(typed_io, copy)  # the same path, now damaged: size and mtime change
    assert "is truncated" in binary_problems(copy, md)[0]
    assert len(calls) == 2


def test_the_module_names_no_plant():
    assert "acrobot" not in open(fmu_binary.__file__).read().lower()


def test_a_library_that_passed_is_not_probed_again_by_the_next_process(typed_io, tmp_path, monkeypatch):
    """The disk cache: keyed by the library's bytes, it holds passes only."""
    monkeypatch.setenv(fmu_binary.PROBE_CACHE_ENV, str(tmp_path / "cache"))
    children = []
    real_run = fmu_binary.subprocess.run
    monkeypatch.setattr(fmu_binary.subprocess, "run",  # counts the probes (not the compiler run below)
                        lambda cmd, **k: (children.append(cmd) if fmu_binary._PROBE in cmd else None) or real_run(cmd, **k))
    md = fmpy.read_model_description(typed_io)
    fmu_binary._cached.cache_clear()
    assert binary_problems(typed_io, md) == [] and len(children) == 1
    fmu_binary._cached.cache_clear()  # as in a new process
    assert binary_problems(typed_io, md) == [] and len(children) == 1  # remembered: no child
    assert len(list((tmp_path / "cache").iterdir())) == 1
    lib = _compile(tmp_path, "partial", "const char *fmi2GetVersion(void) { return \"2.0\"; }\n")
    data = lib.read_bytes()
    partial = rewrite_fmu(typed_io, tmp_path / "partial.fmu", lambda m, d: data if m == SO else d)
    for _ in range(2):  # a failure is probed again each time, never remembered
        fmu_binary._cached.cache_clear()
        assert "does not export the FMI functions" in binary_problems(partial, md)[0]
    assert len(children) == 3 and len(list((tmp_path / "cache").iterdir())) == 1
