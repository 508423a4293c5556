"""The Plant FMU's interface and FMI glue with the physics taken out (for the FMI floor)."""
from Plant import Plant


class NullPlant(Plant):
    def initialize(self):
        self.out = [0.0] * len(self.out)

    def step(self, t, h):
        return None
