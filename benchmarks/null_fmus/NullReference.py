"""The Reference FMU's interface and FMI glue with the signal taken out (for the FMI floor)."""
from Reference import Reference


class NullReference(Reference):
    def initialize(self):
        self.out = [0.0] * len(self.out)

    def step(self, t, h):
        return None
