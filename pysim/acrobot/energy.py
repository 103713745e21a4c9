"""The nominal (legs-straight) pendulum energy of the acrobot, paper eq. 19 generalised.

One definition for the supervisors, the summary and the phase portraits, so the E_pi boundary
they draw and decide on is the same number.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pysim.acrobot.dynamics import AcrobotParams


@dataclass(frozen=True)
class NominalEnergy:
    """Legs-straight (I = 0) pendulum energy E(q_u, p_u) = a p_u^2 + b (1 - cos q_u).

    a = 1/(2 m11(q_a=0)) and b = g (m_a (l_u + l_ca) + m_u l_cu).  For Table I
    this gives a ~ 36.43 and b ~ 0.5997.  The paper prints 396.5501 for the p_u^2
    coefficient; that value disagrees with the physics and with the paper's own
    statement that E_pi crosses the p_u axis near |p_u| ~ 0.18 (396.55 would put
    the crossing at 0.055).  We use the value computed from Table I.
    """

    a: float
    b: float

    def E(self, q_u: Any, p_u: Any) -> Any:
        """Nominal energy; works on floats and arrays."""
        return self.a * np.square(p_u) + self.b * (1.0 - np.cos(q_u))

    @property
    def E_pi(self) -> float:
        """Energy of the upright equilibrium (pi, 0): the oscillation/rotation boundary."""
        return 2.0 * self.b

    @property
    def pu_at_E_pi(self) -> float:
        """|p_u| where the E_pi level set crosses the p_u axis (q_u = 0)."""
        return math.sqrt(self.E_pi / self.a)

    def level_set_pu(self, q_u: Any, level: float | None = None) -> Any:
        """Upper branch p_u(q_u) >= 0 of a level set (NaN where it does not exist)."""
        lev = self.E_pi if level is None else level
        rad = (lev - self.b * (1.0 - np.cos(q_u))) / self.a
        return np.sqrt(np.where(rad >= 0.0, rad, np.nan))


def nominal_energy(params: AcrobotParams | Mapping[str, float]) -> NominalEnergy:
    """Nominal pendulum of the general acrobot with q_a = 0 (paper Sec. V)."""
    P = params if isinstance(params, AcrobotParams) else AcrobotParams.from_mapping(params)
    m11_0 = P.k0 + 2.0 * P.k1
    return NominalEnergy(a=1.0 / (2.0 * m11_0), b=P.gu + P.ga)
