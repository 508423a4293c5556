"""What the BS1 and BS2 FMUs share: parameters of the controller's model, gains, diagnostics."""
from fmu_base import SampledController, positive

from hydroservo import backstepping as model
from hydroservo import parameters as P

_TRUE = P.default_plant_parameters()
_STAR = P.controller_model_parameters()
_PARAMETERS = {p.name: p for p in P.PLANT_PARAMETERS}
THETA = (("1/s2", "-k/M"), ("1/s", "-(d + sigma_2)/M"), ("1/s2", "-4 beta A^2/(M V_t)"), ("1/s", "-4 beta c_L/V_t"),
         ("1/s2", "-omega_v^2"), ("1/s", "-2 D omega_v"))
MEASUREMENTS = {"y": ("m", "measured piston position"), "v": ("m/s", "measured piston velocity"),
                "p_L": ("Pa", "measured load pressure"), "x_v": ("m", "measured spool position"),
                "v_v": ("m/s", "measured spool velocity")}
REFERENCE_UNITS = ("m", "m/s", "m/s2", "m/s3", "m/s4", "m/s5")


class BacksteppingFMU(SampledController):
    """Declares what both backstepping FMUs have; subclasses set the numbers below and build the law."""

    n_steps = 3                # error coordinates z1..zn
    gains = model.BS1_GAINS
    adapt = model.BS1_ADAPT
    gamma = model.BS1_GAMMA
    model_names = model.MODEL_NAMES
    measurements = ("y", "v", "p_L")
    references = 4             # y_r ... y_r^(references-1)
    z_units = ("m", "m/s", "m/s2")
    lambda_unit = "s3.A.Pa^0.5/m"

    def __init__(self, **kwargs):
        super().__init__(sample_period=1e-3, **kwargs)
        for j, gain in enumerate(self.gains, start=1):
            self.real(f"L{j}", "parameter", "1/s", f"backstepping gain L{j}", gain, check=positive(f"L{j}", "1/s"))
        for j, gain in enumerate(self.adapt, start=1):
            self.real(f"Gamma{j}", "parameter", "1", f"adaptation gain of theta_hat{j} (SI values; the design "
                      "mixes units, see docs/derivation.md)", gain)
        self.real("gamma", "parameter", "1", "adaptation gain of lambda_hat (SI values)", self.gamma)
        for name in self.model_names:
            factor = P.UNCERTAINTY_FACTORS.get(name)
            note = f" ({factor:g} x Table 1, section 5.1)" if factor else " (Table 1)"
            p = _PARAMETERS[name]
            self.real(name, "parameter", p.unit, f"controller model: {p.description}{note}", _STAR[name],
                      check=p.validate)
        self.real("i_max", "parameter", "A", "output limit: the current of the 5 mm spool limit",
                  _TRUE["x_v_max"] / _TRUE["K_v"], check=positive("i_max", "A"))
        self.real("f_guard", "parameter", "1", "the argument of f = sqrt(p_s - s p_L) is kept >= f_guard p_s", 0.01)
        for name in self.measurements:
            unit, text = MEASUREMENTS[name]
            self.real(name, "input", unit, text, 0.0)
        for k in range(self.references):
            name = "y_r" if k == 0 else f"y_r_d{k}"
            self.real(name, "input", REFERENCE_UNITS[k],
                      "reference position" if k == 0 else f"derivative {k} of the reference", 0.0)
        self.output("i_v", "A", "valve current (held between samples, limited to +-i_max)", discrete=True)
        for k in range(self.n_steps):
            self.output(f"z{k + 1}", self.z_units[k], f"error coordinate z{k + 1}", discrete=True)
        for j in range(len(self.adapt)):
            unit, text = THETA[j]
            self.output(f"theta_hat{j + 1}", unit, f"estimate of theta{j + 1} = {text}", discrete=True)
        self.extra_outputs()
        self.output("lambda_hat", self.lambda_unit, "estimate of lambda = 1/b", discrete=True)
        self.output("V", "1", "Lyapunov function with Table 1's design model as the true parameters (SI values; "
                    "the design mixes units)", discrete=True)
        self.law = None

    def extra_outputs(self):
        pass

    def model_values(self) -> dict:
        return {name: getattr(self, name) for name in self.model_names}

    def refs(self) -> tuple:
        return tuple(getattr(self, "y_r" if k == 0 else f"y_r_d{k}") for k in range(self.references))

    def sample(self, t):
        try:
            self.law.sample(*(getattr(self, name) for name in self.measurements), self.refs())
        except model.ControlError as err:
            return str(err)
        self.publish()
        return None
