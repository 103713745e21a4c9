"""Bad input gets a clear error, and nothing crashes: a user's view through the CLI.

Why through the CLI in a child process: the failures guarded here (a damaged library killing
the process by SIGBUS, terminal markup eating ``[simulation]``, a traceback instead of a
sentence) only show at that level.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import fmpy
import pytest

import pysim
from pysim.cosim import toml_writer
from tests.c_fmus import truncated_copy, without_binaries

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pysim", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def fig5_with(tmp_path: Path, plant_fmu: Path) -> Path:
    data = tomllib.loads(FIG5.read_text())
    data["components"]["plant"]["fmu"] = str(plant_fmu)
    path = tmp_path / "s.toml"
    path.write_text(toml_writer.dumps(data))
    return path


@pytest.mark.parametrize("command", ["check", "run"])
def test_truncated_library_is_reported_at_load_not_by_a_signal(fmu_dir, tmp_path, command):
    broken = truncated_copy(fmu_dir / "Acrobot.fmu", tmp_path / "Broken.fmu")
    args = [command, str(fig5_with(tmp_path, broken))] + (["--out", str(tmp_path / "out")] if command == "run" else [])
    res = cli(*args)
    assert res.returncode == 2, (res.returncode, res.stderr)  # not -7 (SIGBUS)
    assert "component 'plant'" in res.stderr and f"binaries/{fmpy.platform}/Acrobot.so" in res.stderr
    assert "truncated" in res.stderr and "Traceback" not in res.stderr
    # one problem only: no follow-on errors about the controller's model_from or the [initial] table
    assert res.stderr.count("\n  - ") == 1, res.stderr


def test_missing_platform_binary_names_what_the_fmu_has(fmu_dir, tmp_path):
    broken = without_binaries(fmu_dir / "Acrobot.fmu", tmp_path / "NoBin.fmu")
    res = cli("check", str(fig5_with(tmp_path, broken)))
    assert res.returncode == 2 and f"binaries/{fmpy.platform}" in res.stderr and fmpy.platform in res.stderr


def test_table_names_survive_the_terminal(fmu_dir, tmp_path):
    data = tomllib.loads(FIG5.read_text())
    data["simulation"]["order"] = ["controller"]
    data["initial"]["q_u"] = "up"
    path = tmp_path / "s.toml"
    path.write_text(toml_writer.dumps(data))
    res = cli("check", str(path))
    assert res.returncode == 2
    assert "unknown keys in [simulation]: ['order']" in res.stderr
    assert "[initial].q_u must be a number" in res.stderr


def test_a_non_number_block_parameter_names_block_and_parameter(fmu_dir):
    res = cli("check", str(FIG5), "--set", "controller.kp=abc")
    assert res.returncode == 2
    assert "component 'controller' (pysim.acrobot.vnhc:VNHCController): parameter 'kp' must be a number, got 'abc'" \
        in res.stderr
    res = cli("check", str(FIG5), "--set", "controller.gain=3")
    assert "unknown parameter 'gain'; parameters: generated, kd, kp, mode, q_a_limit, qbar_a, tau_max" in res.stderr


def test_a_missing_fmu_gives_one_error_not_a_cascade(fmu_dir, tmp_path):
    res = cli("check", str(fig5_with(tmp_path, tmp_path / "nowhere.fmu")))
    assert res.returncode == 2 and "FMU file not found" in res.stderr
    assert "(none)" not in res.stderr and res.stderr.count("\n  - ") == 1, res.stderr


def test_a_coarse_step_is_warned_about_and_still_accurate(fmu_dir):
    system = pysim.load(FIG5, step=0.1, stop_time=1.0)
    assert any("step 0.1 s is large for block 'controller'" in w and "0.01 s" in w for w in system.warnings)
    res = cli("check", str(FIG5), "--step", "0.1", "--stop-time", "1")
    assert res.returncode == 0 and "warning: step 0.1 s is large for block 'controller'" in res.stderr


def test_extracted_fmus_are_removed_after_a_failed_load(fmu_dir):
    """[initial] instantiates the plant at load (extracting it); a later problem must not leave it in /tmp."""
    proc = subprocess.Popen([sys.executable, "-m", "pysim", "check", str(FIG5), "--set", "controller.kp=abc"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "kp" in err
    left = list(Path(tempfile.gettempdir()).glob(f"pysim-fmu-{proc.pid}-*"))
    assert left == []


def test_unknown_variable_lists_what_exists(fmu_dir):
    res = cli("check", str(FIG5), "--set", "plant.q_x=1")
    assert res.returncode == 2
    assert "no variable 'q_x'; variables that take a start value:" in res.stderr and "dq_u" in res.stderr


def test_an_fmi_version_edited_by_hand_is_named_not_dumped(fmu_dir, tmp_path):
    """An FMI 2.0 FMU whose fmiVersion was edited to 3.0: fmpy's schema check lists every element
    that breaks the FMI 3.0 schema; the user is told, in one paragraph, that the file does not match
    the version it declares, with the count, the first problems and the fix."""
    from tests.c_fmus import rewrite_fmu

    def edit(member: str, data: bytes) -> bytes:
        return data.replace(b'fmiVersion="2.0"', b'fmiVersion="3.0"') if member == "modelDescription.xml" else data

    fake = rewrite_fmu(fmu_dir / "Acrobot.fmu", tmp_path / "Fake3.fmu", edit)
    proc = cli("check", str(fig5_with(tmp_path, fake)))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    err = proc.stderr
    assert "Fake3.fmu's modelDescription.xml does not follow the FMI 3.0 schema it declares" in err
    assert "5 problems" in err and "and 3 more" in err and "export it again" in err
    assert "Traceback" not in err and err.count("ERROR (line") == 2
