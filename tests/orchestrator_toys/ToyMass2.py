"""Toy FMU: a mass driven by two input forces (a body between two force elements)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ToyMass2(Fmi2Slave):
    author = "mr-cosim tests"
    description = "m x'' = F1 + F2 with both forces held over the step (exact); outputs are states"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m = 1.0
        self.x0 = 0.0
        self.F1 = self.F2 = 0.0
        self.x = self.v = 0.0
        for name in ("m", "x0"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        for name in ("F1", "F2"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Real("v", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.x = self.x0
        self.v = 0.0

    def do_step(self, current_time, step_size):
        a = (self.F1 + self.F2) / self.m
        self.x += self.v * step_size + 0.5 * a * step_size * step_size
        self.v += a * step_size
        return True
