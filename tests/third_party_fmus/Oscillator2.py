"""The damped oscillator of Oscillator3.py for pythonfmu (FMI 2.0 Co-Simulation, a third-party
producer): explicit Euler inside each fmi2DoStep, a force input, typed outputs."""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class Oscillator2(Fmi2Slave):
    author = "acrobot-cosim tests"
    description = "Damped oscillator (explicit Euler), built by pythonfmu"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m = 1.0
        self.k = 4.0
        self.c = 0.3
        self.x0 = 1.0
        self.force = 0.0
        self.x = 1.0
        self.v = 0.0
        self.steps = 0
        self.moving = False
        for name in ("m", "k", "c", "x0"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("force", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Real("v", causality=Fmi2Causality.output))
        self.register_variable(Integer("steps", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("moving", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def exit_initialization_mode(self):
        self.x = self.x0

    def do_step(self, current_time, step_size):
        a = (self.force - self.c * self.v - self.k * self.x) / self.m
        self.x += step_size * self.v
        self.v += step_size * a
        self.steps += 1
        self.moving = abs(self.v) > 0.1
        return True
