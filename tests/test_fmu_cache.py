"""fmus/cache.py: the FMUs are rebuilt when an input of the build changed, and only then; a build that
did not finish, or an FMU changed since, is never taken for a complete one. Real builds of the
smallest model (WashoutFilter) from a copy of the package, so the repository's own build/ is untouched
(the quick tier keeps the hash test; the session's own build/fmus goes through the cache anyway)."""

from __future__ import annotations

import shutil
from pathlib import Path

import casadi
import fmpy
import pytest

from fmus import cache
from fmus.build import PACKAGE_DIR
from fmus.cache import STAMP, build_if_stale, is_fresh, source_hash
from fmus.frontend import ModelicaError

MODEL = ["WashoutFilter"]
BROKEN = """within AcrobotCosim;
model Broken "uses a variable nobody declared"
  Real x;
equation
  der(x) = undeclared;
end Broken;
"""


@pytest.fixture
def package(tmp_path) -> Path:
    return Path(shutil.copytree(PACKAGE_DIR, tmp_path / PACKAGE_DIR.name))


def built(out: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in out.glob("*.fmu")}


def simulates(fmu: Path) -> None:
    """The FMU is whole: fmpy reads it and runs it."""
    result = fmpy.simulate_fmu(fmu, stop_time=0.01, output_interval=0.002)
    assert len(result) == 6


def start_of(fmu: Path, name: str) -> str:
    return next(v.start for v in fmpy.read_model_description(fmu).modelVariables if v.name == name)


@pytest.mark.slow  # 2-3 real builds: 9-17 s a test, measured on the loaded 2-core machine
def test_unchanged_sources_build_nothing_and_a_changed_one_rebuilds(package, tmp_path):
    out = tmp_path / "fmus"
    assert [r.model for r in build_if_stale(MODEL, out, package)] == MODEL
    first = built(out)
    assert build_if_stale(MODEL, out, package) == [] and built(out) == first  # not even rewritten
    digest = source_hash(package)
    assert is_fresh(out, digest, MODEL) and not is_fresh(out, digest, None)  # one model built, not all
    assert not is_fresh(out, digest, MODEL, {"fmi_versions": "2,3"})  # a build with other options is another build
    mo = package / "WashoutFilter.mo"
    mo.write_text(mo.read_text().replace("= 0.01", "= 0.02", 1))  # the filter's default time constant
    assert [r.model for r in build_if_stale(MODEL, out, package)] == MODEL
    assert built(out) != first
    assert float(start_of(out / "WashoutFilter.fmu", "T")) == 0.02
    simulates(out / "WashoutFilter.fmu")


@pytest.mark.slow  # 2-3 real builds: 9-17 s a test, measured on the loaded 2-core machine
def test_a_build_that_failed_half_way_is_not_trusted(package, tmp_path):
    """WashoutFilter is written, then Broken fails: the folder's stamp is gone, so asking again for
    the same sources as the last complete build rebuilds rather than trusting what is there."""
    out = tmp_path / "fmus"
    build_if_stale(MODEL, out, package)
    (package / "Broken.mo").write_text(BROKEN)
    with pytest.raises(ModelicaError, match="Broken"):
        build_if_stale([*MODEL, "Broken"], out, package)
    assert (out / "WashoutFilter.fmu").is_file() and not (out / STAMP).exists()
    (package / "Broken.mo").unlink()
    assert [r.model for r in build_if_stale(MODEL, out, package)] == MODEL


@pytest.mark.slow  # 2-3 real builds: 9-17 s a test, measured on the loaded 2-core machine
def test_an_fmu_changed_since_the_build_is_rebuilt(package, tmp_path):
    out = tmp_path / "fmus"
    build_if_stale(MODEL, out, package)
    fmu = out / "WashoutFilter.fmu"
    fmu.write_bytes(fmu.read_bytes()[:100])  # as a copy that stopped half-way leaves it
    assert [r.model for r in build_if_stale(MODEL, out, package)] == MODEL
    simulates(fmu)
    assert build_if_stale(MODEL, out, package) == []


def test_the_hash_covers_the_exporter_the_c_layer_and_the_tools(package, tmp_path, monkeypatch):
    """No build needed: each input of a build changes the hash on its own."""
    code = Path(shutil.copytree(Path(cache.__file__).parent, tmp_path / "fmus", ignore=shutil.ignore_patterns("__pycache__")))
    base = source_hash(package, code)
    assert source_hash(package, code) == base
    seen = {base}
    for path in (code / "c" / "fmi2_layer.c", code / "c_sources.py", package / "package.order"):
        original = path.read_bytes()
        path.write_bytes(original + b"\n")
        seen.add(source_hash(package, code))
        path.write_bytes(original)
    (code / "c" / "new_layer.c").write_text("/* a new C file of the exporter */\n")
    seen.add(source_hash(package, code))
    (code / "c" / "new_layer.c").unlink()
    (code / "notes.txt").write_text("not code: not an input\n")
    assert source_hash(package, code) == base
    monkeypatch.setattr(casadi, "__version__", "0.0.0")
    seen.add(source_hash(package, code))
    assert len(seen) == 6, "each change above must give its own hash"


def test_the_same_versions_written_otherwise_are_the_same_build(package, tmp_path):
    """setup.sh asks for --fmi 2,3 as a string, the tests' fixture as a string too, a script may
    pass (2, 3): one build, so no caller rebuilds another's FMUs; and no versions is (2,)."""
    from fmus.cache import _options

    assert _options({"fmi_versions": "2,3"}) == _options({"fmi_versions": (2, 3)}) == _options({"fmi_versions": "2.0,3"})
    assert _options({}) == _options({"fmi_versions": "2"}) != _options({"fmi_versions": "2,3"})
