"""Regions of the reduced phase plane (q_u, p_u), for rejection sampling in batch studies.

The VNHC paper's Fig. 6 Monte Carlo starts the acrobot uniformly inside the energy
sublevel set {(q_u, p_u) : E(q_u, p_u) <= E(pi/32, 0)} of the nominal (legs-straight)
pendulum.  E comes from :func:`pysim.acrobot.energy.nominal_energy` with the *plant's*
parameters (read from the FMU by the batch runner), so the region stays right when the
plant is swapped or re-parameterized; with Table I the set is |q_u| <= pi/32 and
|p_u| <= 0.0089.

Contract used by :mod:`pysim.batch` (named in a study as "module:callable"):
``model_parameters`` (role names read from ``model_from``), ``__init__(model=..., **settings)``,
``contains(**args) -> bool`` and, for the report, ``boundary() -> dict[arg, ndarray]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from pysim.acrobot.dynamics import DYNAMIC_ROLES
from pysim.acrobot.energy import nominal_energy


class EnergySublevelSet:
    """{E(q_u, p_u) <= E(q_u0, p_u0)} of the nominal pendulum (|q_u| < pi: the well around hanging)."""

    model_parameters: tuple[str, ...] = DYNAMIC_ROLES

    def __init__(self, model: Mapping[str, float], q_u: float, p_u: float = 0.0) -> None:
        self.nominal = nominal_energy(model)
        self.level = float(self.nominal.E(q_u, p_u))
        if not 0.0 < self.level < self.nominal.E_pi:
            raise ValueError(f"E({q_u}, {p_u}) = {self.level:.6g} must lie in (0, E_pi = {self.nominal.E_pi:.6g}) "
                             "for a bounded set around the hanging position")

    def contains(self, q_u: float, p_u: float) -> bool:
        return bool(abs(q_u) < math.pi and self.nominal.E(q_u, p_u) <= self.level)

    def bounds(self) -> dict[str, tuple[float, float]]:
        """The smallest box around the set: the proposal box of the study's [vary] tables."""
        q_max = math.acos(1.0 - self.level / self.nominal.b)
        p_max = math.sqrt(self.level / self.nominal.a)
        return {"q_u": (-q_max, q_max), "p_u": (-p_max, p_max)}

    def boundary(self, n: int = 400) -> dict[str, np.ndarray]:
        """The closed level curve E = level, for plots."""
        q_max = self.bounds()["q_u"][1]
        q = q_max * np.cos(np.linspace(0.0, math.pi, n))  # dense near the ends
        p = np.nan_to_num(self.nominal.level_set_pu(q, self.level))
        return {"q_u": np.concatenate([q, q[::-1]]), "p_u": np.concatenate([p, -p[::-1]])}
