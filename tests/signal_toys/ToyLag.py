"""Toy FMU: first-order lag T x' = u - x, advanced exactly over each step with u held (ZOH)."""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ToyLag(Fmi2Slave):
    author = "mr-cosim tests"
    description = "T x' = u - x, exact zero-order-hold step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.T = 0.1
        self.u = 0.0
        self.x = 0.0
        self.register_variable(Real("T", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        a = math.exp(-step_size / self.T)
        self.x = a * self.x + (1.0 - a) * self.u
        return True
