"""Toy FMU after the Reference-FMUs' BouncingBall/VanDerPol contract: outputs whose start value
(initial="exact") is set by the importer before initialisation."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Initial


class ToyBall(Fmi2Slave):
    author = "mr-cosim tests"
    description = "ballistic flight with restitution e; h and v are outputs with initial='exact'"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.h = 1.0
        self.v = 0.0
        self.g = 9.81
        self.e = 0.7
        self.register_variable(
            Real("h", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact)
        )
        self.register_variable(
            Real("v", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact)
        )
        self.register_variable(Real("g", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("e", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        v_new = self.v - self.g * step_size
        h_new = self.h + 0.5 * (self.v + v_new) * step_size
        if h_new < 0.0 and self.v < 0.0:  # bounce at the end of the step (same rule for every importer)
            h_new, v_new = 0.0, -self.e * v_new
        self.h, self.v = h_new, v_new
        return True
