"""Shared fixtures: the FMUs built from modelica/ (when their sources changed), the bench firmware and
its emulator built once per session, and an fmpy slave opener."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import pytest
from fmpy.fmi2 import (  # the C allocators fmpy passes to FMUs
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)

from fmus.cache import build_if_stale
from pysim.cosim.system import FMU_DIR_ENV

ROOT = Path(__file__).resolve().parent.parent
FMU_DIR = ROOT / "build" / "fmus"


@pytest.fixture(scope="session", autouse=True)
def native_core() -> Path:
    """The native stepping core, built if missing or older than its source (as setup.sh builds it),
    so the default runs in every test use it and tests/test_native.py compares it with the Python loop."""
    from pysim.cosim import native

    if native.is_stale():
        native.build()
    assert native.library() is not None
    return native.LIB_PATH


@pytest.fixture(scope="session")
def fmu_dir() -> Iterator[Path]:
    """Every model built into build/fmus, so the tests always exercise the current sources (rebuilt
    only when a source, the exporter or a tool changed: fmus/cache.py), and named as ``${FMU_DIR}``
    for the system files (PYSIM_FMU_DIR)."""
    build_if_stale(out_dir=FMU_DIR, fmi_versions="2,3")  # as setup.sh builds them, so neither rebuilds the other's
    previous = os.environ.get(FMU_DIR_ENV)
    os.environ[FMU_DIR_ENV] = str(FMU_DIR)
    yield FMU_DIR
    if previous is None:
        os.environ.pop(FMU_DIR_ENV, None)
    else:
        os.environ[FMU_DIR_ENV] = previous


@pytest.fixture(scope="session")
def emulated_firmware() -> Path:
    """The release firmware's ELF and the emulator harness, built once per session at their default
    places (build/firmware, build/emulator), where ``port = "emulated"`` looks. A skip, or a failure
    under CI=true, without the AVR toolchain or libsimavr (tests/hil_support.py)."""
    from tests.hil_support import build_emulated

    return build_emulated("the emulated firmware")


@pytest.fixture(scope="session")
def c_fmu_dir(tmp_path_factory) -> Path:
    """The hand-written test FMUs of tests/c_fmus (TypedIO, Crashy), built once per session."""
    from tests.c_fmus import build_c_fmu, models

    out = tmp_path_factory.mktemp("c_fmus")
    for name in models():
        build_c_fmu(name, out)
    return out


@dataclass
class Slave:
    """An instantiated FMU with its log messages collected (fmpy's own FMU2Slave underneath)."""

    fmu: FMU2Slave
    vr: dict[str, int]
    logs: list[str] = field(default_factory=list)

    def set(self, **values: float) -> None:
        self.fmu.setReal([self.vr[k] for k in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])


@pytest.fixture
def open_slave(fmu_dir, tmp_path):
    """Factory: open_slave("Acrobot") -> Slave, instantiated (not yet initialized)."""
    opened: list[Slave] = []

    def _open(model: str) -> Slave:
        path = fmu_dir / f"{model}.fmu"
        md = fmpy.read_model_description(path)
        unzip = fmpy.extract(path, unzipdir=tmp_path / f"{model}-{len(opened)}")
        slave = Slave(
            FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=model),
            {v.name: v.valueReference for v in md.modelVariables if v.type == "Real"},
        )

        def logger(env, name, status, category, message):
            slave.logs.append(message.decode())

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        slave._callbacks = callbacks  # keep the ctypes callbacks alive as long as the instance
        slave.fmu.instantiate(callbacks=callbacks)
        opened.append(slave)
        return slave

    yield _open
    for s in opened:
        try:
            s.fmu.freeInstance()
        except Exception:
            pass
        shutil.rmtree(s.fmu.unzipDirectory, ignore_errors=True)
