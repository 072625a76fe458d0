"""Toy FMU: integrates its input, then fails at fail_time in the way 'mode' says."""

import os
import signal

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class ToyFaulty(Fmi2Slave):
    author = "mr-cosim tests"
    description = (
        "mode 0 = never fails, 1 = NaN output, 2 = doStep discard, 3 = exception (fatal), 4 = SIGINT, "
        "5 = reading the output z fails"
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.mode = 0
        self.fail_time = 1.0
        self.u = 1.0
        self.y = 0.0
        self.t = 0.0
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        # z = y, but from fail_time on reading it fails in mode 5 (the getter raises)
        self.register_variable(Real("z", causality=Fmi2Causality.output, getter=self._get_z))

    def _get_z(self):
        if self.mode == 5 and self.t + 1e-12 >= self.fail_time:
            raise RuntimeError("z cannot be read")
        return self.y

    def do_step(self, current_time, step_size):
        if current_time + 0.5 * step_size >= self.fail_time:
            if self.mode == 1:
                self.y = float("nan")
                return True
            if self.mode == 2:
                self.log("cannot continue: step rejected", status=Fmi2Status.discard)
                return False
            if self.mode == 3:
                raise RuntimeError("model blew up")
            if self.mode == 4:
                os.kill(os.getpid(), signal.SIGINT)
        self.y += self.u * step_size
        self.t = current_time + step_size
        return True
