"""Toy FMU without inputs: x = amplitude cos(omega t), v = dx/dt (exact at every communication point)."""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ToyOscillator(Fmi2Slave):
    author = "mr-cosim tests"
    description = "x = A cos(w t), v = -A w sin(w t)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.amplitude = 1.0
        self.omega = 2.0 * math.pi
        self.x = 1.0
        self.v = 0.0
        self.register_variable(
            Real("amplitude", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        )
        self.register_variable(Real("omega", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Real("v", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self._at(0.0)

    def _at(self, t):
        self.x = self.amplitude * math.cos(self.omega * t)
        self.v = -self.amplitude * self.omega * math.sin(self.omega * t)

    def do_step(self, current_time, step_size):
        self._at(current_time + step_size)
        return True
