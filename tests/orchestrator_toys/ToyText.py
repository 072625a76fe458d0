"""Toy FMU after the Reference-FMUs' Feedthrough contract: Real/Integer/Boolean feed-through
and a String parameter passed to a String output."""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class ToyText(Fmi2Slave):
    author = "mr-cosim tests"
    description = "y = u, n_out = n_in, b_out = b_in, s_out = label + ' ' + str(n_in)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.label = "count"
        self.u = 0.0
        self.n_in = 0
        self.b_in = False
        self.register_variable(String("label", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        d = Fmi2Variability.discrete
        self.register_variable(Integer("n_in", causality=Fmi2Causality.input, variability=d))
        self.register_variable(Boolean("b_in", causality=Fmi2Causality.input, variability=d))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=lambda: self.u))
        self.register_variable(
            Integer("n_out", causality=Fmi2Causality.output, variability=d, getter=lambda: self.n_in)
        )
        self.register_variable(
            Boolean("b_out", causality=Fmi2Causality.output, variability=d, getter=lambda: self.b_in)
        )
        self.register_variable(
            String("s_out", causality=Fmi2Causality.output, variability=d, getter=lambda: f"{self.label} {self.n_in}")
        )

    def do_step(self, current_time, step_size):
        return True
