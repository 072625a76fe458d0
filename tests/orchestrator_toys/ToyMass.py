"""Toy FMU: a mass on a ground spring-damper driven by an input force (exact ZOH over each step)."""

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from scipy.linalg import expm


class ToyMass(Fmi2Slave):
    author = "mr-cosim tests"
    description = "m x'' = F - k0 x - c0 v; outputs are states (no direct feedthrough)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m = 1.0
        self.k0 = 0.0
        self.c0 = 0.0
        self.x0 = 0.0
        self.F = 0.0
        self.x = 0.0
        self.v = 0.0
        self._h = None
        for name in ("m", "k0", "c0", "x0"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("F", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Real("v", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.x = self.x0
        self.v = 0.0

    def _discretise(self, h):
        a = np.array([[0.0, 1.0, 0.0], [-self.k0 / self.m, -self.c0 / self.m, 1.0 / self.m], [0.0, 0.0, 0.0]])
        self._phi = expm(a * h)
        self._h = h

    def do_step(self, current_time, step_size):
        if self._h != step_size:
            self._discretise(step_size)
        s = self._phi @ np.array([self.x, self.v, self.F])
        self.x, self.v = float(s[0]), float(s[1])
        return True
