"""A batch study over an SSP, or over a TOML system that includes one, runs the same rows from the
parent's files and from the payload a Dask worker gets (FMUs as bytes, no SSP on its disk)."""

from __future__ import annotations

from pathlib import Path

import pytest

import pysim
from pysim.batch.case import CaseRunner, make_payload
from pysim.batch.sampling import make_cases
from pysim.batch.study import parse_study
from tests.ssp_files import write_folder, zip_folder
from tests.test_ssp_include import BENCH_SSD, around


@pytest.mark.parametrize("base", ["plant.ssp", "around.toml"])
def test_a_study_over_an_ssp_gives_the_same_rows_through_the_worker_payload(tmp_path: Path, fmu_dir: Path,
                                                                            base: str) -> None:
    fmus = {f"resources/{n}.fmu": fmu_dir / f"{n}.fmu" for n in ("Acrobot", "ServoPID", "WashoutFilter")}
    zip_folder(write_folder(tmp_path / "plant", BENCH_SSD, fmus), tmp_path / "plant.ssp")
    (tmp_path / "around.toml").write_text(around("bench_servo.toml", "plant.ssp", ("plant", "servo", "washout")))
    metrics = '["E_final"]' if base == "around.toml" else "[]"
    (tmp_path / "study.toml").write_text(f'system = "{base}"\nseed = 1\nmetrics = {metrics}\n\n[simulation]\nstop_time = 1.0\n\n'
                                         '[vary."servo.k_p"]\nvalues = [4.0, 5.0]\n')
    study = parse_study(tmp_path / "study.toml")
    system = pysim.load(study.system, overrides=study.overrides, stop_time=study.stop_time)
    local, shipped = CaseRunner(study), CaseRunner(study, make_payload(study, system))
    assert shipped.system_path.parent != tmp_path  # the worker's copy, where no SSP is
    for case in make_cases(study):
        a, _ = local.run(case)
        b, _ = shipped.run(case)
        assert a["status"] == b["status"] == "completed", (a["error"], b["error"])
        assert {k: v for k, v in a.items() if k != "wall_s"} == {k: v for k, v in b.items() if k != "wall_s"}
