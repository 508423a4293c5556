"""Sampled PI position controller with anti-windup.

    e_k = y_r(t_k) - y(t_k)
    i_k = sat(K_p e_k + K_i I_k),   I_{k+1} = I_k + T_s e_k

where ``sat`` limits the current to ±i_max, the current that puts the spool
at its 5 mm limit (x_v_max / K_v).  Anti-windup is conditional integration:
while the output is saturated, the integrator only takes errors that drive
it back out of saturation.

The default gains come from :mod:`hydroservo.tuning`.
"""
from __future__ import annotations

import math

from .parameters import ParameterError

#: Gains found by ``python -m hydroservo.tuning`` (see docs/pi_tuning.md);
#: tests/test_tuning.py reruns the tuning and checks these.
K_P = 0.095849
K_I = 0.0453148


class PIController:
    """PI law of the module docstring.

    Parameters
    ----------
    k_p : float
        Proportional gain [A/m], >= 0.
    k_i : float
        Integral gain [A/(m.s)], >= 0.
    sample_period : float
        T_s [s], > 0.
    i_max : float
        Output limit [A], > 0.
    """

    def __init__(self, k_p: float, k_i: float, sample_period: float, i_max: float):
        for name, value in (("K_p", k_p), ("K_i", k_i)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(name, f"{value} must be a finite number >= 0")
        for name, value in (("T_s", sample_period), ("i_max", i_max)):
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(name, f"{value} must be a finite number > 0")
        self.k_p, self.k_i, self.sample_period, self.i_max = k_p, k_i, sample_period, i_max
        self.integral = 0.0

    def state(self) -> dict:
        return {"integral": self.integral}

    def restore(self, state: dict) -> None:
        self.integral = state["integral"]

    def sample(self, y_r: float, y: float) -> float:
        """One sample: the current to hold until the next one [A]."""
        e = y_r - y
        u = self.k_p * e + self.k_i * self.integral
        if u > self.i_max:
            u = self.i_max
            if e < 0.0:
                self.integral += self.sample_period * e
        elif u < -self.i_max:
            u = -self.i_max
            if e > 0.0:
                self.integral += self.sample_period * e
        else:
            self.integral += self.sample_period * e
        return u
