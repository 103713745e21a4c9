"""A swapped plant whose initial state is set through its own start parameters (issue 23).

The plant is tests/c_fmus/AcrobotStartParams: the general acrobot of Table I written by hand
in C, with other names (theta_torso, omega_hip, hip_torque, torso_mass, ...), states that take
no start value, start parameters theta_torso_0 ... omega_hip_0, and its own RK4 (0.25 ms
sub-steps; the project's FMUs use 0.5 ms). It runs Fig. 5 through ``roles`` and ``starts``.

How close it must come to the project's Acrobot FMU: both integrate the same equations with
classical RK4, so they differ by (a) their truncation errors and (b) rounding (CasADi's
symbolic solve against Cramer's rule). (a) is derived from the project's FMU alone by step
halving: RK4's error goes as dt^4, so its error at 0.5 ms is about 16/15 of the change
D = X(0.5 ms) - X(0.25 ms), the C plant's at 0.25 ms about 1/15 of it, and the two models may
differ by up to 17/15 |D|. (b) is bounded by comparing the two at the same sub-step
(measured: onsets 2.4e-11 s apart, p_u at the onset 2.5e-13; allowed 1e-10 and 1e-12).
Measured for Fig. 5: D = 3.41e-9 s on the onset (and 2.1e-10 s for 0.25 -> 0.125 ms: the
ratio 16 of a fourth-order method), the C plant 3.43e-9 s from the project's FMU.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pyarrow.parquet as pq
import pytest
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

import pysim
from pysim.batch.command import EXIT_OK, run_batch
from pysim.cosim.errors import SystemFileError
from tests.c_fmus import build_c_fmu
from tests.reference_acrobot import TABLE_I, p_u_of, plant

ROOT = Path(__file__).resolve().parent.parent
FIG5 = ROOT / "scenarios" / "fig5_injection.toml"
PROJECT_FMU = 'fmu = "${FMU_DIR}/Acrobot.fmu"'

ROLES = dict(q_u="theta_torso", q_a="theta_hip", dq_u="omega_torso", dq_a="omega_hip", tau="hip_torque",
             p_u="momentum_torso", m_u="torso_mass", m_a="leg_mass", l_u="torso_length", l_cu="torso_com",
             l_ca="leg_com", J_u="torso_inertia", J_a="leg_inertia", g="gravity")
STARTS = 'starts = { q_u = "theta_torso_0", q_a = "theta_hip_0", dq_u = "omega_torso_0", dq_a = "omega_hip_0" }'
ROUNDING_ONSET_S = 1e-10  # (b) above: the two implementations at the same sub-step (measured 2.4e-11 s)
ROUNDING_PU = 1e-12       # measured 2.5e-13 kg m^2/s


@pytest.fixture(scope="module")
def c_plant(tmp_path_factory) -> Path:
    return build_c_fmu("AcrobotStartParams", tmp_path_factory.mktemp("start_params"))


def c_plant_system(fmu: Path, folder: Path, starts: str = STARTS, name: str = "fig5_c.toml", initial: bool = True) -> Path:
    """Fig. 5 with the C plant: roles, the given starts line (and other lines of the plant's
    table), with or without its [initial] table."""
    roles = "\n".join(f'{k} = "{v}"' for k, v in ROLES.items())
    text = FIG5.read_text().replace(PROJECT_FMU, f'fmu = "{fmu}"\n{starts}\n\n[components.plant.roles]\n{roles}\n')
    assert str(fmu) in text
    if not initial:
        head, rest = text.split("[initial]")
        text = head + rest[rest.index("[components."):]
    path = folder / name
    path.write_text(text)
    return path


def onset(source: Path | str, overrides: dict | None = None) -> tuple[float, float]:
    s = pysim.simulate(pysim.load(source, overrides=overrides)).summary
    return s["rotation_onset_s"], s["pu_at_onset"]


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pysim", *args], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ), timeout=300)


# ------------------------------------------------------------------ the test FMU itself

def test_the_c_plant_is_valid_fmi_and_matches_the_reference_acrobot(c_plant):
    """Its free swing from start parameters against tests/reference_acrobot in scipy (1e-12)."""
    assert validate_fmu(str(c_plant)) == []
    md = fmpy.read_model_description(str(c_plant))
    states = [v for v in md.modelVariables if v.name in ("theta_torso", "theta_hip", "omega_torso", "omega_hip")]
    assert {(v.causality, v.initial, v.start) for v in states} == {("output", "calculated", None)}
    x0 = [0.7, -0.3, 0.2, 0.5]
    starts = dict(zip(("theta_torso_0", "theta_hip_0", "omega_torso_0", "omega_hip_0"), x0, strict=True))
    res = fmpy.simulate_fmu(str(c_plant), stop_time=5.0, output_interval=0.002, step_size=0.002, start_values=starts,
                            output=["theta_torso", "theta_hip", "omega_torso", "omega_hip", "momentum_torso"])
    assert res["time"][0] == 0.0 and list(res[0])[1:5] == x0  # the start parameters are the initial state
    sol = solve_ivp(lambda t, x: plant(x, 0.0, TABLE_I), (0, 5.0), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=res["time"])
    assert np.max(np.abs(res["theta_torso"] - sol.y[0])) < 1e-8
    assert np.max(np.abs(res["theta_hip"] - sol.y[1])) < 1e-8
    assert np.max(np.abs(res["momentum_torso"] - [p_u_of(x) for x in sol.y.T])) < 1e-9


# ------------------------------------------------------------------ Fig. 5 on the C plant

def test_fig5_on_the_c_plant_agrees_with_the_project_fmu_within_their_numerical_difference(c_plant, fmu_dir, tmp_path):
    scenario = c_plant_system(c_plant, tmp_path)
    c = onset(scenario)
    p = onset(FIG5)
    p_same_step = onset(FIG5, {"plant.max_internal_step": 0.25e-3})  # the C plant's sub-step
    assert 22.9 < c[0] < 23.1 and 0.16 < c[1] < 0.17  # it rotates, as Fig. 5 does
    # (b): the same equations at the same sub-step differ by rounding only
    assert abs(c[0] - p_same_step[0]) < ROUNDING_ONSET_S and abs(c[1] - p_same_step[1]) < ROUNDING_PU
    # (a) + (b): within the tolerance derived from the project's FMU alone
    d_onset, d_pu = p[0] - p_same_step[0], p[1] - p_same_step[1]
    assert abs(d_onset) > 10 * ROUNDING_ONSET_S  # the step-halving difference is measurable, not noise
    assert abs(c[0] - p[0]) <= 17 / 15 * abs(d_onset) + ROUNDING_ONSET_S
    assert abs(c[1] - p[1]) <= 17 / 15 * abs(d_pu) + ROUNDING_PU


def test_pysim_check_shows_the_mapping_and_the_values_set_there(c_plant, fmu_dir, tmp_path):
    proc = cli("check", str(c_plant_system(c_plant, tmp_path)))
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if "starts" in x)
    assert "q_u (theta_torso) <- theta_torso_0 = 0.09817477042468103" in line, line
    assert "dq_a (omega_hip) <- omega_hip_0 = " in line and "q_a (theta_hip) <- theta_hip_0 = 0.0" in line


# ------------------------------------------------------------------ the four routes

def first_state(system) -> list[float]:
    """What the plant starts from: its outputs in the first trace row (after initialization)."""
    result = pysim.simulate(pysim.load(system, stop_time=0.002))
    return [float(result.signal(f"plant.{k}")[0]) for k in ("q_u", "q_a", "dq_u", "dq_a")]


def test_every_route_to_a_start_value_reaches_the_start_parameter(c_plant, fmu_dir, tmp_path):
    scenario = c_plant_system(c_plant, tmp_path)
    # [initial] provider, and a batch's initial.* override (the same table)
    system = pysim.load(scenario, overrides={"initial.q_u": 0.3})
    on_manifold = pysim.load(FIG5, overrides={"initial.q_u": 0.3}).fmus["plant"].start
    values = system.fmus["plant"].parameters
    assert [values[t] for t in ("theta_torso_0", "theta_hip_0", "omega_torso_0", "omega_hip_0")] == \
        [on_manifold[k] for k in ("q_u", "q_a", "dq_u", "dq_a")]
    assert first_state(system) == [on_manifold[k] for k in ("q_u", "q_a", "dq_u", "dq_a")]
    # start = {...} (by role and by the FMU's own name), without a provider
    free = c_plant_system(c_plant, tmp_path, STARTS + "\nstart = { q_u = 0.5, omega_hip = -0.25 }", "free.toml", initial=False)
    assert first_state(free) == [0.5, 0.0, 0.0, -0.25]
    # Python overrides (what --set does) by role
    assert first_state(pysim.load(free, overrides={"plant.q_a": 0.125, "plant.dq_u": 1.5})) == [0.5, 0.125, 1.5, -0.25]
    # the CLI's --set, and the resolved system.toml of the run folder re-runs with the mapping
    out = tmp_path / "cli"
    proc = cli("run", str(free), "--out", str(out), "--stop-time", "0.01", "--no-plots", "--set", "plant.q_u=0.75")
    assert proc.returncode == 0, proc.stderr
    assert first_state(out / "system.toml")[0] == 0.75
    assert "theta_torso_0" in (out / "system.toml").read_text()


def test_without_starts_the_error_names_the_fix_and_its_candidates(c_plant, fmu_dir, tmp_path):
    scenario = c_plant_system(c_plant, tmp_path, starts="")
    with pytest.raises(SystemFileError) as err:
        pysim.load(scenario)
    msg = str(err.value)
    assert "no settable state 'q_u'" in msg
    assert 'starts = { q_u = "..." } (candidates: theta_torso_0)' in msg, msg


# ------------------------------------------------------------------ bad mappings

BAD = [
    ('starts = { q_u = "theta_torso0" }', "no variable 'theta_torso0'; candidates for the start of 'q_u': theta_torso_0"),
    ('starts = { q_u = "theta_hip" }', "'theta_hip' is a state itself (the start of 'q_a')"),
    ('starts = { q_u = "torso_mass" }', "unit mismatch: 'theta_torso' is in 'rad' but 'torso_mass' in 'kg'; "
                                        "candidates: theta_torso_0"),
    ('starts = { q_u = "max_substeps" }', "type mismatch: 'theta_torso' is Real but 'max_substeps' is Integer"),
    ('starts = { q_x = "theta_torso_0" }', "'q_x' is not a variable of 'plant'"),
    ('starts = { m_u = "theta_torso_0" }', "'m_u' ('torso_mass') is a parameter: it takes its own value"),
    ('starts = { tau = "theta_torso_0" }', "'tau' ('hip_torque') is an input: it takes its own value"),
    ('starts = { q_u = "theta_torso_0", theta_torso = "theta_torso_0" }', "are the same state 'theta_torso'"),
    ('starts = { q_u = "theta_torso_0", q_a = "theta_torso_0" }', "'theta_torso_0' already sets the start of 'q_u'"),
    ('starts = { q_u = "theta_torso" }', "maps the state to itself; candidates: theta_torso_0"),
    ('starts = { q_u = 1.0 }', "starts must be a table of state = \"variable that sets its start\""),
]


@pytest.mark.parametrize("starts,message", BAD, ids=[b[1][:40] for b in BAD])
def test_a_bad_mapping_is_refused_at_load_naming_the_problem(c_plant, fmu_dir, tmp_path, starts, message):
    with pytest.raises(SystemFileError) as err:
        pysim.load(c_plant_system(c_plant, tmp_path, starts=starts))
    assert message in str(err.value), str(err.value)


def test_a_target_that_cannot_be_set_or_a_non_state_key_is_refused(fmu_dir, tmp_path):
    """On the project's Acrobot, which lists its states under <Derivatives>: the energy E is an output
    computed by the FMU (not settable), and p_u is an output but no state."""
    for starts, message in [('starts = { q_u = "E" }', "'E' cannot be set before initialization (causality output, "
                                                       "variability continuous, initial calculated)"),
                            ('starts = { p_u = "b_u" }', "'p_u' is not a state (not listed under <Derivatives>")]:
        path = tmp_path / "fig5.toml"
        path.write_text(FIG5.read_text().replace(PROJECT_FMU, f"{PROJECT_FMU}\n{starts}"))
        with pytest.raises(SystemFileError) as err:
            pysim.load(path)
        assert message in str(err.value), str(err.value)
        assert "states of 'plant': dq_a, dq_u, q_a, q_u" in str(err.value) or "cannot be set" in message


def test_a_target_set_by_name_and_as_a_start_is_refused(c_plant, fmu_dir, tmp_path):
    """--set plant.theta_torso_0=... while [initial] sets q_u: the run would silently ignore one."""
    with pytest.raises(SystemFileError) as err:
        pysim.load(c_plant_system(c_plant, tmp_path), overrides={"plant.theta_torso_0": 0.2})
    assert ("sets the start of 'q_u' of 'plant', which the override plant.theta_torso_0 (--set plant.theta_torso_0=...) "
            "also sets") in str(err.value)
    assert "Set it one way" in str(err.value)


def test_swapped_targets_are_caught_by_the_state_the_fmu_starts_from(c_plant, fmu_dir, tmp_path):
    """Same type, same unit, both settable: only the FMU can tell that theta_hip_0 is not the start
    of theta_torso. In initialization mode theta_torso reads 0 (theta_torso_0 got q_a = 0), not
    the 0.098 set on theta_hip_0."""
    swapped = STARTS.replace('"theta_torso_0"', '"X"').replace('"theta_hip_0"', '"theta_torso_0"').replace('"X"', '"theta_hip_0"')
    with pytest.raises(SystemFileError) as err:
        pysim.load(c_plant_system(c_plant, tmp_path, starts=swapped))
    msg = str(err.value)
    assert ("starts.q_u = \"theta_hip_0\": in initialization mode 'theta_torso' is 0.0, not the 0.09817477042468103 "
            "of 'theta_hip_0'; 'theta_hip_0' does not set the start of 'theta_torso'") in msg, msg
    assert "candidates: theta_torso_0" in msg


# ------------------------------------------------------------------ a batch study over the C plant

def onset_study(folder: Path, system: Path, overrides: str = "") -> Path:
    path = folder / "study.toml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(f"""
system = "{system}"
seed = 3
metrics = ["rotation_onset_s", "pu_at_onset"]
[simulation]
stop_time = 45.0
[overrides]
{overrides}
[vary."initial.q_u"]
values = [0.05, 0.09817477042468103, 0.2, 0.4, 0.8]
""")
    return path


def test_a_batch_over_initial_q_u_gives_the_project_fmus_onsets(c_plant, fmu_dir, tmp_path):
    scenario = c_plant_system(c_plant, tmp_path)
    tables = {}
    for name, system, extra in [("c", scenario, ""), ("p", FIG5, ""), ("p25", FIG5, '"plant.max_internal_step" = 0.00025')]:
        result = run_batch(onset_study(tmp_path / name, system, extra), tmp_path / name / "out", workers=2,
                           progress=False, report=False)
        assert result.exit_code == EXIT_OK
        tables[name] = pq.read_table(tmp_path / name / "out" / "results.parquet").to_pylist()
    c, p, p25 = tables["c"], tables["p"], tables["p25"]
    assert [r["initial.q_u"] for r in c] == [r["initial.q_u"] for r in p]
    for rc, rp, r25 in zip(c, p, p25, strict=True):
        assert math.isfinite(rc["rotation_onset_s"]) and 5.0 < rc["rotation_onset_s"] < 45.0, rc
        d = abs(rp["rotation_onset_s"] - r25["rotation_onset_s"])
        assert abs(rc["rotation_onset_s"] - r25["rotation_onset_s"]) < ROUNDING_ONSET_S, (rc, r25)
        assert abs(rc["rotation_onset_s"] - rp["rotation_onset_s"]) <= 17 / 15 * d + ROUNDING_ONSET_S, (rc, rp, r25)
        d_pu = abs(rp["pu_at_onset"] - r25["pu_at_onset"])
        assert abs(rc["pu_at_onset"] - rp["pu_at_onset"]) <= 17 / 15 * d_pu + ROUNDING_PU, (rc, rp, r25)
