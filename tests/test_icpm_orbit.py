"""The desired orbit the ICPM phase portraits draw: the continuous VHC closed loop through z*."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pysim
from pysim.cosim.processors import RunData
from pysim.icpm.analysis import desired_orbit

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_the_cart_orbit_passes_through_z_star_and_closes(fmu_dir):
    system = pysim.load(ROOT / "scenarios" / "icpm_cart_pendulum.toml", {})
    run = RunData(np.zeros(2), {}, {"m_c": 1.0, "m_p": 1.0, "l": 1.0, "g": 9.81, "b_x": 0.0}, [], "completed", system)
    q2, dq2 = desired_orbit(run, "icpm")
    assert abs(q2[0]) < 1e-12 and abs(dq2[0] - 0.45) < 1e-12  # z* = (x, dx, dtheta) = (0, -0.675, 0.45)
    assert abs(q2[-1]) < 1e-6 and abs(dq2[-1] - 0.45) < 1e-5  # one return later: back on z*
    assert np.ptp(q2) > 0.1 and np.min(dq2) < -0.4  # a real swing, both directions


def test_no_vhc_block_means_no_orbit(fmu_dir):
    system = pysim.load(ROOT / "scenarios" / "icpm_cart_pendulum.toml", {})
    run = RunData(np.zeros(2), {}, {}, [], "completed", system)
    assert desired_orbit(run, "no_such_block") is None
