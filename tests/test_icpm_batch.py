"""Plant swapping through batch: the cart-pendulum ICPM study on the local pool, with pysim.acrobot made
unimportable in the command and in every worker (a sitecustomize that refuses it), so the claim "no
acrobot import on the path" is checked by the runs themselves, not by reading the code."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "studies" / "icpm_cart_pendulum_perturbations.toml"
REFUSE_ACROBOT = '''
import importlib.abc, sys
class _Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "pysim.acrobot" or name.startswith("pysim.acrobot."):
            raise ImportError(f"{name} imported on the plant-swap path")
        return None
sys.meta_path.insert(0, _Refuse())
'''


def test_the_cart_pendulum_study_runs_on_the_local_pool_without_acrobot(fmu_dir, tmp_path):
    guard = tmp_path / "guard"
    guard.mkdir()
    (guard / "sitecustomize.py").write_text(REFUSE_ACROBOT)
    env = dict(os.environ, PYSIM_FMU_DIR=str(fmu_dir),
               PYTHONPATH=os.pathsep.join([str(guard), str(ROOT), os.environ.get("PYTHONPATH", "")]))
    probe = subprocess.run([sys.executable, "-c", "import pysim.acrobot"], env=env, capture_output=True, text=True)
    assert probe.returncode != 0 and "plant-swap path" in probe.stderr, "the guard is active"

    out = tmp_path / "study"
    proc = subprocess.run([sys.executable, "-m", "pysim", "batch", str(STUDY), "--out", str(out), "--workers", "2",
                           "--runs", "4"], env=env, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    df = pq.read_table(out / "results.parquet").to_pandas()
    print(df[["plant.x", "plant.dx", "plant.dtheta", "convergence_rate", "e_norm_final", "e_reduction"]])
    assert len(df) == 4 and (df["status"] == "completed").all()
    assert df["plant.x"].nunique() == 4, "the runs start from different perturbations"
    assert (df["crossings"] >= 6).all()
    assert (df["convergence_rate"] < 0.8).all(), "||e(k)|| contracts at every start"
    assert (df["e_reduction"] < 0.3).all() and (df["e_norm_final"] < 0.02).all()
