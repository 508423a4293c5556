"""BS2OF's derivation: BS2's design with the observer's disturbance estimate and a smooth branch of f.

``law()`` is what ``python -m fmus.generate`` writes as ``bs2of_law.[ch]`` beside this file.
"""
from __future__ import annotations

import functools

from hydroservo.codegen import Law, memoized_free_symbols

from ..backstepping.derivation import STATE, Design, published, valve_design


def derive_bs2of() -> Design:
    """BS2's extended tuning-function design, for the output-feedback controller BS2OF (docs/derivation.md).

    The same five steps as BS2's, on the same model, with two changes:

    * the model's x2' has a known term delta, the observer's estimate of the acceleration the
      model does not explain (friction above all), and x3' a known term delta_p, the valve observer's
      estimate of the pressure rate the model does not explain (leakage, supply, the valve's gain), both
      held constant by the design;
    * the branch of f is smooth: f = sqrt(p - S (M/A) x3) with S = tanh(w / width), w = lambda_hat v3
      (w is f times the spool coordinate alpha3 asks for), so that alpha3, alpha4 and u are smooth
      where the demanded flow changes sign.  f and S stay symbols; every derivative takes them
      through the chain rule.

    The states x2, x4, x5 are the observer's estimates at run time (certainty equivalence).

    Returns
    -------
    Design
    """
    return valve_design("BS2OF", smooth=True)


@functools.cache
@memoized_free_symbols()
def law() -> Law:
    """BS2OF's law: BS2's design with the observer's disturbance estimate delta and a smooth branch S of f.

    Returns
    -------
    Law
    """
    from . import CONTROLLER
    d = derive_bs2of()
    # bs2of_law_branch computes v = alpha3_bar + yr3 first: S = tanh(lambda_hat v / width) and f follow from it
    return Law("bs2of_law", "BS2OF control law: BS2's design on the observer's estimates, with a smooth branch of f",
               d.x + d.theta_hat + [d.estimates["b_hat"][0], d.estimates["lambda_hat"][0]] + d.refs
               + [d.delta, d.delta_p, d.f, d.smooth],
               d.gains + d.adapt + [d.gamma, d.gamma_b, d.m_over_a, d.width], d.outputs,
               {"branch": {"v": d.alpha_bar[2] + d.refs[3]}}, source="the derivation in fmus/controller/bs2of/derivation.py",
               model=CONTROLLER.spec, state=STATE, publish=published(CONTROLLER.spec))
