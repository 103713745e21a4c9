"""pysim.gym: the Gymnasium environments over pysim systems (docs/gym.md).

Oracles: the stepwise API driven by hand with the same actions (the env must be exactly that,
bit for bit, in both loops), fmpy's FMU2Slave stepped by hand (an engine-free trajectory of
the same FMU), Gymnasium's own Acrobot-v1 (the same seed draws the same start) and
Gymnasium's env checker; the goal is checked against the tip height computed here from the
angles and the FMU's lengths.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pysim
import pysim.gym
from pysim.gym.acrobot import SCENARIO, STATES, TORQUE_RATIO, AcrobotEnv, draw

ROOT = Path(__file__).resolve().parent.parent
LOOPS = [pytest.param(False, id="python"), pytest.param(True, id="native")]
#: the only warnings check_env may give: the speeds' bounds are infinite on purpose (docs/gym.md)
INFINITE_BOUNDS = ("minimum value is -infinity", "maximum value is infinity")
ACTIONS = [(k * 7 + k // 5) % 3 for k in range(80)]  # a fixed sequence using all three actions


def checked(env: gymnasium.Env) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    return [str(w.message) for w in caught]


def test_acrobot_passes_gymnasiums_env_checker(fmu_dir):
    env = gymnasium.make("pysim/Acrobot-v0", render_mode="rgb_array")
    try:
        messages = checked(env.unwrapped)
    finally:
        env.close()
    assert len(messages) == 2 and all(any(s in m for s in INFINITE_BOUNDS) for m in messages), messages


def test_system_env_passes_gymnasiums_env_checker(fmu_dir):
    env = gymnasium.make("pysim/System-v0", system=str(SCENARIO), action="plant.tau", control_period=0.02,
                         observation=["plant.q_u", "plant.q_a"], action_space=gymnasium.spaces.Box(-0.05, 0.05, (1,)))
    try:
        messages = checked(env.unwrapped)
    finally:
        env.close()
    assert len(messages) == 2 and all(any(s in m for s in INFINITE_BOUNDS) for m in messages), messages


@pytest.mark.parametrize("native", LOOPS)
def test_acrobot_episode_is_the_stepwise_run_with_the_same_actions_bit_for_bit(fmu_dir, native):
    env = gymnasium.make("pysim/Acrobot-v0", native=native)
    obs0, info = env.reset(seed=3)
    episode = [(obs0, info["values"])]
    for a in ACTIONS:
        obs, _, terminated, truncated, info = env.step(a)
        episode.append((obs, info["values"]))
        assert not terminated and not truncated
    torques = env.unwrapped.torques
    env.close()

    system = pysim.load(SCENARIO, overrides=episode[0][1])  # at t = 0 the values read are the start values
    with pysim.start(system, native=native) as sim:
        by_hand = [{s: sim.get(s) for s in STATES}]
        for a in ACTIONS:
            sim.set("plant.tau", torques[a])
            sim.step(25)  # 0.05 s of 2 ms ticks
            by_hand.append({s: sim.get(s) for s in STATES})
    assert [values for _, values in episode] == by_hand  # floats compared exactly
    for (obs, _), values in zip(episode, by_hand, strict=True):
        q_u, q_a, dq_u, dq_a = (values[s] for s in STATES)
        expected = np.array([math.cos(q_u), math.sin(q_u), math.cos(q_a), math.sin(q_a), dq_u, dq_a], dtype=np.float32)
        assert obs.dtype == np.float32 and np.array_equal(obs, expected)
    assert len({v["plant.q_u"] for v in by_hand}) > 70  # it moved


SYSTEMS = {  # a bare plant driven by torque; Fig. 5's controlled acrobot driven by its energy gain I
    "torque": (str(SCENARIO), "plant.tau", ["plant.q_u", "plant.dq_a"], [0.03 * math.sin(0.3 * k) for k in range(60)]),
    "fig5": (str(ROOT / "scenarios" / "fig5_injection.toml"), "controller.I", ["plant.q_u", "plant.p_u", "controller.tau"],
             [10.0 - 0.5 * (k % 7) for k in range(60)]),
}


@pytest.mark.parametrize("native", LOOPS)
@pytest.mark.parametrize("name", SYSTEMS)
def test_system_env_with_continuous_actions_is_the_stepwise_run(fmu_dir, name, native):
    path, action, labels, values = SYSTEMS[name]
    env = gymnasium.make("pysim/System-v0", system=path, action=action, observation=labels, control_period=0.02,
                         overrides={"plant.b_u": 1e-4}, native=native)
    first, _ = env.reset(seed=0)
    observed = [first] + [env.step(np.array([v]))[0] for v in values]
    env.close()
    with pysim.start(pysim.load(path, overrides={"plant.b_u": 1e-4}), native=native) as sim:
        by_hand = [[sim.get(x) for x in labels]]
        for v in values:
            sim.set(action, v)
            sim.step(10)
            by_hand.append([sim.get(x) for x in labels])
    assert np.array_equal(np.array(observed), np.array(by_hand)) and observed[0].dtype == np.float64
    assert len({o[0] for o in observed}) > 50  # it moved


def test_the_env_is_fmpys_own_stepping_of_the_fmu(fmu_dir):
    """The engine-free oracle: fmpy's FMU2Slave, the start values set, the torque set, 25 doSteps
    from tick to tick (the master's time is k * h, so a step is k * h - (k - 1) * h, not h)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = str(fmu_dir / "Acrobot.fmu")
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {"q_u": 0.05, "q_a": -0.02, "dq_u": 0.01, "dq_a": 0.0}
    taus = [0.03, -0.03, 0.0] * 10
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="oracle")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0, stopTime=3600.0)
    slave.setReal([vr[k] for k in start], list(start.values()))
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    h, k, oracle = 0.002, 0, []
    for tau in taus:
        slave.setReal([vr["tau"]], [tau])
        for _ in range(25):
            k += 1
            slave.doStep(currentCommunicationPoint=(k - 1) * h, communicationStepSize=k * h - (k - 1) * h)
        oracle.append(slave.getReal([vr[s.split(".")[1]] for s in STATES]))
    slave.terminate()
    slave.freeInstance()

    env = gymnasium.make("pysim/System-v0", system=str(SCENARIO), action="plant.tau", observation=list(STATES),
                         control_period=0.05, initial=lambda rng: {f"plant.{k}": v for k, v in start.items()})
    env.reset(seed=0)
    got = [list(env.step(np.array([tau]))[0]) for tau in taus]
    env.close()
    assert got == oracle


def test_the_same_seed_gives_the_same_episode_and_acrobot_v1s_start(fmu_dir):
    env = gymnasium.make("pysim/Acrobot-v0")

    def episode(seed):
        obs, info = env.reset(seed=seed)
        steps = [env.step(a) for a in ACTIONS[:30]]
        return obs, info["initial"], [(o, r, te, tr, i["values"]) for o, r, te, tr, i in steps]

    a, b, c = episode(7), episode(7), episode(8)
    env.close()
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert all(np.array_equal(x[0], y[0]) and x[1:] == y[1:] for x, y in zip(a[2], b[2], strict=True))
    assert a[1] != c[1]
    reference = gymnasium.make("Acrobot-v1")
    reference.reset(seed=7)
    assert [a[1][s] for s in STATES] == list(reference.unwrapped.state)  # Acrobot-v1's draw, to the bit
    assert all(-0.1 <= v <= 0.1 for v in a[1].values())
    reference.close()


def test_the_goal_is_the_tip_above_the_bar_by_the_torso_and_the_reward_acrobot_v1s(fmu_dir):
    env = gymnasium.make("pysim/Acrobot-v0")
    obs, _ = env.reset(seed=1)
    rewards, heights = [], []
    l_u, l_a = env.unwrapped.l_u, env.unwrapped.l_a
    assert (l_u, l_a) == (0.148, 0.145)  # Table I's torso and leg, read from the FMU
    for _ in range(500):
        obs, reward, terminated, truncated, info = env.step(2 if obs[5] > 0 else 0)  # pump with the hip's speed
        v = info["values"]
        heights.append(-l_u * math.cos(v["plant.q_u"]) - l_a * math.cos(v["plant.q_u"] + v["plant.q_a"]))
        rewards.append(reward)
        if terminated or truncated:
            break
    env.close()
    assert terminated and not truncated and 20 < len(rewards) < 500
    assert heights[-1] > l_u and max(heights[:-1]) <= l_u
    assert rewards[-1] == 0.0 and set(rewards[:-1]) == {-1.0}


def test_an_episode_is_truncated_at_500_steps_as_acrobot_v1(fmu_dir):
    env = gymnasium.make("pysim/Acrobot-v0")
    env.reset(seed=0)
    flags = [env.step(1)[2:4] for _ in range(500)]  # no torque: it hangs, never reaching the goal
    env.close()
    assert flags[-1] == (False, True) and set(flags[:-1]) == {(False, False)}


def test_the_default_torque_is_acrobot_v1s_scaled_to_the_hips_gravity_torque(fmu_dir):
    env = AcrobotEnv()
    env.reset(seed=0)
    expected = 0.1979 * 9.81 * 0.083 / (1.0 * 9.8 * 0.5)  # Table I's m_a g l_ca over Acrobot-v1's m2 g lc2
    assert env.torques == (-expected, 0.0, expected) and TORQUE_RATIO == 1 / 4.9
    env.close()
    literal = AcrobotEnv(torque=1.0, overrides={"plant.m_a": 0.3})
    literal.reset(seed=0)
    assert literal.torques == (-1.0, 0.0, 1.0)
    literal.close()


def test_the_system_ends_at_its_stop_time_as_a_truncation(fmu_dir):
    env = gymnasium.make("pysim/System-v0", system=str(SCENARIO), action="plant.tau", observation=["plant.q_u"],
                         control_period=0.02, stop_time=0.1)
    env.reset()
    flags = [env.step(np.array([0.0]))[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]
    with pytest.raises(RuntimeError, match="truncated at the system's stop time 0.1 s; call env.reset"):
        env.step(np.array([0.0]))
    env.reset()  # a new run
    assert env.step(np.array([0.0]))[3] is False
    env.close()


def test_closing_frees_the_fmus_and_reset_starts_a_new_run(fmu_dir):
    env = AcrobotEnv()
    env.reset(seed=0)
    first = env.sim
    fmus = list(first.master.components.values())
    assert all(c._c is not None for c in fmus)
    env.step(0)
    env.reset(seed=0)
    assert env.sim is not first and all(c._c is None for c in fmus)  # the last episode's FMUs freed
    assert first.result().status == "stopped"
    fmus = list(env.sim.master.components.values())
    env.close()
    assert env.sim is None and all(c._c is None for c in fmus)  # fmi2FreeInstance ran
    env.close()  # twice is fine


def test_rgb_array_draws_the_two_links(fmu_dir):
    env = gymnasium.make("pysim/Acrobot-v0", render_mode="rgb_array")
    env.reset(seed=0)
    hanging = env.render()
    assert hanging.shape == (500, 500, 3) and hanging.dtype == np.uint8
    rows = link_rows(hanging)  # hanging down (|q| <= 0.1): the links below the bar (row 250), to 0.45 of the frame
    assert rows.min() >= 240 and 470 <= rows.max() < 490
    env.close()
    rows = link_rows(draw(math.pi, 0.0, 0.148, 0.145, 0.148))  # straight up: above the bar, past the target line
    assert rows.max() <= 260 and 10 <= rows.min() < 30
    first, second = draw(0.3, 0.0, 0.148, 0.145, 0.148), draw(0.3, 1.0, 0.148, 0.145, 0.148)
    assert not np.array_equal(first, second)  # the leg moved
    quiet = AcrobotEnv()
    quiet.reset(seed=0)
    assert quiet.render() is None  # no render_mode: nothing drawn
    quiet.close()


def link_rows(img: np.ndarray) -> np.ndarray:
    """The image rows holding a link's colour (the torso's or the leg's)."""
    links = ((img == (0, 204, 204)).all(axis=2)) | ((img == (0, 153, 204)).all(axis=2))
    return np.nonzero(links.any(axis=1))[0]


def test_bad_arguments_name_the_problem(fmu_dir):
    make = gymnasium.make
    with pytest.raises(ValueError, match=r"control_period=0.021 is not a whole number of the system's 0.002 s ticks; "
                                         r"the nearest are 0.02 s and 0.022 s"):
        make("pysim/Acrobot-v0", control_period=0.021)
    with pytest.raises(ValueError, match="action 'plant.q_u': 'plant.q_u' cannot be set mid-run: it is an output; "
                                         "settable now: .*plant.tau"):
        make("pysim/System-v0", system=str(SCENARIO), action="plant.q_u", observation=["plant.q_u"])
    with pytest.raises(ValueError, match="observation 'plant.x': component 'plant' has no variable 'x'; it has: m_u"):
        make("pysim/System-v0", system=str(SCENARIO), action="plant.tau", observation=["plant.x"])
    with pytest.raises(ValueError, match=r"observation 'plant.p_u' is not recorded by the system.*\[recording\] signals"):
        make("pysim/System-v0", system=str(SCENARIO), action="plant.tau", observation=["plant.p_u"])
    with pytest.raises(ValueError, match="render_mode='human': this environment renders rgb_array"):
        AcrobotEnv(render_mode="human")
    with pytest.raises(ValueError, match="torque must be a positive number of N.m"):
        AcrobotEnv(torque=-1.0)
    env = AcrobotEnv()
    with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\)"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action 3: one of 0, 1, 2 \(hip torque -0.03.*, 0, 0.03.* N.m\)"):
        env.step(3)
    env.close()


@pytest.mark.bench
def test_bench_gym_prints_every_case(fmu_dir):
    proc = subprocess.run([sys.executable, "benchmarks/bench_gym.py", "--steps", "200", "--repeat", "1"], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if re.match(r"\((g|e|e-py|s|t)\)", line)]
    assert len(rows) == 5, proc.stdout
    for row in rows:
        per_second, best, us_per_step = re.search(r"\s(\d+) \[(\d+)\]\s+(\d+\.\d+)", row).groups()
        assert float(per_second) > 0 and float(best) > 0 and float(us_per_step) > 0, row
    reset = float(re.search(r"reset \(a new run.*?: (\d+\.\d+) ms", proc.stdout).group(1))
    share = float(re.search(r"FMU instantiate and close: (\d+\.\d+) ms", proc.stdout).group(1))
    assert 0 < share < reset, proc.stdout  # the instance's part was timed, and is a part
