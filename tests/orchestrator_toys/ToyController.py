"""Toy FMU: a sampled proportional controller with a step counter and the time of its last step."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class ToyController(Fmi2Slave):
    author = "mr-cosim tests"
    description = "u = -gain * y sampled at each doStep and held; n counts doStep calls"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = 1.0
        self.y = 0.0
        self.u = 0.0
        self.n = 0
        self.t_step = -1.0
        self.h_step = 0.0
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("y", causality=Fmi2Causality.input))
        self.register_variable(Real("u", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Integer("n", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Real("t_step", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Real("h_step", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        self.u = -self.gain * self.y
        self.n += 1
        self.t_step = current_time
        self.h_step = step_size
        return True
