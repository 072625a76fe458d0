"""Toy FMU: a massless spring-damper between two bodies (direct feedthrough, computed on get)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ToySpring(Fmi2Slave):
    author = "mr-cosim tests"
    description = "F1 = k (x2 - x1 - l0) + c (v2 - v1) acts on body 1, F2 = -F1 on body 2"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.c = 0.0
        self.l0 = 0.0
        self.x1 = self.v1 = self.x2 = self.v2 = 0.0
        for name in ("k", "c", "l0"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        for name in ("x1", "v1", "x2", "v2"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.register_variable(Real("F1", causality=Fmi2Causality.output, getter=lambda: self._force()))
        self.register_variable(Real("F2", causality=Fmi2Causality.output, getter=lambda: -self._force()))

    def _force(self):
        return self.k * (self.x2 - self.x1 - self.l0) + self.c * (self.v2 - self.v1)

    def do_step(self, current_time, step_size):
        return True
