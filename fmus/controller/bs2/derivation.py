"""BS2's derivation: the extended tuning-function design of section 4 (eqs. 46-77), from the model (41)-(45).

``law()`` is what ``python -m fmus.generate`` writes as ``bs2_law.[ch]`` beside this file.
"""
from __future__ import annotations

import functools

from hydroservo.codegen import Law, memoized_free_symbols

from ..backstepping.derivation import STATE, Design, published, valve_design


def derive_bs2() -> Design:
    """Extended tuning-function design of section 4 (eqs. 46-77) from the model (41)-(45).

    Beyond BS1: b f(x3) multiplies the state x4, so its estimate b^ enters
    (tuning functions pi, update law for b^), and the virtual controls
    alpha3, alpha4 depend on f(x3), whose derivative the CAS takes.  The
    adaptation gain of b^ is gamma_b; the paper uses one gamma for b^ and
    lambda^, which is gamma_b = gamma.

    Returns
    -------
    Design
    """
    return valve_design("BS2", smooth=False)


@functools.cache
@memoized_free_symbols()
def law() -> Law:
    """BS2's law to generate, with the branch function that picks the branch of f before f is known.

    Returns
    -------
    Law
    """
    from . import CONTROLLER
    d = derive_bs2()
    # the branch s of f is the sign of the spool opening alpha3 asks for, i.e. of v = alpha3_bar + yr3
    # (lambda_hat > 0); bs2_law_branch computes v before f is known
    return Law("bs2_law", "BS2 control law: adaptive backstepping with valve dynamics (paper section 4)",
               d.x + d.theta_hat + [d.estimates["b_hat"][0], d.estimates["lambda_hat"][0]] + d.refs + [d.f, d.s],
               d.gains + d.adapt + [d.gamma, d.gamma_b, d.m_over_a], d.outputs,
               {"branch": {"v": d.alpha_bar[2] + d.refs[3]}}, source="the derivation in fmus/controller/bs2/derivation.py",
               model=CONTROLLER.spec, state=STATE, publish=published(CONTROLLER.spec))
