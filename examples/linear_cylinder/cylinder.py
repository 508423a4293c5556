"""A linear hydraulic cylinder as a pythonfmu plant FMU: the example of README.md's "Run the controllers on your
plant", and the foreign plant of the tests.

A mass on a spring (M, k, d), driven by a cylinder of area A whose chambers hold a compressible volume V_t of oil
(bulk modulus beta, internal leakage c_L), fed by a valve of linear flow gain K_q (no spool dynamics, no
saturation, no friction):

    y' = v
    M v' = A p_L - k y - d v
    V_t / (4 beta) p_L' = K_q i_v - A v - c_L p_L

Its ports carry the bench's names (i_v in; y, v, p_L and the measured y_m, v_m, p_L_m out), so the bench wires
it with no map.  It gives no spool position: a study on it measures no SAT.  It integrates with the classical
Runge-Kutta scheme, ``substeps`` per communication step (the hydraulic natural frequency of the defaults is some
376 rad/s: 4 substeps of 0.25 ms are well inside RK4's stability).  Build it with

    pythonfmu build -f examples/linear_cylinder/cylinder.py --dest out

and run a controller on it with ``cosim run --controller bs1 --reference step --plant out/LinearCylinder.fmu``.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class LinearCylinder(Fmi2Slave):
    """Mass, spring and a flow-gain valve: a linear third-order model of the servo (states y, v, p_L)."""

    author = "hydroservo examples"
    description = "linear hydraulic cylinder: mass, spring, compressible oil and a flow-gain valve"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # the defaults are Table 1's, the valve's gain at no load C_d w K_v sqrt(p_s / rho)
        self.M, self.k, self.d, self.A = 41.0, 65000.0, 500.0, 0.000946
        self.V_t, self.beta, self.c_L, self.K_q = 0.000782, 1.2665e9, 1e-11, 0.4291
        self.substeps = 4
        self.i_v = 0.0
        self.y = self.v = self.p_L = 0.0
        self.y_m = self.v_m = self.p_L_m = 0.0
        parameter = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        # pythonfmu 0.7 declares no units: the bench takes a port without one in the loop's SI unit
        for name, text in (("M", "moving mass [kg]"), ("k", "spring stiffness [N/m]"), ("d", "viscous damping [N.s/m]"),
                           ("A", "piston area [m2]"), ("V_t", "total volume of the chambers [m3]"),
                           ("beta", "bulk modulus of the oil [Pa]"), ("c_L", "internal leakage [m3/(s.Pa)]"),
                           ("K_q", "flow gain of the valve [m3/(s.A)]")):
            self.register_variable(Real(name, description=text, **parameter))
        self.register_variable(Integer("substeps", description="Runge-Kutta steps per communication step",
                                       **parameter))
        self.register_variable(Real("i_v", causality=Fmi2Causality.input, description="valve current [A]"))
        for name, text in (("y", "piston position [m]"), ("v", "piston velocity [m/s]"),
                           ("p_L", "load pressure [Pa]"), ("y_m", "measured position [m]"),
                           ("v_m", "measured velocity [m/s]"), ("p_L_m", "measured load pressure [Pa]")):
            self.register_variable(Real(name, causality=Fmi2Causality.output, description=text))

    def _rates(self, y, v, p_L):
        return (v, (self.A * p_L - self.k * y - self.d * v) / self.M,
                4.0 * self.beta / self.V_t * (self.K_q * self.i_v - self.A * v - self.c_L * p_L))

    def _measure(self):
        self.y_m, self.v_m, self.p_L_m = self.y, self.v, self.p_L

    def exit_initialization_mode(self):
        if not (self.M > 0 and self.A > 0 and self.V_t > 0 and self.beta > 0 and self.substeps >= 1):
            raise ValueError("LinearCylinder: M, A, V_t, beta must be positive and substeps at least 1")
        self._measure()

    def do_step(self, current_time, step_size):
        h = step_size / self.substeps
        x = (self.y, self.v, self.p_L)
        for _ in range(self.substeps):
            k1 = self._rates(*x)
            k2 = self._rates(*(a + 0.5 * h * b for a, b in zip(x, k1)))
            k3 = self._rates(*(a + 0.5 * h * b for a, b in zip(x, k2)))
            k4 = self._rates(*(a + h * b for a, b in zip(x, k3)))
            x = tuple(a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4))
        self.y, self.v, self.p_L = x
        self._measure()
        return True
