"""The VHC controller of eq. (9) on the continuous model: rho'' = -kp rho - kd rho' (eq. 10).

The accelerations come from the FMU itself (its der() variables at a state set in initialization
mode), so the identity checks the controller's Python model against the exported plant as well.
"""

from __future__ import annotations

import numpy as np
import pytest

from pysim.cartpendulum.blocks import CartPendulumVHC
from pysim.cartpendulum.dynamics import CartPendulum
from pysim.icpm.plant import accelerations
from pysim.tiptoebot.blocks import TiptoebotVHC
from pysim.tiptoebot.dynamics import TABLE_1, Tiptoebot


def fmu_accelerations(open_slave, model: str, plant_cls, q, dq, u, params=None) -> np.ndarray:
    s = open_slave(model)
    s.fmu.setupExperiment(startTime=0.0)
    s.set(**(params or {}))
    s.set(**dict(zip(plant_cls.positions, q, strict=True)), **dict(zip(plant_cls.velocities, dq, strict=True)),
          **dict(zip(plant_cls.inputs, u, strict=True)))
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    return np.array(s.get(*[f"der({v})" for v in plant_cls.velocities]))


def rho_dd(ctrl, q, dq, ddq) -> np.ndarray:
    m = ctrl.m
    _, dphi, ddphi = (np.asarray(v) for v in ctrl.constraint.phi(q[m]))
    return ddq[:m] - dphi * ddq[m] - ddphi * dq[m] ** 2


CASES = [
    ("CartPendulum", CartPendulum, CartPendulumVHC, dict(constraint="sine", c=[-1.5], kp=2.0, kd=1.0),
     dict(m_c=1.0, m_p=1.0, l=1.0, g=9.81, b_x=0.0)),
    ("Tiptoebot", Tiptoebot, TiptoebotVHC, dict(constraint="linear", c=[-2.0, 0.1], kp=[1.0, 1.0], kd=[0.1, 0.1]),
     TABLE_1),
]


@pytest.mark.parametrize("model,plant_cls,ctrl_cls,settings,params", CASES, ids=[c[0] for c in CASES])
def test_vhc_identity_on_the_continuous_model(open_slave, model, plant_cls, ctrl_cls, settings, params):
    rng = np.random.default_rng(7)
    ctrl = ctrl_cls(**settings, model=params)
    n = len(plant_cls.positions)
    worst = 0.0
    for _ in range(5):
        q = rng.uniform(-0.5, 0.5, n)
        dq = rng.uniform(-2.0, 2.0, n)
        uc, rho, drho = ctrl.control(q, dq)
        assert np.linalg.norm(rho) > 1e-2, "off the constraint: the identity is non-trivial"
        ddq_fmu = fmu_accelerations(open_slave, model, plant_cls, q, dq, uc, params)
        ddq_py = np.asarray(accelerations(ctrl.plant, q, dq, uc))
        assert np.max(np.abs(ddq_fmu - ddq_py)) < 1e-9, "the controller's model is the FMU's"
        residual = rho_dd(ctrl, q, dq, ddq_fmu) + ctrl.kp @ rho + ctrl.kd @ drho
        worst = max(worst, float(np.max(np.abs(residual))))
    print(model, "max |rho'' + kd rho' + kp rho| =", worst)
    assert worst < 1e-9


def test_vhc_block_rejects_a_constraint_of_the_wrong_size():
    with pytest.raises(ValueError, match="c must have 2 entries"):
        TiptoebotVHC(constraint="linear", c=[-2.0], model=TABLE_1)
    with pytest.raises(ValueError, match="unknown; use one of linear, sine"):
        CartPendulumVHC(constraint="cosine", c=[1.0], model={})
