"""Reference FMU: y_r(t) and its first five derivatives (hydroservo.reference)."""
from fmu_base import ServoSlave, positive
from pythonfmu import DefaultExperiment

from hydroservo import reference as model
from hydroservo.parameters import ParameterError

SINE, POINT_TO_POINT = 0, 1


class Reference(ServoSlave):
    """Sinusoidal or point-to-point position reference with exact derivatives."""

    description = "Position reference y_r with derivatives y_r_d1 ... y_r_d5 (sine or smooth point-to-point)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.integer("shape", f"reference shape: {SINE} = sine, {POINT_TO_POINT} = point-to-point", SINE)
        sine, p2p = model.DEFAULT_SINE, model.DEFAULT_POINT_TO_POINT
        self.real("amplitude", "parameter", "m", "sine amplitude", sine["amplitude"])
        self.real("frequency", "parameter", "Hz", "sine frequency", sine["frequency"],
                  check=positive("frequency", "Hz"))
        self.real("offset", "parameter", "m", "sine offset (mean position)", sine["offset"])
        self.real("phase", "parameter", "rad", "sine phase at t = 0", sine["phase"])
        self.string("levels", "point-to-point position levels [m], separated by spaces or commas",
                    " ".join(f"{x:g}" for x in p2p["levels"]))
        self.string("times", "point-to-point switching times [s], one fewer than the levels",
                    " ".join(f"{x:g}" for x in p2p["times"]))
        self.real("transition", "parameter", "s", "duration of each point-to-point transition", p2p["transition"],
                  check=positive("transition", "s"))
        for j, (name, unit) in enumerate(zip(model.NAMES, model.UNITS)):
            self.output(name, unit, "reference position" if j == 0 else f"time derivative {j} of the reference")
        self.signal = None
        self._t0 = 0.0

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = start_time

    def initialize(self):
        if self.shape == SINE:
            self.signal = model.Sine(self.amplitude, self.frequency, self.offset, self.phase)
        elif self.shape == POINT_TO_POINT:
            self.signal = model.PointToPoint(model.parse_list("levels", self.levels),
                                             model.parse_list("times", self.times), self.transition)
        else:
            raise ParameterError("shape", f"{self.shape} is not {SINE} (sine) or {POINT_TO_POINT} (point-to-point)")
        self.out = list(self.signal(self._t0))

    def internal_state(self):
        return {"t0": self._t0}

    def restore_internal_state(self, state):
        self._t0 = state["t0"]

    def step(self, t, h):
        self.out = list(self.signal(t + h))
        return None
