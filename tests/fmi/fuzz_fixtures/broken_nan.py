"""A deliberately broken FMU (test fixture): its second step returns OK with a NaN output.

The fuzzer's negative control (tests/fmi/test_fuzz_fmi.py): a fuzzer that does not catch this
would not catch the ShearFrame defect it was written for either.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class BrokenNan(Fmi2Slave):
    """y = u until the second step, then NaN, every step returning OK."""

    author = "mr-cosim developers"
    description = "Test fixture: returns fmi2OK with a NaN output from its second step on"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.steps = 0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        self.steps += 1
        self.y = self.u if self.steps < 2 else float("nan")
        return True
