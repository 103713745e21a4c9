"""The generic VHC and ICPM blocks bound to the tiptoebot (what a scenario names)."""

from __future__ import annotations

from pysim.icpm.impulse import ICPMImpulse
from pysim.icpm.vhc import VHCController

from .dynamics import Tiptoebot


class TiptoebotVHC(VHCController):
    plant_class = Tiptoebot
    model_parameters = Tiptoebot.parameters


class TiptoebotICPM(ICPMImpulse):
    plant_class = Tiptoebot
    model_parameters = Tiptoebot.parameters
