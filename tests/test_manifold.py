"""Starting on the constraint manifold: e = 0 and de/dt = 0 at the paper's (q_u, p_u)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pysim.acrobot.dynamics import AcrobotParams, momenta
from pysim.acrobot.manifold import on_manifold
from pysim.acrobot.vnhc import constraint_terms
from pysim.cosim.system import SystemFileError, build_system

TABLE_I = AcrobotParams.table_one().as_dict()


@pytest.mark.parametrize("q_u, p_u, I", [(math.pi / 32, 0.0, 10.0), (0.0, 0.18, -10.0), (math.pi / 2, 0.0, 10.0),
                                         (0.0, 0.23, -10.0), (1.0, -0.1, 10.0)])
def test_state_is_on_the_manifold_with_the_requested_momentum(q_u, p_u, I):
    x = on_manifold(TABLE_I, q_u, p_u, I)
    P = AcrobotParams.from_mapping(TABLE_I)
    pu, _ = momenta(P, x["q_u"], x["q_a"], x["dq_u"], x["dq_a"])
    assert x["q_u"] == q_u and pu == pytest.approx(p_u, abs=1e-15)
    e, de, _, _ = constraint_terms(P, 1.0, I, x["q_u"], x["q_a"], x["dq_u"], x["dq_a"])
    assert abs(e) < 1e-15 and abs(de) < 1e-12


def fig5() -> dict:
    conns = [(f"plant.{v}", f"controller.{v}") for v in ("q_u", "q_a", "dq_u", "dq_a")] + [("controller.tau", "plant.tau")]
    return {
        "simulation": {"step": 0.002, "stop_time": 0.1},
        "initial": {"provider": "pysim.acrobot.manifold:ManifoldStart", "component": "plant",
                    "q_u": 0.0, "p_u": 0.18, "I": -10.0},
        "components": {
            "plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "parameters": {"m_a": 0.25}},
            "controller": {"block": "pysim.acrobot.vnhc:VNHCController", "parameters": {"mode": "torque"},
                           "model_from": "plant", "inputs": {"I": -10.0}},
        },
        "connections": [{"from": a, "to": b} for a, b in conns],
    }


def test_initial_table_sets_the_plant_start_from_its_own_parameters(fmu_dir):
    system = build_system(fig5(), Path("."))
    expected = on_manifold(dict(TABLE_I, m_a=0.25), 0.0, 0.18, -10.0)  # the overridden mass counts
    assert system.fmus["plant"].start == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["initial"].pop("p_u"), r"\[initial\] needs p_u"),
    (lambda d: d["initial"].update(component="controller"), r"component 'controller' is not an FMU or Python component"),
    (lambda d: d["initial"].update(speed=1.0), r"unknown keys in \[initial\]: \['speed'\]"),
    (lambda d: d["initial"].update(q_u="up"), r"\[initial\]\.q_u must be a number"),
    (lambda d: d["initial"].pop("provider"), r"\[initial\] needs provider = "),
    (lambda d: d["initial"].update(provider="pysim.acrobot.manifold:Nope"), r"has no 'Nope'; its classes: .*ManifoldStart"),
])
def test_initial_table_errors_name_the_problem(fmu_dir, edit, message):
    data = fig5()
    edit(data)
    with pytest.raises(SystemFileError, match=message):
        build_system(data, Path("."))
