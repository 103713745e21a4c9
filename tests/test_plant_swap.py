"""Another FMU in the plant's place: by one CLI option (--fmu) or one line (fmu = ...), with
roles mapping its variable names to the ones the controller needs."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fmus.build import PACKAGE_DIR, build

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"


def pysim(fmu_dir: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYSIM_FMU_DIR=str(fmu_dir))
    return subprocess.run([sys.executable, "-m", "pysim", *args], capture_output=True, text=True, cwd=ROOT,
                          env=env, timeout=300)


def variant_plant(tmp_path: Path, name: str, edit) -> Path:
    """Export an Acrobot FMU from an edited copy of the package (another tool's FMU, in effect)."""
    pkg = tmp_path / name / "AcrobotCosim"
    shutil.copytree(PACKAGE_DIR, pkg)
    mo = pkg / "Acrobot.mo"
    mo.write_text(edit(mo.read_text()))
    [result] = build(["Acrobot"], tmp_path / name / "fmus", pkg)
    return result.path


def double_masses(text: str) -> str:
    for p, v in {"m_u": 0.2112, "m_a": 0.1979, "J_u": 0.00129, "J_a": 0.00075}.items():
        text = re.sub(rf"(parameter Real {p}\([^)]*\) = ){v}", rf"\g<1>{2 * v!r}", text)
    return text


def rename_angles(text: str) -> str:
    return re.sub(r"\b(d?)q_(u|a)\b", r"\1theta_\2", text)


@pytest.mark.slow
def test_heavier_plant_behaves_as_the_physics_says(fmu_dir, tmp_path):
    """Doubling every mass and inertia doubles every momentum: with the VNHC atan(I p_u), the
    heavy plant at I = 10 moves exactly like the Table I plant at I = 20, with twice the torque,
    twice E_pi and twice the p_u where E_pi crosses the axis."""
    heavy = variant_plant(tmp_path, "heavy", double_masses)
    a = pysim(fmu_dir, "run", str(FIG5), "--out", str(tmp_path / "a"), "--fmu", f"plant={heavy}", "--stop-time", "10")
    b = pysim(fmu_dir, "run", str(FIG5), "--out", str(tmp_path / "b"), "--stop-time", "10",
              "--set", "controller.I=20", "--set", "initial.I=20")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    ta, tb = pd.read_csv(tmp_path / "a" / "trace.csv"), pd.read_csv(tmp_path / "b" / "trace.csv")
    assert np.max(np.abs(ta["plant.q_u"] - tb["plant.q_u"])) < 1e-8
    assert np.max(np.abs(ta["plant.q_a"] - tb["plant.q_a"])) < 1e-8
    assert np.allclose(ta["plant.p_u"], 2 * tb["plant.p_u"], rtol=1e-6, atol=1e-10)
    assert np.allclose(ta["plant.tau"], 2 * tb["plant.tau"], rtol=1e-6, atol=1e-9)
    sa, sb = (json.loads((tmp_path / x / "summary.json").read_text()) for x in "ab")
    assert sa["E_pi"] == pytest.approx(2 * sb["E_pi"], rel=1e-12)
    assert sa["pu_at_E_pi"] == pytest.approx(2 * sb["pu_at_E_pi"], rel=1e-12)
    assert "heavy" in (tmp_path / "a" / "system.toml").read_text(), "the run records which FMU it used"


@pytest.mark.slow
def test_plant_with_other_names_runs_through_roles(fmu_dir, tmp_path):
    renamed = variant_plant(tmp_path, "renamed", rename_angles)
    text = FIG5.read_text().replace(
        'fmu = "${FMU_DIR}/Acrobot.fmu"',
        f'fmu = "{renamed}"\nroles = {{ q_u = "theta_u", q_a = "theta_a", dq_u = "dtheta_u", dq_a = "dtheta_a" }}',
    )
    scenario = tmp_path / "fig5_renamed.toml"
    scenario.write_text(text)
    a = pysim(fmu_dir, "run", str(scenario), "--out", str(tmp_path / "a"), "--stop-time", "5")
    b = pysim(fmu_dir, "run", str(FIG5), "--out", str(tmp_path / "b"), "--stop-time", "5")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    ta, tb = pd.read_csv(tmp_path / "a" / "trace.csv"), pd.read_csv(tmp_path / "b" / "trace.csv")
    assert np.array_equal(ta["plant.q_u"].to_numpy(), tb["plant.q_u"].to_numpy())


@pytest.mark.slow
def test_plant_missing_a_required_variable_fails_at_load_naming_it(fmu_dir, tmp_path):
    renamed = variant_plant(tmp_path, "renamed", rename_angles)
    proc = pysim(fmu_dir, "check", str(FIG5), "--fmu", f"plant={renamed}")
    assert proc.returncode == 2
    msg = proc.stderr
    assert "q_u" in msg and "theta_u" in msg, msg  # names the missing variable, lists what the FMU has
    assert not (tmp_path / "out").exists()


def test_a_non_co_simulation_or_missing_fmu_is_refused(fmu_dir, tmp_path):
    proc = pysim(fmu_dir, "check", str(FIG5), "--fmu", f"plant={tmp_path / 'nope.fmu'}")
    assert proc.returncode == 2 and "FMU file not found" in proc.stderr
