"""The PI FMU's interface and FMI glue with the control law taken out (for the FMI floor)."""
from PI import PI


class NullPI(PI):
    def initialize(self):
        self.out = [0.0] * len(self.out)

    def sample(self, t):
        return None
