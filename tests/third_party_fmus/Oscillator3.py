"""A damped oscillator written for pythonfmu3 (an FMI 3.0 Co-Simulation FMU from a third-party
producer): explicit Euler inside each fmi3DoStep, a force input, typed outputs and an array.

x'' = (force - c x' - k x) / m, from x0; steps counts the calls; moving = |v| > 0.1;
pair = [x, 2 x] (a Float64 array of 2; pythonfmu3 reads arrays from numpy arrays).
"""

import numpy as np
from pythonfmu3 import Boolean, Dimension, Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, Int32


class Oscillator3(Fmi3Slave):
    author = "acrobot-cosim tests"
    description = "Damped oscillator (explicit Euler), built by pythonfmu3"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.m = 1.0
        self.k = 4.0
        self.c = 0.3
        self.x0 = 1.0
        self.force = 0.0
        self.x = 1.0
        self.v = 0.0
        self.steps = 0
        self.moving = False
        self.pair = np.array([1.0, 2.0])
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous))
        for name in ("m", "k", "c", "x0"):
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter, variability=Fmi3Variability.tunable))
        self.register_variable(Float64("force", causality=Fmi3Causality.input))
        self.register_variable(Float64("x", causality=Fmi3Causality.output))
        self.register_variable(Float64("v", causality=Fmi3Causality.output))
        self.register_variable(Int32("steps", causality=Fmi3Causality.output))
        self.register_variable(Boolean("moving", causality=Fmi3Causality.output))
        self.register_variable(Float64("pair", causality=Fmi3Causality.output, dimensions=[Dimension(start="2")]))

    def exit_initialization_mode(self):
        self.x = self.x0
        self.pair = np.array([self.x, 2 * self.x])

    def do_step(self, current_time, step_size):
        a = (self.force - self.c * self.v - self.k * self.x) / self.m
        self.x += step_size * self.v
        self.v += step_size * a
        self.steps += 1
        self.moving = abs(self.v) > 0.1
        self.pair = np.array([self.x, 2 * self.x])
        return True
