"""Linearize the Poincare map by running the co-simulation; B by eq. (30); LQR gain by python-control.

Every map evaluation P(z) is one co-simulation run of the scenario with the ICPM block disabled
(it still logs the interpolated crossings): the plant starts on the section at z and the run ends
shortly after its next crossing. Since each run starts on a crossing at t = 0, the tick grid is the
same for every z, so the sampled controller gives a map that is smooth in z and central differences
converge like eps^2 until the crossing interpolation error (O(h^3)) divided by eps takes over;
``eps_spread`` reports how much A and B move across the requested eps.

A: A_i = (P(z* + eps e_i) - P(z* - eps e_i)) / (2 eps)        (central form of eq. 29)
B: B_i = (P(z* + S_i) - P(z* - S_i)) / (2 eps), S = velocity jump M(q*)^-1 [eps e_i; 0]  (eq. 30)
K: dlqr(A, B, Q, R) gives u = -K_lqr e; the paper writes I(k) = K e(k), so K = -K_lqr.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import control
import numpy as np

import pysim

from .impulse import ICPMImpulse


class LinearizeError(RuntimeError):
    """The scenario cannot be linearized; the message says why and what to change."""


@dataclass
class Setup:
    scenario: Path
    block: str
    plant: str
    cls: type[ICPMImpulse]
    params: dict[str, Any]


def find_icpm(scenario: Path) -> Setup:
    import tomllib

    blocks = tomllib.loads(scenario.read_text()).get("components", {})
    names = [n for n, t in blocks.items() if "block" in t]
    # load with every block's ICPM disabled: the gains file may not exist yet (this makes it)
    system = pysim.load(scenario, {f"{n}.enabled": False for n in names if _is_icpm(blocks[n]["block"])})
    found = [(name, spec) for name, spec in system.blocks.items() if issubclass(spec.cls, ICPMImpulse)]
    if len(found) != 1:
        raise LinearizeError(f"{scenario}: needs exactly one ICPM impulse block; found {[n for n, _ in found]} "
                             f"among blocks {list(system.blocks)}")
    name, spec = found[0]
    if spec.model_from is None:
        raise LinearizeError(f"{scenario}: block '{name}' needs model_from = the plant FMU")
    return Setup(scenario, name, spec.model_from, spec.cls, dict(spec.parameters))


def _is_icpm(target: str) -> bool:
    import importlib

    module, _, cls = target.partition(":")
    try:
        obj = getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError):
        return False  # the loader reports it
    return isinstance(obj, type) and issubclass(obj, ICPMImpulse)


class PoincareMap:
    """z -> P(z) by co-simulation runs of the scenario."""

    def __init__(self, setup: Setup, step: float | None = None) -> None:
        self.s = setup
        self.step_override = step
        P = setup.cls.plant_class
        self.P = P
        self.level = float(setup.params.get("level", 0.0))
        self.return_time = float(setup.params.get("return_time", 10.0))
        self.stop_time: float | None = None
        self.runs = 0
        self.model: dict[str, float] = {}

    def _start(self, z: np.ndarray) -> dict[str, float]:
        P, values = self.P, dict(zip(self.P.section_state, map(float, z), strict=True))
        passive = P.positions[-1]
        over = {}
        for name in (*P.positions, *P.velocities):
            if name in values:
                over[f"{self.s.plant}.{name}"] = values[name]
            elif name == passive:
                over[f"{self.s.plant}.{name}"] = self.level
            else:
                raise LinearizeError(f"{name} is neither in the section state {P.section_state} nor the passive joint")
        return over

    def __call__(self, z: np.ndarray) -> np.ndarray:
        over = {**self._start(z), f"{self.s.block}.enabled": False}
        stop = self.stop_time or self.return_time
        system = pysim.load(self.s.scenario, over, step=self.step_override, stop_time=stop)
        result = pysim.simulate(system)
        self.runs += 1
        if result.status != "completed":
            raise LinearizeError(f"run from z = {z.tolist()} {result.status}: {result.error}")
        if not self.model:
            self.model = {k: v for k, v in result.model_parameters.get(self.s.plant, {}).items()
                          if k in self.P.parameters}
        crossings = [e for e in result.events if e.get("block") == self.s.block and e.get("event") == "crossing"]
        if not crossings:
            raise LinearizeError(f"no return to the section within {stop} s from z = {z.tolist()}: raise the ICPM "
                                 f"block's return_time or check z_star")
        if self.stop_time is None:  # later runs stop shortly after the nominal return (1.5 periods)
            h = self.step = system.step
            self.period = float(crossings[0]["t"])
            self.stop_time = round(math.ceil(1.5 * crossings[0]["t"] / h) * h, 12)
        return np.asarray(crossings[0]["z"], dtype=float)


def jacobians(pmap: PoincareMap, z_star: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    n = len(pmap.P.positions)
    m = n - 1
    N = 2 * n - 1
    A = np.zeros((N, N))
    for i in range(N):
        d = np.zeros(N)
        d[i] = eps
        A[:, i] = (pmap(z_star + d) - pmap(z_star - d)) / (2 * eps)
    plant = pmap.P(**pmap.model)
    q = np.array([dict(zip(pmap.P.section_state, z_star, strict=True)).get(p, pmap.level) for p in pmap.P.positions])
    Minv = np.linalg.inv(plant.mass_matrix(q))
    vel_index = {v: pmap.P.section_state.index(v) for v in pmap.P.velocities}
    B = np.zeros((N, m))
    for i in range(m):
        eta = np.zeros(n)
        eta[i] = eps
        jump = Minv @ eta  # velocity jump of an impulse eps on active joint i (eq. 23)
        S = np.zeros(N)
        for j, v in enumerate(pmap.P.velocities):
            S[vel_index[v]] = jump[j]
        B[:, i] = (pmap(z_star + S) - pmap(z_star - S)) / (2 * eps)
    return A, B


def pairs(values) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in values]


def linearize(scenario: str | Path, step: float | None = None, eps: list[float] | None = None) -> dict[str, Any]:
    """A, B, K and the checks for the scenario's ICPM block (``step``/``eps`` override the scenario's)."""
    setup = find_icpm(Path(scenario))
    p = setup.params
    z_star = np.asarray(p["z_star"], dtype=float)
    N = z_star.size
    eps_list = [float(e) for e in (eps or p.get("fd_eps") or [1e-4, 1e-3, 1e-2])]
    pmap = PoincareMap(setup, step)
    fixed_point_residual = pmap(z_star) - z_star
    results = {eps: jacobians(pmap, z_star, eps) for eps in eps_list}
    ref_eps = sorted(eps_list)[len(eps_list) // 2]
    A, B = results[ref_eps]
    m = B.shape[1]
    Q = np.asarray(p.get("lqr_Q") if p.get("lqr_Q") is not None else np.eye(N), dtype=float)
    R = np.asarray(p.get("lqr_R") if p.get("lqr_R") is not None else np.eye(m), dtype=float)
    ctrb = control.ctrb(A, B)
    sv = np.linalg.svd(ctrb, compute_uv=False)
    K_lqr, _, _ = control.dlqr(A, B, Q, R)
    K = -np.asarray(K_lqr)
    return {
        "scenario": str(scenario),
        "z_star": z_star.tolist(),
        "section_state": list(setup.cls.plant_class.section_state),
        "A": A.tolist(),
        "B": B.tolist(),
        "K": K.tolist(),
        "Q": Q.tolist(),
        "R": R.tolist(),
        "eig_A": pairs(np.linalg.eigvals(A)),
        "eig_closed": pairs(np.linalg.eigvals(A + B @ K)),
        "controllable": bool(np.linalg.matrix_rank(ctrb) == N),
        "controllability_singular_values": sv.tolist(),
        "eps": ref_eps,
        "eps_spread": {
            "eps": eps_list,
            "A_max_abs_diff": [float(np.max(np.abs(results[e][0] - A))) for e in eps_list],
            "B_max_abs_diff": [float(np.max(np.abs(results[e][1] - B))) for e in eps_list],
        },
        "fixed_point_residual": fixed_point_residual.tolist(),
        "return_time": pmap.period,
        "step": pmap.step,
        "runs": pmap.runs,
        "plant_parameters": pmap.model,
    }


def report(res: dict[str, Any]) -> str:
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    spread = res["eps_spread"]
    lines = [f"z* = {res['z_star']}  ({', '.join(res['section_state'])}), step {res['step']} s, {res['runs']} runs",
             f"|P(z*) - z*| = {np.linalg.norm(res['fixed_point_residual']):.3g}",
             "A =", str(np.array(res["A"])), "B =", str(np.array(res["B"])), "K (I = K e) =", str(np.array(res["K"])),
             "eig(A) = " + ", ".join(f"{complex(*e):.4f}" for e in res["eig_A"]),
             "eig(A + B K) = " + ", ".join(f"{complex(*e):.4f}" for e in res["eig_closed"]),
             f"controllable: {res['controllable']} (singular values of [B AB ...]: "
             + ", ".join(f"{s:.3g}" for s in res["controllability_singular_values"]) + ")",
             "eps spread: " + ", ".join(f"eps {e:g}: dA {a:.2g}, dB {b:.2g}" for e, a, b in zip(
                 spread["eps"], spread["A_max_abs_diff"], spread["B_max_abs_diff"], strict=True))]
    return "\n".join(lines)


def write(res: dict[str, Any], out: str | Path) -> None:
    Path(out).write_text(json.dumps(res, indent=2) + "\n")
