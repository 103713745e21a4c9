"""General acrobot model: parameters, matrices and the Hamiltonian vector field.

The reference here is an independent Lagrangian model (M ddq + C dq + G = B tau
+ friction), written from the paper's Sec. V formulas with numpy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pysim.acrobot import dynamics as ad
from pysim.acrobot.dynamics import AcrobotParams
from tests.reference_acrobot import TABLE_I, lagrangian_accel


def test_from_mapping_ignores_unknown_and_matches_table_one():
    P = AcrobotParams.from_mapping({**TABLE_I, "b_u": 0.001, "tau": 3.0, "unknown": 1.0})
    assert P.m_u == 0.2112 and P.b_u == 0.001
    assert AcrobotParams.from_mapping(TABLE_I) == AcrobotParams.table_one()


def test_from_mapping_names_missing_role():
    bad = dict(TABLE_I)
    del bad["l_ca"]
    with pytest.raises(KeyError, match="l_ca"):
        AcrobotParams.from_mapping(bad)


def test_invalid_values_rejected():
    with pytest.raises(ValueError, match="m_a"):
        AcrobotParams(**{**TABLE_I, "m_a": -1.0})


def test_point_mass_mapping_reproduces_eq3_eq4():
    m, l, g = 0.3, 0.2, 9.81
    P = AcrobotParams.from_mapping({"m": m, "l": l, "g": g})
    for qa in (-1.0, 0.0, 0.7):
        m11, m12, m22 = ad.mass_matrix(P, qa)
        assert m11 == pytest.approx(m * l * l * (3 + 2 * math.cos(qa)))
        assert m12 == pytest.approx(m * l * l * (1 + math.cos(qa)))
        assert m22 == pytest.approx(m * l * l)
    # V differs from eq. (4) by the constant 3 m g l (zero at the hanging rest)
    for qu, qa in ((0.3, -0.2), (2.0, 1.0)):
        V4 = -m * g * l * (2 * math.cos(qu) + math.cos(qu + qa))
        assert ad.potential(P, qu, qa) == pytest.approx(V4 + 3 * m * g * l)


def test_derivatives_and_inverse_consistent():
    P = AcrobotParams.table_one()
    eps = 1e-6
    for qu, qa in ((0.3, -0.4), (2.5, 1.2), (-1.0, 0.05)):
        Mp, Mm = ad.mass_matrix(P, qa + eps), ad.mass_matrix(P, qa - eps)
        dM = ad.mass_matrix_derivative(P, qa)
        for i in range(3):
            assert dM[i] == pytest.approx((Mp[i] - Mm[i]) / (2 * eps), abs=1e-9)
        gu, ga = ad.potential_gradient(P, qu, qa)
        assert gu == pytest.approx((ad.potential(P, qu + eps, qa) - ad.potential(P, qu - eps, qa)) / (2 * eps), rel=1e-7)
        assert ga == pytest.approx((ad.potential(P, qu, qa + eps) - ad.potential(P, qu, qa - eps)) / (2 * eps), rel=1e-7)
        m11, m12, m22 = ad.mass_matrix(P, qa)
        i11, i12, i22 = ad.inverse_mass_matrix(P, qa)
        prod = np.array([[m11, m12], [m12, m22]]) @ np.array([[i11, i12], [i12, i22]])
        assert np.allclose(prod, np.eye(2), atol=1e-12)
        pu, pa = ad.momenta(P, qu, qa, 1.3, -0.7)
        assert ad.velocities(P, qu, qa, pu, pa) == pytest.approx((1.3, -0.7), rel=1e-12)
        assert ad.hamiltonian(P, qu, qa, pu, pa) == pytest.approx(ad.energy(P, qu, qa, 1.3, -0.7), rel=1e-12)


@pytest.mark.parametrize("friction", [False, True])
def test_hamiltonian_field_matches_lagrangian(friction):
    """dp/dt from the Hamiltonian field equals d/dt (M dq) of the Lagrangian model."""
    d = {**TABLE_I, **({"b_u": 2e-4, "b_a": 1e-3, "c_u": 3e-4, "c_a": 5e-4, "v_c": 0.05} if friction else {})}
    P = AcrobotParams.from_mapping(d)
    rng = np.random.default_rng(1)
    for _ in range(20):
        qu, qa = rng.uniform(-math.pi, math.pi, 2)
        dqu, dqa = rng.uniform(-6, 6, 2)
        tau = float(rng.uniform(-0.5, 0.5))
        pu, pa = ad.momenta(P, qu, qa, dqu, dqa)
        f = ad.dynamics(P, qu, qa, pu, pa, tau, with_friction=friction)
        ddq = lagrangian_accel(d, np.array([qu, qa, dqu, dqa]), tau)
        m11, m12, m22 = ad.mass_matrix(P, qa)
        dm11, dm12, _ = ad.mass_matrix_derivative(P, qa)
        dpu = dm11 * dqa * dqu + dm12 * dqa * dqa + m11 * ddq[0] + m12 * ddq[1]
        dpa = dm12 * dqa * dqu + m12 * ddq[0] + m22 * ddq[1]
        assert f[:2] == pytest.approx((dqu, dqa), rel=1e-10)
        assert f[2] == pytest.approx(dpu, rel=1e-8, abs=1e-12)
        assert f[3] == pytest.approx(dpa, rel=1e-8, abs=1e-12)


def test_energy_conserved_without_friction_and_decays_with_it():
    for friction, check in ((False, "conserved"), (True, "decays")):
        P = AcrobotParams.from_mapping({**TABLE_I, "b_u": 1e-3, "b_a": 1e-3} if friction else TABLE_I)
        x0 = [1.0, 0.5, *ad.momenta(P, 1.0, 0.5, 0.0, 0.0)]
        sol = solve_ivp(lambda t, x, P=P, friction=friction: ad.dynamics(P, *x, 0.0, with_friction=friction), (0, 5), x0,
                        rtol=1e-11, atol=1e-12)
        H0 = ad.hamiltonian(P, *x0)
        H1 = ad.hamiltonian(P, *sol.y[:, -1])
        if check == "conserved":
            assert abs(H1 - H0) < 1e-8
        else:
            assert H1 < H0 - 1e-3
