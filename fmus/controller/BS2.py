"""BS2 controller FMU: adaptive backstepping with valve dynamics (hydroservo.backstepping)."""
from backstepping_fmu import BacksteppingFMU
from fmu_base import positive
from pythonfmu import DefaultExperiment

from hydroservo import backstepping as model


class BS2(BacksteppingFMU):
    """Adaptive backstepping tracking controller designed with the valve's second-order dynamics (section 4)."""

    description = ("Adaptive backstepping position controller with valve dynamics (section 4 of the paper), "
                   "sampled; output the valve current u / (omega_v^2 K_v)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)
    n_steps = 5
    gains = model.BS2_GAINS
    adapt = model.BS2_ADAPT
    gamma = model.BS2_GAMMA
    model_names = model.BS2_MODEL_NAMES
    measurements = ("y", "v", "p_L", "x_v", "v_v")
    references = 6
    z_units = ("m", "m/s", "m/s2", "1", "1/s")
    lambda_unit = "s3.Pa^0.5/m"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.real("gamma_b", "parameter", "1", "adaptation gain of b_hat (SI values; the paper's single gamma is "
                  "gamma_b = gamma)", model.BS2_GAMMA_B)
        self.real("spool_scale", "parameter", "1/m", "the design's spool coordinates are spool_scale times the spool "
                  "position and velocity (1e3 is the paper's mm)", model.BS2_SPOOL_SCALE,
                  check=positive("spool_scale", "1/m"))

    def extra_outputs(self):
        self.output("b_hat", "m/(s3.Pa^0.5)", "estimate of b (for the design's scaled spool coordinate)",
                    discrete=True)

    def initialize(self):
        self.law = model.BS2Controller(self.model_values(), gains=tuple(getattr(self, f"L{j}") for j in range(1, 6)),
                                       adapt=tuple(getattr(self, f"Gamma{j}") for j in range(1, 7)),
                                       gamma=self.gamma, gamma_b=self.gamma_b, sample_period=self.T_s,
                                       i_max=self.i_max, f_guard=self.f_guard, spool_scale=self.spool_scale)
        self.publish()

    def publish(self):
        law = self.law
        self.out = [law.u, *law.z, *law.theta_hat, law.b_hat, law.lambda_hat, law.V]
