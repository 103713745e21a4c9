"""The generic VHC and ICPM blocks bound to the cart-pendulum (what a scenario names)."""

from __future__ import annotations

from pysim.icpm.impulse import ICPMImpulse
from pysim.icpm.vhc import VHCController

from .dynamics import CartPendulum


class CartPendulumVHC(VHCController):
    plant_class = CartPendulum
    model_parameters = CartPendulum.parameters


class CartPendulumICPM(ICPMImpulse):
    plant_class = CartPendulum
    model_parameters = CartPendulum.parameters
