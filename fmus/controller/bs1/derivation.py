"""BS1's derivation: the tuning-function design of section 3 (eqs. 13-35), derived by sympy from the model (15)-(17).

``law()`` is what ``python -m fmus.generate`` writes as ``bs1_law.[ch]`` beside this file;
``paper_bs1`` transcribes the printed equations, for the comparison of docs/derivation.md.
"""
from __future__ import annotations

import functools

import sympy as sp

from hydroservo.codegen import Law, memoized_free_symbols

from ..backstepping.derivation import STATE, Design, dot, first_three_steps, published

def derive_bs1() -> Design:
    """Tuning-function design of section 3 (eqs. 13-35) from the model (15)-(17).

    Returns
    -------
    Design
    """
    x = list(sp.symbols("x1:4", real=True))
    theta = list(sp.symbols("theta1:5", real=True))
    theta_hat = list(sp.symbols("theta_hat1:5", real=True))
    refs = list(sp.symbols("yr0:4", real=True))
    gains = list(sp.symbols("L1:4", positive=True))
    adapt = list(sp.symbols("Gamma1:5", positive=True))
    gamma, b, f, m_over_a = sp.symbols("gamma b f M_over_A", positive=True)
    s = sp.Symbol("s", real=True)
    lam_hat, u = sp.symbols("lambda_hat u", real=True)
    d = Design("BS1", x, theta, theta_hat, refs, gains, adapt, gamma, b, f, s, m_over_a,
               estimates={"lambda_hat": (lam_hat, 1 / b, b / gamma)})
    x1, x2, x3 = x
    phi2, phi3 = [x1, x2, 0, 0], [0, 0, x2, x3]
    model = {x1: x2, x2: x3 + dot(phi2, theta), x3: b * f * u + dot(phi3, theta)}
    rates = dict(zip(theta_hat, sp.symbols("theta_hat_dot1:5", real=True)))
    z1, z2, z3, alpha1, alpha2, v, omega2, omega3, tau3, _ = first_three_steps(d, model, u, lam_hat, rates)

    # update laws: the theta~ and lambda~ terms of V' vanish
    d.z = [z1, z2, z3]
    d.alpha_bar = [alpha1, alpha2, v - refs[3]]
    d.omega = [[0] * 4, omega2, omega3]
    d.theta_hat_dot = [g * t for g, t in zip(adapt, tau3)]
    # V' has lambda~ (-b v z3 + (b/gamma) lambda~'), lambda~' = -lambda_hat'; sign(b) = +1
    d.estimate_dots = {"lambda_hat": -gamma * v * z3}
    d.u = lam_hat * v / f
    d.xdot = {xi: e.subs(u, d.u) for xi, e in model.items()}
    d.outputs = {"v": v, "z1": z1, "z2": z2, "z3": z3,
                 **{f"theta_hat_dot{j + 1}": e for j, e in enumerate(d.theta_hat_dot)},
                 "lambda_hat_dot": d.estimate_dots["lambda_hat"]}
    return d


def paper_bs1(d: Design) -> dict:
    """Section 3's printed stabilising functions and laws (27)-(35), transcribed, in the symbols of ``d``.

    Used only to compare with the derivation (docs/derivation.md).

    Returns
    -------
    dict
        z, alpha_bar, u, theta_hat_dot, lambda_hat_dot as the paper prints them.
    """
    x1, x2, x3 = d.x
    yr = d.refs
    th = d.theta_hat
    lam_hat = d.estimates["lambda_hat"][0]
    phi2, phi3 = [x1, x2, 0, 0], [0, 0, x2, x3]
    z1 = x1 - yr[0]
    a1 = -d.gains[0] * z1                                                                         # (27), (30)
    z2 = x2 - yr[1] - a1                                                                          # (19)
    w2 = phi2                                                                                     # (22)
    a2 = (-z1 - d.gains[1] * z2 - sum(w * t for w, t in zip(w2, th)) + sp.diff(a1, x1) * x2
          + sp.diff(a1, yr[0]) * yr[1])                                                           # (28), (31)
    z3 = x3 - yr[2] - a2                                                                          # (20)
    w3 = [p3 - sp.diff(a2, x2) * p2 for p2, p3 in zip(phi2, phi3)]                                # (23)
    tau3 = [w * z2 + w_ * z3 for w, w_ in zip(w2, w3)]                                            # (25), (26)
    a3bar = (-z2 - d.gains[2] * z3 - sum(w * t for w, t in zip(w3, th))
             + sum(sp.diff(a2, t) * g * tt for t, g, tt in zip(th, d.adapt, tau3))
             + sum(sp.diff(a2, d.x[k]) * d.x[k + 1] + sp.diff(a2, yr[k]) * yr[k + 1] for k in range(2)))  # (32)
    return {"z": [z1, z2, z3], "alpha_bar": [a1, a2, a3bar], "u": lam_hat / d.f * (a3bar + yr[3]),  # (29), (33)
            "theta_hat_dot": [g * t for g, t in zip(d.adapt, tau3)],                               # (34)
            "lambda_hat_dot": -d.gamma * (yr[3] + a3bar) * z3}                                     # (35), sign(b) = 1


@functools.cache
@memoized_free_symbols()
def law() -> Law:
    """BS1's law to generate, from the derivation.

    Returns
    -------
    Law
    """
    from . import CONTROLLER
    d = derive_bs1()
    return Law("bs1_law", "BS1 control law: adaptive backstepping without valve dynamics (paper section 3)",
               d.x + d.theta_hat + [d.estimates["lambda_hat"][0]] + d.refs, d.gains + d.adapt + [d.gamma],
               d.outputs, {}, source="the derivation in fmus/controller/bs1/derivation.py",
               model=CONTROLLER.spec, state=STATE, publish=published(CONTROLLER.spec))
