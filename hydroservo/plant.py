"""The hydraulic-mechanical plant: equations of motion and their integrator.

State vector ``s`` (SI units)::

    s = [y, v, p_A, p_B, x_v, v_v, z]

piston position and velocity, chamber pressures, spool position and velocity,
and the LuGre bristle deflection.  In the load-pressure model ``s[2]`` holds
p_L and ``s[3]`` is unused; with linear friction ``z`` is unused; with the
proportional valve ``x_v`` and ``v_v`` are unused (the opening follows the
current at once).  Unused entries have zero derivative.

Equations (see ``docs/plant.md`` for their derivation from the paper):

* mechanics:   M dv/dt = A p_L - k y - d v - F_fric + F_ext
* friction:    F_fric = sigma_2 v (linear, eq. 1) or LuGre
               dz/dt = v - sigma_0 |v| z / g(v),
               g(v) = F_c + (F_s - F_c) exp(-(v/v_s)^2),
               F_fric = sigma_0 z + sigma_1 dz/dt + sigma_2 v
* load-pressure hydraulics (eq. 3 in SI):
               (V_t / 4 beta) dp_L/dt = Q_L - A v - c_L p_L,
               Q_L = C_d w x_v sqrt((p_s - sign(x_v) p_L) / rho)
* two-chamber hydraulics, V_A,B = V_t/2 +- A y, leakage Q_i = c_L (p_A - p_B):
               (V_A / beta) dp_A/dt = Q_A - A v - Q_i
               (V_B / beta) dp_B/dt = A v + Q_i - Q_B
  with one orifice per metering edge, Q = C_d w |x_v| sqrt(2 dp / rho),
  P->A and B->T for x_v > 0, P->B and A->T for x_v < 0.  With the chambers
  symmetric about p_s/2 this reduces exactly to the Q_L above.
* valve:       x_v = K_v i (proportional) or, eq. (4) with static gain K_v,
               d2x_v/dt2 = omega_v^2 (K_v i - x_v) - 2 D omega_v dx_v/dt,
               both with |x_v| <= x_v_max.  The commanded position K_v i is
               limited; for D >= 1 the spool's impulse response is non-negative,
               so the spool then never leaves the limits either.  The opening
               that enters the orifices is limited as well, for D < 1.

All orifice square roots are signed, so the flow reverses when the pressure
drop does; below ``dp_lam`` the flow turns laminar (a C1 cubic), which keeps
the Jacobian finite at zero pressure drop.

The compiled parts (right-hand side, Jacobian, integrator) are in
:mod:`hydroservo.plant_kernels`.  The integrator is RODAS, the 6-stage, L-stable, stiffly accurate Rosenbrock
method of order 4 with an embedded order-3 error estimate of Hairer & Wanner
(Solving ODEs II, section VI.4), with the analytic Jacobian below and
adaptive step size.  Being linearly implicit it needs one LU decomposition
and six right-hand sides per step and no Newton iterations, which is what
makes it cheap for this small, stiff system.  It is written here, compiled
with numba, because the plant must advance one 1 ms communication step in a
few tens of microseconds: scipy's solvers are accurate but cost several
hundred microseconds of Python overhead per call (they serve as the
reference in the tests).
"""
from __future__ import annotations

import math

import numpy as np

from .parameters import HYDRAULICS_TWO_CHAMBER, MODEL_CHOICES, PLANT_PARAMETERS, ParameterError, validate_plant

N_STATES = 7
Y, V, PA, PB, XV, VV, Z = range(N_STATES)
STATE_NAMES = ("y", "v", "p_A", "p_B", "x_v", "v_v", "z")

#: Index of each physical parameter in the parameter vector.
INDEX = {p.name: i for i, p in enumerate(PLANT_PARAMETERS)}

#: Magnitudes of the states in normal operation; the absolute tolerance of
#: each state is ``rtol`` times its magnitude.
STATE_SCALE = np.array([1e-2, 1e-1, 1e6, 1e6, 1e-3, 1e-1, 1e-5])

#: Default relative tolerance; see tests/test_plant.py for the accuracy it buys.
DEFAULT_RTOL = 1e-6

#: Outputs computed by :func:`outputs`, in order, with SI units.
OUTPUT_NAMES = ("y", "v", "p_L", "x_v", "v_v", "p_A", "p_B", "F_fric", "Q_A", "Q_B")
N_OUTPUTS = len(OUTPUT_NAMES)

# Status codes of the integrator.
OK, STEP_UNDERFLOW, END_OF_STROKE = 0, 1, 2
STATUS_TEXT = {
    OK: "ok",
    STEP_UNDERFLOW: "the integrator's step size fell below 1e-14 s (error control failed)",
    END_OF_STROKE: "the piston reached the end of the stroke (a chamber kept less than 1 percent of its volume "
                   "V_t/2 -+ A y)",
}

#: Rows of the float work array of :func:`advance`: six stages, then scratch.
_K0, _F, _Y1, _ARG = 0, 6, 7, 8
WORK_ROWS = 9


def new_work():
    """Work arrays for :func:`advance`: (vectors, matrices, pivots)."""
    return (np.zeros((WORK_ROWS, N_STATES)), np.zeros((2, N_STATES, N_STATES)),
            np.zeros(N_STATES, dtype=np.int64))


def initial_state(values: dict[str, float], hydraulics: int) -> np.ndarray:
    """State vector at rest from the initial-condition parameters."""
    s = np.zeros(N_STATES)
    s[Y] = values["y0"]
    s[V] = values["v0"]
    if hydraulics == HYDRAULICS_TWO_CHAMBER:
        mean = 0.5 * (values["p_s"] + values["p_T"])
        s[PA] = mean + 0.5 * values["p_L0"]
        s[PB] = mean - 0.5 * values["p_L0"]
    else:
        s[PA] = values["p_L0"]
    return s


def parameter_vector(values: dict[str, float]) -> np.ndarray:
    """The parameter vector the compiled functions take, from named values."""
    return np.array([values[p.name] for p in PLANT_PARAMETERS], dtype=np.float64)



def kernels():
    """The compiled kernels: ahead-of-time compiled if present, else numba's JIT.

    ``build_fmus.py`` compiles :mod:`hydroservo.plant_kernels` ahead of time
    into the Plant FMU (top-level module ``_plant_aot`` in its resources), so
    that the FMU starts without importing numba or compiling; elsewhere the
    kernels are compiled on first use and cached by numba.
    """
    try:
        import _plant_aot  # top level: found on the Plant FMU's resources path
        return _plant_aot
    except ImportError:
        from . import plant_kernels
        return plant_kernels


class Plant:
    """One plant instance: named parameters, state, and a step method.

    This is the plain-Python face of the model; the Plant FMU wraps it.
    Parameters are SI values keyed as in :data:`hydroservo.parameters.PLANT_PARAMETERS`
    and :data:`~hydroservo.parameters.PLANT_INITIAL`; ``friction``,
    ``hydraulics`` and ``valve`` are the integer model choices.  After
    :meth:`step`, :attr:`out` holds the outputs (:data:`OUTPUT_NAMES`).
    """

    def __init__(self, values: dict[str, float], friction: int, hydraulics: int, valve: int,
                 rtol: float = DEFAULT_RTOL):
        validate_plant(values)
        if not (math.isfinite(rtol) and 0.0 < rtol < 1e-2):
            raise ParameterError("rtol", f"relative tolerance {rtol} must lie in (0, 0.01)")
        for name, code in (("friction", friction), ("hydraulics", hydraulics), ("valve", valve)):
            if code not in MODEL_CHOICES[name].values():
                raise ParameterError(name, f"{code} is not one of {sorted(MODEL_CHOICES[name].values())}")
        self.modes = (int(friction), int(hydraulics), int(valve))
        self.p = parameter_vector(values)
        self.rtol = float(rtol)
        self.atol = STATE_SCALE * self.rtol
        self.s = initial_state(values, self.modes[1])
        self.h = 1e-4
        self.work = new_work()
        self.steps = 0
        self.rejected = 0
        self.out = np.empty(N_OUTPUTS)
        self._kernels = kernels()
        self._kernels.outputs(self.s, 0.0, self.p, *self.modes, self.out)
        self._args = (self.p, *self.modes, self.rtol, self.atol, *self.work, self.out)

    def step(self, duration: float, i_v: float, f_ext: float = 0.0) -> int:
        """Advance by ``duration`` seconds with the inputs held; return the status code."""
        status, self.h, accepted, rejected = self._kernels.step_with_outputs(self.s, duration, self.h, i_v, f_ext,
                                                                             *self._args)
        self.steps += accepted
        self.rejected += rejected
        return status

    def state(self) -> dict:
        """Everything that evolves (JSON-serialisable), for saving and restoring the plant."""
        return {"s": self.s.tolist(), "h": self.h, "steps": self.steps, "rejected": self.rejected}

    def restore(self, state: dict) -> None:
        self.s[:] = state["s"]
        self.h, self.steps, self.rejected = state["h"], state["steps"], state["rejected"]

    def outputs(self, i_v: float) -> np.ndarray:
        """Output vector (:data:`OUTPUT_NAMES`) of the current state with valve current ``i_v``."""
        self._kernels.outputs(self.s, i_v, self.p, *self.modes, self.out)
        return self.out
