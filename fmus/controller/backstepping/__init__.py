"""What the backstepping designs (BS1, BS2, BS2OF) share: their variables, derivation steps and run-time C.

:func:`variables` declares a design's FMU variables; :mod:`.derivation` holds the
tuning-function steps that each design's own derivation calls; ``backstepping.c`` and
``hs_backstepping.h`` the run-time parts (the branch and guard of f, the integration of
the estimates, the diagnostic V).  This folder is no controller itself: it defines no
``CONTROLLER``.
"""
from __future__ import annotations

import math
from pathlib import Path

from hydroservo.spec import Variable, real

from ..blocks import command_output, current_limit, design_model, diagnostic, measurement_inputs, reference_inputs, \
    sample_period
from ..registry import Tunable

HERE = Path(__file__).resolve().parent
#: The run-time C every backstepping controller compiles with its own file.
SOURCES = (HERE / "backstepping.c",)

#: Unit and expression of each parameter of the design model, theta_j.
THETA = (("1/s2", "-k/M"), ("1/s", "-(d + sigma_2)/M"), ("1/s2", "-4 beta A^2/(M V_t)"), ("1/s", "-4 beta c_L/V_t"),
         ("1/s2", "-omega_v^2"), ("1/s", "-2 D omega_v"))
#: Model parameters of the backstepping designs (those with valve dynamics add the valve's omega_v and D).
MODEL = ("M", "A", "k", "d", "sigma_2", "beta", "V_t", "c_L", "C_d", "w", "K_v", "rho", "p_s")
VALVE_MODEL = MODEL + ("omega_v", "D")


def variables(gains, adapt, gamma, model_names, measurements, references, z_units, lambda_unit,
              extra_parameters=(), extra_outputs=(), chosen=None, v_description=None) -> tuple[Variable, ...]:
    """A backstepping design's variables: sample period, gains L and Gamma, design model, limits, inputs, outputs.

    Returns
    -------
    tuple of Variable
    """
    return (
        sample_period(),
        *(real(f"L{j}", "parameter", "1/s", f"backstepping gain L{j}", g, 1e-3, 1e5)
          for j, g in enumerate(gains, start=1)),
        *(real(f"Gamma{j}", "parameter", "1", f"adaptation gain of theta_hat{j} (SI values; the design mixes units, "
               "see docs/derivation.md)", g, 0.0, 1e20) for j, g in enumerate(adapt, start=1)),
        real("gamma", "parameter", "1", "adaptation gain of lambda_hat (SI values)", gamma, 0.0, 1e20),
        *design_model(model_names, chosen),
        current_limit(),
        real("f_guard", "parameter", "1", "the argument of f = sqrt(p_s - s p_L) is kept >= f_guard p_s", 0.01,
             1e-6, 0.99),
        *extra_parameters,
        *measurement_inputs(measurements),
        *reference_inputs(references),
        command_output(),
        *(diagnostic(f"z{k}", unit, f"error coordinate z{k}") for k, unit in enumerate(z_units, start=1)),
        *(diagnostic(f"theta_hat{j}", THETA[j - 1][0], f"estimate of theta{j} = {THETA[j - 1][1]}")
          for j in range(1, len(adapt) + 1)),
        *extra_outputs,
        diagnostic("lambda_hat", lambda_unit, "estimate of lambda = 1/b"),
        diagnostic("V", "1", v_description or "Lyapunov function with Table 1's design model as the true parameters "
                   "(SI values; the design mixes units; capped at 1e300)", 0.0, math.inf),
    )


#: The search of ``cosim tune`` for every backstepping gain L (1/s): at 1 ms, L T from 0.03 to 1.2.
GAIN_SEARCH = (30.0, 1200.0)
#: ... and for every adaptation gain: from a thousandth to a hundred times its default, on a log scale (the
#: defaults span 25 decades, docs/derivation.md: only a factor on each makes sense).
ADAPTATION_SEARCH = (1e-3, 1e2)


def tunables(gains, adapt, gamma, gamma_b=None) -> tuple[Tunable, ...]:
    """What ``cosim tune`` searches for a backstepping design: every gain L and every adaptation gain.

    Returns
    -------
    tuple of Tunable
    """
    low, high = ADAPTATION_SEARCH
    adaptation = [(f"Gamma{j}", g) for j, g in enumerate(adapt, 1)] + [("gamma", gamma)]
    if gamma_b is not None:
        adaptation.append(("gamma_b", gamma_b))
    return (*(Tunable(f"L{j}", *GAIN_SEARCH, "log") for j in range(1, len(gains) + 1)),
            *(Tunable(name, low * value, high * value, "log") for name, value in adaptation))


def valve_design_parameters(gamma_b: float, spool_scale: float) -> tuple[Variable, ...]:
    """The parameters of the designs with valve dynamics (BS2, BS2OF) beyond BS1's.

    Returns
    -------
    tuple of Variable
    """
    return (real("gamma_b", "parameter", "1", "adaptation gain of b_hat (SI values; the paper's single gamma is "
                 "gamma_b = gamma)", gamma_b, 0.0, 1e20),
            real("spool_scale", "parameter", "1/m", "the design's spool coordinates are spool_scale times the spool "
                 "position and velocity (1e3 is the paper's mm)", spool_scale, 1.0, 1e9))


def b_hat() -> Variable:
    """The output of the estimate of b.

    Returns
    -------
    Variable
    """
    return diagnostic("b_hat", "m/(s3.Pa^0.5)", "estimate of b (for the design's scaled spool coordinate)")
