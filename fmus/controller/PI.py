"""PI controller FMU (hydroservo.pi)."""
from fmu_base import SampledController, nonnegative, positive
from pythonfmu import DefaultExperiment

from hydroservo import parameters as P
from hydroservo import pi as model

_T1 = P.default_plant_parameters()


class PI(SampledController):
    """Sampled PI position controller with anti-windup at the spool limit."""

    description = "PI position controller i_v = K_p e + K_i int(e), e = y_r - y, sampled, with anti-windup"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(sample_period=1e-3, **kwargs)
        self.real("K_p", "parameter", "A/m", "proportional gain", model.K_P, check=nonnegative("K_p", "A/m"))
        self.real("K_i", "parameter", "A/(m.s)", "integral gain", model.K_I, check=nonnegative("K_i", "A/(m.s)"))
        self.real("i_max", "parameter", "A", "current limit (anti-windup): the current of the 5 mm spool limit",
                  _T1["x_v_max"] / _T1["K_v"], check=positive("i_max", "A"))
        self.real("y", "input", "m", "measured piston position", 0.0)
        self.real("y_r", "input", "m", "reference position", 0.0)
        self.output("i_v", "A", "valve current (held between samples)", discrete=True)
        self.output("e", "m", "tracking error y_r - y at the last sample", discrete=True)
        self.output("e_int", "m.s", "integral of the tracking error", discrete=True)
        self.law = None

    def initialize(self):
        self.law = model.PIController(self.K_p, self.K_i, self.T_s, self.i_max)

    def sample(self, t):
        u = self.law.sample(self.y_r, self.y)
        self.out = [u, self.y_r - self.y, self.law.integral]
        return None
