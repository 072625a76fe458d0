"""Toy FMU: a first-order thermal mass heated when a Boolean input is true."""

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ToyHeater(Fmi2Slave):
    author = "mr-cosim tests"
    description = "C dT/dt = P*on - G (T - T_amb), exact over each step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.C = 1000.0
        self.G = 10.0
        self.P = 500.0
        self.T_amb = 10.0
        self.T = 10.0
        self.on = False
        for name in ("C", "G", "P", "T_amb"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Boolean("on", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete))
        self.register_variable(Real("T", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        t_inf = self.T_amb + (self.P if self.on else 0.0) / self.G
        self.T = t_inf + (self.T - t_inf) * math.exp(-self.G / self.C * step_size)
        return True
