"""Reference trajectories y_r(t) with their first five time derivatives.

Both generators return exact derivatives of one signal, which the
backstepping controllers need up to y_r^(3) (BS1) and y_r^(5) (BS2).

* :class:`Sine`: ``offset + amplitude * sin(2 pi f t + phase)``.
* :class:`PointToPoint`: piecewise-constant levels joined by smooth
  transitions.  Each transition is the degree-11 "smoothstep" polynomial
  whose first five derivatives vanish at both ends, so y_r ... y_r^(5) are
  continuous everywhere (the sixth derivative jumps, which no controller
  uses).
"""
from __future__ import annotations

import math
from math import comb

import numpy as np

from .parameters import ParameterError

N_DERIVATIVES = 5

#: The default scenarios: 20 s of each, the Reference FMU's parameter defaults.
DEFAULT_SINE = {"amplitude": 0.05, "frequency": 0.5, "offset": 0.0, "phase": 0.0}
DEFAULT_POINT_TO_POINT = {
    "levels": [0.0, 0.05, 0.0, -0.05, 0.0, 0.05, 0.0, -0.05, 0.0, 0.05, 0.0],
    "times": [1.0, 3.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0, 17.0, 19.0],
    "transition": 0.5,
}
#: Output names, y_r first.
NAMES = ("y_r",) + tuple(f"y_r_d{k}" for k in range(1, N_DERIVATIVES + 1))
#: SI unit of each output.
UNITS = ("m", "m/s", "m/s2", "m/s3", "m/s4", "m/s5")


class Sine:
    """Sinusoidal reference.

    Parameters
    ----------
    amplitude : float
        Amplitude [m].
    frequency : float
        Frequency [Hz], > 0.
    offset : float
        Mean position [m].
    phase : float
        Phase at t = 0 [rad].
    """

    def __init__(self, amplitude: float, frequency: float, offset: float = 0.0, phase: float = 0.0):
        for name, value in (("amplitude", amplitude), ("frequency", frequency), ("offset", offset),
                            ("phase", phase)):
            if not math.isfinite(value):
                raise ParameterError(name, f"{value} is not a finite number")
        if frequency <= 0.0:
            raise ParameterError("frequency", f"{frequency} Hz must be > 0")
        self.amplitude, self.omega, self.offset, self.phase = amplitude, 2.0 * math.pi * frequency, offset, phase

    def __call__(self, t: float) -> tuple[float, ...]:
        """(y_r, y_r_d1, ..., y_r_d5) at time ``t``."""
        arg = self.omega * t + self.phase
        s, c = math.sin(arg), math.cos(arg)
        a, w = self.amplitude, self.omega
        # d^n/dt^n sin = sin, cos, -sin, -cos, sin, cos ... times w^n
        return (self.offset + a * s, a * w * c, -a * w ** 2 * s, -a * w ** 3 * c, a * w ** 4 * s, a * w ** 5 * c)


def _smoothstep_coefficients(order: int = N_DERIVATIVES) -> np.ndarray:
    """Coefficients (ascending powers) of S with S(0)=0, S(1)=1 and S^(k)(0)=S^(k)(1)=0 for k <= order."""
    n = order
    coeffs = np.zeros(2 * n + 2)
    for k in range(n + 1):
        coeffs[n + 1 + k] = comb(n + k, k) * comb(2 * n + 1, n - k) * (-1) ** k
    return coeffs


_S = np.polynomial.Polynomial(_smoothstep_coefficients())
_S_DERIVATIVES = [_S.deriv(k) for k in range(N_DERIVATIVES + 1)]


class PointToPoint:
    """Moves between position levels with smooth transitions.

    Parameters
    ----------
    levels : sequence of float
        Positions [m]; ``levels[0]`` holds until the first switching time.
    times : sequence of float
        Switching times [s], strictly increasing, one fewer than ``levels``;
        at ``times[i]`` the reference leaves ``levels[i]`` for ``levels[i+1]``.
    transition : float
        Duration of each transition [s], > 0 and no longer than the gap
        between two switching times.
    """

    def __init__(self, levels, times, transition: float):
        levels = [float(x) for x in levels]
        times = [float(x) for x in times]
        if len(levels) < 1:
            raise ParameterError("levels", "needs at least one level")
        if len(times) != len(levels) - 1:
            raise ParameterError("times", f"needs one switching time fewer than levels "
                                          f"({len(levels)} levels, {len(times)} times)")
        for name, values in (("levels", levels), ("times", times)):
            if not all(math.isfinite(x) for x in values):
                raise ParameterError(name, f"{values} contains a value that is not finite")
        if not (math.isfinite(transition) and transition > 0.0):
            raise ParameterError("transition", f"{transition} s must be > 0")
        for earlier, later in zip(times, times[1:]):
            if later - earlier < transition:
                raise ParameterError("times", f"switching times {earlier} s and {later} s are closer than the "
                                              f"transition time {transition} s")
        self.levels, self.times, self.transition = levels, times, transition

    def __call__(self, t: float) -> tuple[float, ...]:
        """(y_r, y_r_d1, ..., y_r_d5) at time ``t``."""
        out = [self.levels[0], 0.0, 0.0, 0.0, 0.0, 0.0]
        for i, start in enumerate(self.times):
            if t < start:
                break
            step = self.levels[i + 1] - self.levels[i]
            tau = (t - start) / self.transition
            if tau >= 1.0:
                out[0] += step
                continue
            scale = step
            for k in range(N_DERIVATIVES + 1):
                out[k] += scale * _S_DERIVATIVES[k](tau)
                scale /= self.transition
        return tuple(out)


def parse_list(name: str, text: str) -> list[float]:
    """Numbers from a comma- or space-separated string, for FMU string parameters."""
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise ParameterError(name, f"{text!r} is not a list of numbers") from None
