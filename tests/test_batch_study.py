"""Study files and sampling: every bad study is rejected before anything runs; seeds belong to runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pysim.acrobot.dynamics import DYNAMIC_ROLES, AcrobotParams
from pysim.acrobot.regions import EnergySublevelSet
from pysim.batch.command import prepare, run_batch
from pysim.batch.sampling import make_cases, run_seed
from pysim.batch.study import StudyError, parse_study
from tests.batch_support import FIG5, fig5_random_study, write

TABLE_ONE = {k: getattr(AcrobotParams.table_one(), k) for k in DYNAMIC_ROLES}


def study(tmp_path, body: str, name: str = "s.toml"):
    return write(tmp_path / name, f'system = "{FIG5}"\n' + body)


def problems(path) -> str:
    with pytest.raises(StudyError) as info:
        prepare(path)
    return str(info.value)


# ------------------------------------------------------------------ bad study files
def test_unknown_override_key_is_named_before_anything_runs(fmu_dir, tmp_path):
    p = study(tmp_path, 'runs = 2\n[vary."plant.b_uu"]\nlow = 0.0\nhigh = 0.1\n')
    text = problems(p)
    assert "run 0's overrides" in text and "b_uu" in text
    assert not (tmp_path / "out").exists()


def test_unknown_component_in_overrides(fmu_dir, tmp_path):
    text = problems(study(tmp_path, '[vary."ctrl.I"]\nvalues = [1.0]\n'))
    assert "no component 'ctrl'" in text and "controller" in text


def test_reversed_bounds_and_bad_distribution_are_all_listed(fmu_dir, tmp_path):
    p = study(tmp_path, 'runs = 3\n[vary."initial.q_u"]\nlow = 0.1\nhigh = -0.1\n'
                        '[vary."plant.b_u"]\ndistribution = "gauss"\n[vary."initial.p_u"]\ndistribution = "normal"\n'
                        'mean = 0.0\nstd = -1.0\n')
    text = problems(p)
    assert "bounds reversed" in text and "swap them" in text
    assert "'gauss' is not one of uniform, normal" in text
    assert "std > 0" in text


def test_region_that_rejects_everything(fmu_dir, tmp_path):
    # the proposal box lies entirely outside the sublevel set
    p = fig5_random_study(tmp_path, runs=3).read_text().replace("low = -0.0982\nhigh = 0.0982", "low = 0.5\nhigh = 0.6")
    p = write(tmp_path / "far.toml", p.replace("[sampling.region]", "[sampling.region]\nmax_tries = 50"))
    text = problems(p)
    assert "accepted none of 50 proposals for run 0" in text and "initial.q_u" in text


def test_zero_runs(fmu_dir, tmp_path):
    assert "zero runs" in problems(study(tmp_path, 'runs = 0\n[vary."initial.q_u"]\nlow = 0.0\nhigh = 0.1\n'))
    p = study(tmp_path, 'runs = 5\n[vary."initial.q_u"]\nlow = 0.0\nhigh = 0.1\n', "five.toml")
    with pytest.raises(StudyError, match="zero runs"):
        prepare(p, runs=0)


def test_base_system_that_does_not_load(fmu_dir, tmp_path):
    broken = write(tmp_path / "broken.toml", FIG5.read_text().replace('to = "plant.tau"', 'to = "plant.torque"')
                   .replace("${FMU_DIR}", str(fmu_dir)))
    p = write(tmp_path / "s.toml", f'system = "{broken}"\nruns = 2\n[vary."initial.q_u"]\nlow = 0.0\nhigh = 0.1\n')
    text = problems(p)
    assert "the base system does not load" in text and "torque" in text
    missing = write(tmp_path / "m.toml", 'system = "nowhere.toml"\nruns = 1\n[vary."a.b"]\nvalues = [1]\n')
    assert "system file 'nowhere.toml' not found" in problems(missing)


def test_unknown_metric_is_caught_by_the_worker_probe_before_any_run(fmu_dir, tmp_path):
    p = study(tmp_path, 'metrics = ["rotation_onset", "E_final"]\n[simulation]\nstop_time = 1.0\n'
                        '[vary."initial.q_u"]\nvalues = [0.05, 0.06]\n')
    with pytest.raises(StudyError) as info:
        run_batch(p, tmp_path / "out", progress=False)
    assert "['rotation_onset'] are not summary keys" in str(info.value) and "rotation_onset_s" in str(info.value)
    assert not (tmp_path / "out" / "journal.jsonl").exists()


def test_unknown_keys_and_typos_in_tables(tmp_path):
    p = write(tmp_path / "s.toml", 'sytem = "x"\nruns = 2\n[sampling]\nmethod = "montecarlo"\n')
    with pytest.raises(StudyError) as info:
        parse_study(p)
    text = str(info.value)
    assert "unknown keys in the study: ['sytem']" in text
    assert "system = \"path/to/system.toml\" is missing" in text
    assert "'montecarlo' is not one of grid, list, random, lhs, sobol" in text


def test_cli_exits_2_with_the_message(fmu_dir, tmp_path):
    import subprocess
    import sys

    p = study(tmp_path, 'runs = 2\n[vary."initial.q_u"]\nlow = 0.2\nhigh = 0.1\n')
    proc = subprocess.run([sys.executable, "-m", "pysim", "batch", str(p), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "bounds reversed" in proc.stderr


# ------------------------------------------------------------------ sampling
def test_seeds_belong_to_runs_not_to_the_run_count(fmu_dir, tmp_path):
    p = fig5_random_study(tmp_path, runs=30)
    all_cases = prepare(p).cases
    first = prepare(p, runs=7).cases
    assert [c.values for c in first] == [c.values for c in all_cases[:7]]
    assert [c.seed for c in all_cases] == [run_seed(7, i) for i in range(30)]
    # the same as SeedSequence(seed).spawn(n)[i]
    spawned = np.random.SeedSequence(7).spawn(30)
    assert all(int(s.generate_state(1, np.uint64)[0]) >> 1 == c.seed for s, c in zip(spawned, all_cases, strict=True))


def test_rejection_samples_lie_in_the_sublevel_set_and_fill_it(fmu_dir, tmp_path):
    cases = prepare(fig5_random_study(tmp_path, runs=400)).cases
    region = EnergySublevelSet(TABLE_ONE, q_u=math.pi / 32)
    q = np.array([c.values["initial.q_u"] for c in cases])
    p = np.array([c.values["initial.p_u"] for c in cases])
    assert all(region.contains(a, b) for a, b in zip(q, p, strict=True))
    E = region.nominal.E(q, p) / region.level
    # uniform in an (almost) elliptic set: the fraction with E <= 1/2 is about 1/2 (binomial, 400 draws)
    assert 0.40 < np.mean(E <= 0.5) < 0.60
    assert q.min() < -0.07 and q.max() > 0.07 and p.min() < -0.006 and p.max() > 0.006


def test_region_bounds_match_the_nominal_energy_of_table_one():
    region = EnergySublevelSet(TABLE_ONE, q_u=math.pi / 32)
    (qlo, qhi), (plo, phi) = region.bounds()["q_u"], region.bounds()["p_u"]
    assert qhi == pytest.approx(math.pi / 32, rel=1e-12) and qlo == -qhi
    assert region.contains(qhi * 0.999, 0.0) and not region.contains(qhi * 1.001, 0.0)
    assert plo == -phi and region.contains(0.0, phi * 0.999) and not region.contains(0.0, phi * 1.001)
    curve = region.boundary()
    assert np.allclose(region.nominal.E(curve["q_u"], curve["p_u"]), region.level, rtol=1e-9)


def test_grid_list_lhs_sobol_and_normal(tmp_path):
    grid = write(tmp_path / "g.toml", f'system = "{FIG5}"\n[vary."controller.I"]\nvalues = [5.0, 10.0]\n'
                                      'also = ["initial.I"]\n[vary."plant.b_u"]\nvalues = [0.0, 0.1, 0.2]\n')
    s = parse_study(grid)
    cases = make_cases(s)
    assert s.method == "grid" and s.runs == 6
    assert [(c.values["controller.I"], c.values["plant.b_u"]) for c in cases][:4] == [(5.0, 0.0), (5.0, 0.1), (5.0, 0.2),
                                                                                     (10.0, 0.0)]
    assert all(c.overrides["initial.I"] == c.values["controller.I"] for c in cases)
    lst = write(tmp_path / "l.toml", f'system = "{FIG5}"\n[[cases]]\n"plant.b_u" = 0.1\n[[cases]]\n"controller.I" = 3.0\n')
    s = parse_study(lst)
    assert s.method == "list" and s.keys == ("plant.b_u", "controller.I") and s.runs == 2
    for method in ("lhs", "sobol"):
        p = write(tmp_path / f"{method}.toml", f'system = "{FIG5}"\nruns = 16\nseed = 3\n[sampling]\nmethod = "{method}"\n'
                                                '[vary."plant.b_u"]\nlow = 0.0\nhigh = 0.01\n'
                                                '[vary."controller.I"]\ndistribution = "normal"\nmean = 10.0\nstd = 2.0\n'
                                                'low = 8.0\nhigh = 30.0\n')
        cs = make_cases(parse_study(p))
        b = np.array([c.values["plant.b_u"] for c in cs])
        i = np.array([c.values["controller.I"] for c in cs])
        assert b.min() >= 0.0 and b.max() <= 0.01 and i.min() >= 8.0 and i.max() <= 30.0
        if method == "lhs":  # one sample per stratum of width 1/16
            assert sorted(np.floor(b / 0.01 * 16).astype(int)) == list(range(16))
        assert make_cases(parse_study(p))[5].values == cs[5].values  # deterministic


def test_the_batch_package_knows_no_plant_family():
    """Regions and metrics come from the study file; pysim/batch never names pysim.acrobot."""
    from pathlib import Path

    import pysim.batch

    folder = Path(pysim.batch.__file__).parent
    offenders = [p.name for p in folder.glob("*.py") if "pysim.acrobot" in p.read_text()]
    assert offenders == []
