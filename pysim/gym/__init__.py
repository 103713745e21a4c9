"""Gymnasium environments over pysim systems (docs/gym.md)::

    import gymnasium, pysim.gym                  # importing pysim.gym registers the two ids
    env = gymnasium.make("pysim/Acrobot-v0")     # Acrobot-v1's task on the Acrobot FMU
    env = gymnasium.make("pysim/System-v0", system="scenarios/gym_acrobot.toml", action="plant.tau",
                         observation=["plant.q_u", "plant.dq_u"], control_period=0.02)

Why registered here and not by ``import pysim``: a simulation run has no use for Gymnasium, and
importing it would cost every CLI run and batch worker.
"""

from gymnasium.envs.registration import register, registry

from pysim.gym.acrobot import AcrobotEnv
from pysim.gym.system import SystemEnv

__all__ = ["SystemEnv", "AcrobotEnv"]

if "pysim/System-v0" not in registry:
    register(id="pysim/System-v0", entry_point="pysim.gym.system:SystemEnv")
    # Acrobot-v1's time limit: its 500 steps, as Gymnasium registers it.
    register(id="pysim/Acrobot-v0", entry_point="pysim.gym.acrobot:AcrobotEnv", max_episode_steps=500)
