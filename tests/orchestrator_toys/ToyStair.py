"""Toy FMU after the Reference-FMUs' Stair contract: an Integer counter that steps up every
second and ends the simulation itself (doStep returns false -> fmi2Discard + fmi2Terminated)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class ToyStair(Fmi2Slave):
    author = "mr-cosim tests"
    description = "counter = floor(t) (+1 per second); the step that would pass end_time is refused, terminating"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.end_time = 9.0
        self.counter = 1
        self.stair = 1.0
        self.register_variable(Real("end_time", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("counter", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Real("stair", causality=Fmi2Causality.output, getter=lambda: float(self.counter)))

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        if t > self.end_time + 1e-9:
            self.log(f"end of the stair at t = {current_time:g} s", status=Fmi2Status.discard)
            return False
        self.counter = 1 + int(t + 1e-9)
        return True
