"""The plain-float algebra of pysim.icpm.plant against numpy: the closed-form inverses and the partition
of eq. (3) (m = 1 and 2 are written out, m = 3 takes the general path), and the sparse Lagrange bias
against the dense formula it replaced."""

from __future__ import annotations

import numpy as np
import pytest

from pysim.icpm.plant import accelerations, lagrange_bias, partition, small_inverse
from pysim.tiptoebot.dynamics import Tiptoebot


def spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_small_inverse_matches_numpy(n):
    a = np.random.default_rng(n).normal(size=(n, n)) + 2 * np.eye(n)
    assert np.max(np.abs(np.array(small_inverse(a.tolist())) - np.linalg.inv(a))) < 1e-12


@pytest.mark.parametrize("n", [2, 3, 4])
def test_partition_matches_the_dense_elimination(n):
    rng = np.random.default_rng(10 + n)
    M, h, m = spd(rng, n), rng.normal(size=n), n - 1
    part = partition(M.tolist(), h.tolist())
    for _ in range(3):  # ddq1 = A + B u and ddq2 = C + D u against M ddq = (u, 0) - h
        u = rng.normal(size=m)
        ddq = np.linalg.solve(M, np.append(u, 0.0) - h)
        assert np.max(np.abs(np.array(part.A) + np.array(part.B) @ u - ddq[:m])) < 1e-12
        assert abs(part.C + np.array(part.D) @ u - ddq[m]) < 1e-12


def test_sparse_lagrange_bias_matches_the_dense_formula():
    rng = np.random.default_rng(3)
    n = 3
    dM = rng.normal(size=(n, n, n))
    dM = dM + dM.transpose(1, 0, 2)  # symmetric in (i, j), as dM/dq_k of a mass matrix is
    dq, dV = rng.normal(size=n), rng.normal(size=n)
    dense = (dM @ dq) @ dq - 0.5 * (dM.transpose(2, 0, 1) @ dq) @ dq + dV
    sparse = lagrange_bias({idx: float(v) for idx, v in np.ndenumerate(dM)}, dq.tolist(), dV.tolist())
    assert np.max(np.abs(np.array(sparse) - dense)) < 1e-12


def test_accelerations_solve_the_tiptoebot_equations():
    p, q, dq, u = Tiptoebot(), [0.3, -0.2, 0.1], [1.0, -0.5, 2.0], [0.4, -0.1]
    ddq = np.array(accelerations(p, q, dq, u))
    residual = np.array(p.mass_matrix(q)) @ ddq + np.array(p.bias(q, dq)) - np.array([*u, 0.0])
    assert np.max(np.abs(residual)) < 1e-12
