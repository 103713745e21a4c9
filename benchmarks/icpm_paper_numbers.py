"""The paper's printed A, B, K and eigenvalues next to the physics (docs/icpm.md quotes this output).

Physics = the continuous-time Poincare map of the VHC closed loop (pysim.icpm.continuous, scipy DOP853,
rtol 1e-12, central differences eps = 1e-4, B by eq. 30). Co-simulation = the committed gains files of
``python -m pysim.icpm linearize``. Run: ``python benchmarks/icpm_paper_numbers.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import control
import numpy as np
import typer

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

from pysim.cartpendulum.blocks import CartPendulumVHC
from pysim.icpm.continuous import ContinuousMap
from pysim.tiptoebot.blocks import TiptoebotVHC

REPO = Path(__file__).resolve().parent.parent

np.set_printoptions(precision=3, suppress=True, linewidth=130)

CART_A = np.array([[0.115, 0.435, 0.600], [-0.510, -0.640, -2.465], [-0.145, 0.215, 1.325]])
CART_B = np.array([[-0.06], [1.80], [-1.09]])
CART_K = np.array([[0.163, 0.288, 1.198]])
CART_EIG_CLOSED = "0.13, -0.06 +/- 0.48i"
TIP_A_PRINTED = np.array([[-0.380, -0.080, 1.530, 0.800, 0.050], [0.000, -0.460, -0.080, -0.003, 0.730],
                          [1.230, 1.890, 6.120, 2.770, 4.050], [-3.210, -3.770, -13.360, -6.090, -8.100],
                          [0.120, -0.560, 0.670, 0.280, 0.100]])  # printed with a ^T after it
TIP_B_PRINTED = np.array([[1.525, -3.700, -17.700, 34.325, 0.875], [4.875, -8.650, 22.650, -43.850, -0.325]])  # ^T
TIP_EIG_CLOSED = "0.14, -0.47 +/- 0.73i, -0.12 +/- 0.56i"


def eig(M) -> str:
    return ", ".join(f"{complex(e):.3f}" for e in sorted(np.linalg.eigvals(M), key=lambda z: (abs(z), z.imag)))


def lqr(A, B, R=1.0):
    K, _, E = control.dlqr(A, B, np.eye(A.shape[0]), R * np.eye(B.shape[1]))
    return -np.asarray(K), E


def cosim(name: str) -> dict | None:
    p = REPO / "scenarios" / f"{name}.gains.json"
    return json.loads(p.read_text()) if p.is_file() else None


def cart() -> None:
    print("=== cart-pendulum (Sec. 4), z = [x, dx, dtheta], z* = [0, -0.675, 0.45] ===")
    for g in (9.81, 1.0):
        ctrl = CartPendulumVHC(constraint="sine", c=[-1.5], kp=2.0, kd=1.0, model=dict(m_c=1, m_p=1, l=1, g=g, b_x=0))
        A, B = ContinuousMap(ctrl).jacobians(np.array([0.0, -0.675, 0.45]))
        K, E = lqr(A, B)
        print(f"-- physics, g = {g}: A =\n{A}\n   B = {B.ravel()}\n   eig(A) = {eig(A)}\n   dlqr(Q=I, R=1): K = {K.ravel()}, "
              f"eig(A+BK) = {eig(A + B @ K)}\n   max |A - A_printed| = {np.max(np.abs(A - CART_A)):.3f}, "
              f"max |B - B_printed| = {np.max(np.abs(B - CART_B)):.3f}\n"
              f"   printed K on this A, B: eig(A+BK) = {eig(A + B @ CART_K)}")
    c = cosim("icpm_cart_pendulum")
    if c:
        A, B, K = (np.array(c[k]) for k in ("A", "B", "K"))
        print(f"-- co-simulation (h = {c['step']}): A =\n{A}\n   B = {B.ravel()}, K = {K.ravel()}\n   eig(A) = {eig(A)}, "
              f"eig(A+BK) = {eig(A + B @ K)}, |P(z*) - z*| = {np.linalg.norm(c['fixed_point_residual']):.2g}")
    print(f"-- printed: eig(A) = {eig(CART_A)}")
    print(f"   printed K with printed A, B: eig(A+BK) = {eig(CART_A + CART_B @ CART_K)} (printed: {CART_EIG_CLOSED})")
    K, _ = lqr(CART_A, CART_B)
    print(f"   dlqr(printed A, B; Q = I, R = 1) = {K.ravel()} (printed K = {CART_K.ravel()}), eig = {eig(CART_A + CART_B @ K)}")
    for R in (0.3, 0.2, 0.15, 0.1):
        K, _ = lqr(CART_A, CART_B, R)
        print(f"   dlqr(printed A, B; Q = I, R = {R}) = {K.ravel()}")


def tiptoebot() -> None:
    print("\n=== tiptoebot (Sec. 5), z = [theta2, theta3, dtheta1, dtheta2, dtheta3], z* = [0, 0, 3, -6, 0.3] ===")
    ctrl = TiptoebotVHC(constraint="linear", c=[-2.0, 0.1], kp=[1, 1], kd=[0.1, 0.1], model={})
    A, B = ContinuousMap(ctrl).jacobians(np.array([0.0, 0.0, 3.0, -6.0, 0.3]))
    K, _ = lqr(A, B)
    print(f"-- physics: A =\n{A}\n   B =\n{B}\n   eig(A) = {eig(A)}\n"
          f"   dlqr(Q=I, R=I): K =\n{K}\n   eig(A+BK) = {eig(A + B @ K)}")
    for label, Ap in (("as printed (no transpose)", TIP_A_PRINTED), ("transposed (the ^T mark)", TIP_A_PRINTED.T)):
        print(f"   A {label}: max |A - A_physics| = {np.max(np.abs(Ap - A)):.3f}, eig = {eig(Ap)}")
    Bt = TIP_B_PRINTED.T
    print(f"   B printed^T (5x2, the only shape that fits B in R^(5x2)):\n{Bt}\n"
          f"   max |B - B_physics| = {np.max(np.abs(Bt - B)):.3f}")
    for label, Ap in (("A as printed", TIP_A_PRINTED), ("A^T", TIP_A_PRINTED.T)):
        K, _ = lqr(Ap, Bt)
        print(f"   dlqr({label}, B^T; Q = I, R = I): eig(A+BK) = {eig(Ap + Bt @ K)} (printed: {TIP_EIG_CLOSED})")
    c = cosim("icpm_tiptoebot")
    if c:
        A, B, K = (np.array(c[k]) for k in ("A", "B", "K"))
        print(f"-- co-simulation (h = {c['step']}): A =\n{A}\n   B =\n{B}\n   K =\n{K}\n   eig(A) = {eig(A)}\n   eig(A+BK) = "
              f"{eig(A + B @ K)}, |P(z*) - z*| = {np.linalg.norm(c['fixed_point_residual']):.2g}")


def main() -> None:
    """Print the cart-pendulum's and the tiptoebot's A, B, K and eigenvalues: the paper's beside the physics'."""
    cart()
    tiptoebot()


if __name__ == "__main__":
    typer.run(main)
