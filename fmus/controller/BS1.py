"""BS1 controller FMU: adaptive backstepping without valve dynamics (hydroservo.backstepping)."""
from backstepping_fmu import BacksteppingFMU
from pythonfmu import DefaultExperiment

from hydroservo import backstepping as model


class BS1(BacksteppingFMU):
    """Adaptive backstepping tracking controller designed without valve dynamics (paper section 3)."""

    description = ("Adaptive backstepping position controller without valve dynamics (section 3 of the paper), "
                   "sampled; output the valve current")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=20.0, step_size=1e-3)

    def initialize(self):
        self.law = model.BS1Controller(self.model_values(), gains=(self.L1, self.L2, self.L3),
                                       adapt=(self.Gamma1, self.Gamma2, self.Gamma3, self.Gamma4), gamma=self.gamma,
                                       sample_period=self.T_s, i_max=self.i_max, f_guard=self.f_guard)
        self.publish()

    def publish(self):
        law = self.law
        self.out = [law.u, *law.z, *law.theta_hat, law.lambda_hat, law.V]
