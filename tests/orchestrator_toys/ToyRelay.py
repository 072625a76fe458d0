"""Toy FMU: a hysteresis relay (discrete event, Boolean output, Integer switch count)."""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class ToyRelay(Fmi2Slave):
    author = "mr-cosim tests"
    description = "on switches off when x > hi and on when x < lo; switches counts the events"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.lo = 19.0
        self.hi = 21.0
        self.x = 0.0
        self.on = True
        self.switches = 0
        for name in ("lo", "hi"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("x", causality=Fmi2Causality.input))
        self.register_variable(Boolean("on", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(
            Integer("switches", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete)
        )

    def do_step(self, current_time, step_size):
        if self.on and self.x > self.hi:
            self.on = False
            self.switches += 1
            self.log(f"relay off at t={current_time + step_size:.3f}")
        elif not self.on and self.x < self.lo:
            self.on = True
            self.switches += 1
        return True
