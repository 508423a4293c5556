"""Reproducible tuning of the PI gains on the design model.

The paper gives no PI gains.  For a fair comparison the PI controller is
tuned on the same information the backstepping controllers get: the design
model (linear friction, load-pressure hydraulics, second-order valve) with
the uncertain parameters of section 5.1.

Method (run ``python -m fmus.controller.pi.tuning``):

1. Linearise the design model at rest in the centre (y = 0, p_L = 0,
   x_v = 0): flow gain K_q = C_d w sqrt(p_s / rho), no pressure-flow gain.
2. Discretise it with a zero-order hold at the sample period T_s and close
   the loop with the sampled PI law of :mod:`hydroservo.pi`,
   C(z) = K_p + K_i T_s / (z - 1).
3. Minimise the sum, over the two default references (sine and
   point-to-point, 20 s each), of the integrated absolute tracking error of
   the linear closed loop, normalised by each reference's own amplitude,
   subject to a maximum sensitivity M_s = max |1 / (1 + L)| <= M_S_MAX
   (modulus margin 1/M_S_MAX, which guarantees a gain margin of at least
   M_S_MAX / (M_S_MAX - 1) and a phase margin of at least
   2 asin(1 / (2 M_S_MAX))).

The optimiser is Nelder-Mead in log(K_p), log(K_i) from a fixed start, so
the result is deterministic.  The gains are committed in
:data:`fmus.controller.pi.PI_GAINS`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from hydroservo.core import simulate

from fmus.plant import controller_model_parameters

M_S_MAX = 1.7
SAMPLE_PERIOD = 1e-3
T_END = 20.0


def design_model_state_space(values: dict[str, float]):
    """The linearised design model from valve current [A] to position [m].

    State: y, v, p_L, x_v, v_v.

    Returns
    -------
    tuple of numpy.ndarray
        (A, B, C, D).
    """
    m, k, d, sigma2 = values["M"], values["k"], values["d"], values["sigma_2"]
    area, beta, v_t, c_l = values["A"], values["beta"], values["V_t"], values["c_L"]
    k_q = values["C_d"] * values["w"] * math.sqrt((values["p_s"] - values["p_T"]) / values["rho"])
    w, damping, k_v = values["omega_v"], values["D"], values["K_v"]
    c_h = 4.0 * beta / v_t
    a = np.array([
        [0.0, 1.0, 0.0, 0.0, 0.0],
        [-k / m, -(d + sigma2) / m, area / m, 0.0, 0.0],
        [0.0, -c_h * area, -c_h * c_l, c_h * k_q, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 0.0, -w * w, -2.0 * damping * w],
    ])
    b = np.array([[0.0], [0.0], [0.0], [0.0], [w * w * k_v]])
    c = np.array([[1.0, 0.0, 0.0, 0.0, 0.0]])
    return a, b, c, np.zeros((1, 1))


@dataclass
class TuningResult:
    """Gains, the sensitivity peak they reach, the cost, and the margins of the linear loop."""

    k_p: float
    k_i: float
    max_sensitivity: float
    cost: float
    gain_margin: float
    phase_margin_deg: float


class LinearLoop:
    """The sampled linear loop of the design model with a PI controller."""

    def __init__(self, values: dict[str, float] | None = None, sample_period: float = SAMPLE_PERIOD):
        values = values or controller_model_parameters()
        a, b, c, d = design_model_state_space(values)
        ad, bd, cd, dd, _ = signal.cont2discrete((a, b, c, d), sample_period, method="zoh")
        num, den = signal.ss2tf(ad, bd, cd, dd)
        # the discretised numerator has a leading coefficient at rounding level
        self._num_g = np.trim_zeros(np.where(np.abs(num[0]) < 1e-14 * np.abs(num[0]).max(), 0.0, num[0]), "f")
        self._den_g = den
        self.sample_period = sample_period
        self.omega = np.logspace(-1, math.log10(math.pi / sample_period), 4000)
        z = np.exp(1j * self.omega * sample_period)
        self.g = np.polyval(self._num_g, z) / np.polyval(self._den_g, z)
        self._integrator = sample_period / (z - 1.0)
        self.references = []
        for shape in (0, 1):  # the default sine and point-to-point references of the Reference model
            self.t, outputs = simulate("Reference", sample_period, int(round(T_END / sample_period)), {"shape": shape})
            r = outputs[:, 0]
            self.references.append((r, max(np.abs(r).max(), 1e-12)))

    def loop_gain(self, k_p: float, k_i: float) -> np.ndarray:
        """L(e^{j omega T_s}) of the PI and the plant on the frequency grid.

        Returns
        -------
        numpy.ndarray
        """
        return (k_p + k_i * self._integrator) * self.g

    def max_sensitivity(self, k_p: float, k_i: float) -> float:
        """max |1 / (1 + L)| on the frequency grid.

        Returns
        -------
        float
        """
        return float(np.max(np.abs(1.0 / (1.0 + self.loop_gain(k_p, k_i)))))

    def error_response(self, k_p: float, k_i: float, r: np.ndarray) -> np.ndarray:
        """Tracking error e = S r of the closed loop (e_k is the error sampled at t_k).

        Returns
        -------
        numpy.ndarray
        """
        # C(z) = (K_p (z - 1) + K_i T_s) / (z - 1);  S = den_c den_g / (den_c den_g + num_c num_g)
        num_c = np.array([k_p, k_i * self.sample_period - k_p])
        den_c = np.array([1.0, -1.0])
        num = np.polymul(den_c, self._den_g)
        den = np.polyadd(num, np.polymul(num_c, self._num_g))
        return signal.lfilter(num, den, r)

    def cost(self, k_p: float, k_i: float) -> float:
        """Sum over the references of the mean absolute error relative to the amplitude.

        Returns
        -------
        float
        """
        total = 0.0
        for r, scale in self.references:
            e = self.error_response(k_p, k_i, r)
            if not np.all(np.isfinite(e)):
                return math.inf
            total += float(np.mean(np.abs(e))) / scale
        return total

    def margins(self, k_p: float, k_i: float) -> tuple[float, float]:
        """Gain margin and phase margin from the frequency grid.

        Returns
        -------
        tuple of float
            (gain margin, phase margin in degrees).
        """
        loop = self.loop_gain(k_p, k_i)
        phase = np.unwrap(np.angle(loop))
        mag = np.abs(loop)
        gm = math.inf
        crossings = np.where(np.diff(np.sign(phase + math.pi)) != 0)[0]
        if len(crossings):
            gm = 1.0 / mag[crossings[0]]
        pm = math.inf
        gain_crossings = np.where(np.diff(np.sign(mag - 1.0)) != 0)[0]
        if len(gain_crossings):
            pm = math.degrees(math.pi + phase[gain_crossings[0]])
        return gm, pm


def tune(values: dict[str, float] | None = None, m_s_max: float = M_S_MAX) -> TuningResult:
    """Minimise :meth:`LinearLoop.cost` subject to M_s <= ``m_s_max``.

    Returns
    -------
    TuningResult
    """
    loop = LinearLoop(values)

    def objective(x):
        k_p, k_i = math.exp(x[0]), math.exp(x[1])
        # an exact (L1) penalty: beyond the bound it outweighs any gain in cost
        excess = loop.max_sensitivity(k_p, k_i) - m_s_max
        return loop.cost(k_p, k_i) + (100.0 * excess if excess > 0.0 else 0.0)

    # start from a slow, safe design and let the simplex find the boundary
    best = optimize.minimize(objective, x0=[math.log(0.01), math.log(0.1)], method="Nelder-Mead",
                             options={"xatol": 1e-4, "fatol": 1e-9, "maxiter": 2000})
    k_p, k_i = math.exp(best.x[0]), math.exp(best.x[1])
    gm, pm = loop.margins(k_p, k_i)
    return TuningResult(k_p, k_i, loop.max_sensitivity(k_p, k_i), loop.cost(k_p, k_i), gm, pm)


def main() -> None:
    """Print the tuned gains and their margins."""
    result = tune()
    print(f"K_P = {result.k_p:.6g}  # A/m")
    print(f"K_I = {result.k_i:.6g}  # A/(m.s)")
    print(f"max sensitivity {result.max_sensitivity:.4f} (limit {M_S_MAX}), gain margin {result.gain_margin:.3g}, "
          f"phase margin {result.phase_margin_deg:.1f} deg, cost {result.cost:.6g}")


if __name__ == "__main__":
    main()
