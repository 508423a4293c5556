"""A PD position controller for the hydraulic servo bench, as a pythonfmu FMU: the example of README.md's
"Compare your controller".

    i_v = clip(K_p (y_r - y_m) + K_d (y_r_d1 - v_m), -i_max, i_max), sampled every T_s

Its ports carry the bench's names (y_r, y_r_d1, y_m, v_m in; i_v out), so the bench wires it with no map.
i_v is declared discrete: a held command, which reaches the Plant in the step it is computed, as the
built-in controllers' does.  Build it with

    pythonfmu build -f examples/pd_controller/pd.py --dest out

and put it on the bench with ``cosim compare --controller bs2of --controller out/PD.fmu``.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class PD(Fmi2Slave):
    """PD position controller i_v = K_p e + K_d de/dt, e = y_r - y_m, sampled every T_s, limited to +-i_max."""

    author = "hydroservo examples"
    description = "PD position controller i_v = K_p e + K_d e', sampled every T_s, limited to +-i_max"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.T_s = 1e-3
        self.K_p = 0.1
        self.K_d = 0.0005
        self.i_max = 0.005
        self.y_r = self.y_r_d1 = self.y_m = self.v_m = 0.0
        self.i_v = 0.0
        self._next = 0.0
        parameter = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        # pythonfmu 0.7 declares no units: the bench takes a port without one in the loop's SI unit
        self.register_variable(Real("T_s", description="sample period [s]", **parameter))
        self.register_variable(Real("K_p", description="proportional gain [A/m]", **parameter))
        self.register_variable(Real("K_d", description="derivative gain [A.s/m]", **parameter))
        self.register_variable(Real("i_max", description="current limit [A]", **parameter))
        for name, text in (("y_r", "reference position [m]"), ("y_r_d1", "reference velocity [m/s]"),
                           ("y_m", "measured position [m]"), ("v_m", "measured velocity [m/s]")):
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=text))
        self.register_variable(Real("i_v", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                    description="valve current, held between samples [A]"))

    def exit_initialization_mode(self):
        self._next = 0.0

    def do_step(self, current_time, step_size):
        # sample at every k T_s within [t, t + h): the command computed from the inputs at the step's start
        if current_time + 1e-12 >= self._next:
            u = self.K_p * (self.y_r - self.y_m) + self.K_d * (self.y_r_d1 - self.v_m)
            self.i_v = max(-self.i_max, min(self.i_max, u))
            while self._next <= current_time + 1e-12:
                self._next += self.T_s
        return True
