"""Toy FMU with time-varying inputs: y = y0 + integral of gain * u (inputs held over each step,
exact for the zero-order hold), u_out = u (direct feedthrough, computed on get), n_out = 2 n."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class ToyIntegrator(Fmi2Slave):
    author = "mr-cosim tests"
    description = "y' = gain * u (held input), u_out = u, n_out = 2 n"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = 1.0
        self.y0 = 0.0
        self.u = 0.25
        self.n = 0
        self.y = 0.0
        self.n_out = 0
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("y0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Integer("n", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("u_out", causality=Fmi2Causality.output, getter=lambda: self.u))
        self.register_variable(Integer("n_out", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def exit_initialization_mode(self):
        self.y = self.y0
        self.n_out = 2 * self.n

    def do_step(self, current_time, step_size):
        self.y += self.gain * self.u * step_size
        self.n_out = 2 * self.n
        return True
