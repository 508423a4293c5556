"""Symbolic derivation of the adaptive backstepping controllers: the tuning-function steps they share.

BS1 (``fmus/controller/bs1/derivation.py``), BS2 and BS2OF call these steps on their
design models.

The designs are derived from the design model, not transcribed from the
paper.  At step i the error coordinate z_i is differentiated along the
model's vector field (sympy does every partial derivative); the next state
is written as x_{i+1} = z_{i+1} + (reference term) + alpha_i, the unknown
parameters as estimate + error, the estimate's derivative as the tuning
function; and alpha_i is *solved for* so that the known part of z_i' equals
the target error dynamics.  The update laws are what makes the parameter
errors drop out of the Lyapunov function's derivative.  docs/derivation.md
compares the result with the paper's printed equations; ``python -m
hydroservo.codegen`` turns the laws into the core's C code.

Model (SI; x3 = A p_L / M, the piston's hydraulic acceleration):

    x1' = x2
    x2' = x3 + phi2' theta,          phi2 = [x1, x2, 0, 0]
    x3' = b f(x3) u + phi3' theta,   phi3 = [0, 0, x2, x3]

theta = [-k/M, -(d + sigma_2)/M, -4 beta A^2/(M V_t), -4 beta c_L/V_t],
b = 4 beta A C_d w K_v / (M V_t sqrt(rho)) and f = sqrt(p_s - sign(u) p_L):
BS1's input u is the valve current.

The function f enters the designs as a symbol whose time derivative is
f' = -s (M/A) x3' / (2 f), with s = +-1 the branch (sign of the valve
opening); the generated code takes f and s as inputs, so the branch and the
guard against f -> 0 are the run-time code's business (``csrc/src/backstepping.c``).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import sympy as sp

#: The run-time state every backstepping controller keeps (hs_backstepping.h), whose values its outputs publish.
STATE = ("hs_bs_state", "hs_backstepping.h")


def published(spec) -> dict:
    """The outputs of a backstepping controller that its run-time state holds: output name -> C expression.

    i_v is the command u, z<k> and theta_hat<j> the arrays z and theta_hat, and b_hat, lambda_hat and V
    themselves; the law's generator writes their copy (``hs_<law>_publish``).

    Returns
    -------
    dict
    """
    out = {}
    for v in spec.of("output"):
        indexed = re.fullmatch(r"(z|theta_hat)(\d+)", v.name)
        if v.name == "i_v":
            out[v.name] = "p->u"
        elif indexed:
            out[v.name] = f"p->{indexed.group(1)}[{int(indexed.group(2)) - 1}]"
        elif v.name in ("b_hat", "lambda_hat", "V"):
            out[v.name] = f"p->{v.name}"
    return out


@dataclass
class Design:
    """A derived design: symbols, error coordinates, laws, and the model it was derived for."""

    name: str
    x: list                      # states
    theta: list                  # true parameters (model)
    theta_hat: list              # estimates
    refs: list                   # y_r, y_r', ...
    gains: list                  # L_1 ... L_n
    adapt: list                  # diagonal of Gamma
    gamma: sp.Symbol
    b: sp.Symbol                 # true input coefficient (model)
    f: sp.Symbol                 # sqrt(p - s (M/A) x3)
    s: sp.Symbol                 # branch of f, +-1
    m_over_a: sp.Symbol          # M/A of the model, in f's derivative
    estimates: dict              # other estimates: name -> (symbol, true value expression)
    z: list = field(default_factory=list)
    alpha_bar: list = field(default_factory=list)
    omega: list = field(default_factory=list)
    u: sp.Expr = None            # control law
    theta_hat_dot: list = None   # update laws
    estimate_dots: dict = None   # name -> update law
    xdot: dict = None            # model vector field with the control law inserted
    outputs: dict = None         # what the generated code returns
    gamma_b: sp.Symbol = None    # BS2: adaptation gain of b_hat
    pi: list = None              # BS2: tuning functions of b_hat (pi3, pi4, pi5)
    sigma: dict = None           # BS2: the cross terms sigma_jk of the error system
    smooth: sp.Symbol = None     # BS2OF: the smooth branch S = tanh(w / width) of f, w = lambda_hat v3
    w: sp.Expr = None            # BS2OF: the argument of S
    width: sp.Symbol = None      # BS2OF: the width of S
    delta: sp.Symbol = None      # BS2OF: the estimated disturbance acceleration in x2' (constant in the design)
    delta_p: sp.Symbol = None    # BS2OF: the estimated unexplained rate in x3' (leakage, supply; constant likewise)

    def lyapunov(self):
        """V = z'z/2 + theta~' Gamma^-1 theta~/2 + the estimate terms (see each design).

        Returns
        -------
        sympy.Expr
        """
        v = sum(zi ** 2 for zi in self.z) / 2
        v += sum((t - th) ** 2 / (2 * g) for t, th, g in zip(self.theta, self.theta_hat, self.adapt))
        for name, (symbol, true, weight) in self.estimates.items():
            v += weight * (true - symbol) ** 2 / 2
        return v


def _derivative(expr, d: Design, xdot: dict, estimate_dot: dict):
    """Time derivative of ``expr`` along the model (``xdot``) and the update laws."""
    if d.smooth is not None:
        return _smooth_derivative(expr, d, xdot, estimate_dot)
    out = sum(sp.diff(expr, xi) * xdot[xi] for xi in d.x)
    out += sum(sp.diff(expr, r) * d.refs[k + 1] for k, r in enumerate(d.refs[:-1]))
    for symbol, rate in estimate_dot.items():
        out += sp.diff(expr, symbol) * rate
    if expr.has(d.f):
        out += sp.diff(expr, d.f) * (-d.s * d.m_over_a * xdot[d.x[2]] / (2 * d.f))
    return out


def _total(expr, q, d: Design):
    """d expr / d q with f and S held as symbols (BS2OF): f = sqrt(p - S (M/A) x3), S = tanh(w / width).

    The chain rule through S and f is written out, so that the expressions keep f and S (the
    run-time code computes them) and every partial derivative, with respect to a state, a
    reference or an estimate, includes what f and S contribute.
    """
    out = sp.diff(expr, q)
    if not (expr.has(d.f) or expr.has(d.smooth)):
        return out
    ds = (1 - d.smooth ** 2) / d.width * sp.diff(d.w, q)
    df = -d.m_over_a / (2 * d.f) * ((d.smooth if q == d.x[2] else 0) + d.x[2] * ds)
    return out + sp.diff(expr, d.f) * df + sp.diff(expr, d.smooth) * ds


def _smooth_derivative(expr, d: Design, xdot: dict, estimate_dot: dict):
    """:func:`_derivative` of BS2OF: every state, reference and estimate through :func:`_total`."""
    out = sum(_total(expr, xi, d) * xdot[xi] for xi in d.x)
    out += sum(_total(expr, r, d) * d.refs[k + 1] for k, r in enumerate(d.refs[:-1]))
    for symbol, rate in estimate_dot.items():
        out += _total(expr, symbol, d) * rate
    return out


def _solve_linear(lhs, unknown, rhs):
    """The ``unknown`` that makes ``lhs = rhs`` (lhs affine in it), keeping the expression's structure."""
    coefficient = sp.diff(lhs, unknown)
    assert not coefficient.has(unknown)
    return (rhs - lhs.xreplace({unknown: 0})) / coefficient


def _split_theta(expr, d: Design):
    """(expr with theta -> theta_hat, regressor omega = d expr / d theta)."""
    omega = [sp.diff(expr, t) for t in d.theta]
    known = expr.xreplace(dict(zip(d.theta, d.theta_hat)))
    return known, omega


def dot(row, column):
    return sum(r * c for r, c in zip(row, column))


def first_three_steps(d: Design, model: dict, drive, lam_hat, rate_placeholders: dict):
    """Steps 1 to 3, common to BS1 and BS2.

    ``drive`` is what multiplies b f in x3' (u for BS1, x4 for BS2); it is
    written as z4 + lambda_hat v / f (z4 = 0 for BS1).  Returns
    (z1, z2, z3, alpha1, alpha2, v, omega2, omega3, tau3, z4 symbol).
    """
    x1, x2, x3 = d.x[:3]
    refs, gains, adapt = d.refs, d.gains, d.adapt
    nothing = {}
    # step 1: z1' = x2 - yr1 with x2 = z2 + yr1 + alpha1; target -L1 z1 + z2
    z1 = x1 - refs[0]
    z2s, a1s = sp.symbols("z2 alpha1")
    z1dot = _derivative(z1, d, model, nothing).xreplace({x2: z2s + refs[1] + a1s})
    alpha1 = _solve_linear(z1dot, a1s, -gains[0] * z1 + z2s)
    # step 2: z2 = x2 - yr1 - alpha1, x3 = z3 + yr2 + alpha2; target -z1 - L2 z2 + z3
    z2 = x2 - refs[1] - alpha1
    z3s, a2s = sp.symbols("z3 alpha2")
    z2dot = _derivative(z2, d, model, nothing).xreplace({x3: z3s + refs[2] + a2s})
    known2, omega2 = _split_theta(z2dot, d)
    alpha2 = _solve_linear(known2, a2s, -z1 - gains[1] * z2s + z3s).xreplace({z2s: z2})
    tau2 = [w * z2 for w in omega2]
    # step 3: z3 = x3 - yr2 - alpha2; drive = z4 + lambda_hat v / f makes
    # b f drive = b f z4 + v - b lambda~ v, v = alpha3_bar + yr3; target -z2 - L3 z3 (+ the z4 terms)
    z3 = x3 - refs[2] - alpha2
    vs, lam_tilde, z4s = sp.symbols("v lambda_tilde z4")
    z3dot = _derivative(z3, d, model, rate_placeholders)
    z3dot = z3dot.xreplace({drive: z4s + lam_hat * vs / d.f}).xreplace({lam_hat: 1 / d.b - lam_tilde})
    assert sp.expand(sp.diff(z3dot, lam_tilde) + d.b * vs) == 0  # lambda~ enters as -b v lambda~
    known3, omega3 = _split_theta(z3dot.xreplace({lam_tilde: 0, z4s: 0}), d)
    tau3 = [t + w * z3 for t, w in zip(tau2, omega3)]
    th_dot = [rate_placeholders[t] for t in d.theta_hat]
    known3 = known3.xreplace(dict(zip(th_dot, [g * t for g, t in zip(adapt, tau3)])))
    v = _solve_linear(known3, vs, -z2 - gains[2] * z3)
    return z1, z2, z3, alpha1, alpha2, v, omega2, omega3, tau3, z4s


def valve_steps(d: Design, model: dict, u) -> Design:
    """Steps 1 to 5 of the designs with valve dynamics (BS2, BS2OF) on ``model``, filling ``d``.

    Beyond BS1: b f(x3) multiplies the state x4, so its estimate b^ enters (tuning functions
    pi, update law for b^), and the virtual controls alpha3, alpha4 depend on f, whose
    derivatives the CAS takes (through the smooth branch S as well for BS2OF, :func:`_total`).

    Returns
    -------
    Design
    """
    x1, x2, x3, x4, x5 = d.x
    theta, theta_hat, refs, gains, adapt = d.theta, d.theta_hat, d.refs, d.gains, d.adapt
    gamma, gamma_b, b, f = d.gamma, d.gamma_b, d.b, d.f
    b_hat, lam_hat = d.estimates["b_hat"][0], d.estimates["lambda_hat"][0]
    partial = (lambda e, q: _total(e, q, d)) if d.smooth is not None else sp.diff
    th_rates = sp.symbols("theta_hat_dot1:7", real=True)
    b_rate, lam_rate = sp.symbols("b_hat_dot lambda_hat_dot", real=True)
    rates = {**dict(zip(theta_hat, th_rates)), b_hat: b_rate, lam_hat: lam_rate}
    z1, z2, z3, alpha1, alpha2, v3, omega2, omega3, tau3, _ = first_three_steps(d, model, x4, lam_hat, rates)
    if d.smooth is not None:
        d.w = lam_hat * v3                          # S's argument: known before f (the branch function)
    lam_law = -gamma * v3 * z3                      # as BS1: lambda~ appears in z3' only
    alpha3 = lam_hat * v3 / f                       # the whole virtual control of x4
    z4 = x4 - alpha3
    pi3 = f * z3 * z4                               # z3' holds b~ f z4
    grad2 = [sp.diff(alpha2, t) * g for t, g in zip(theta_hat, adapt)]   # d alpha2/d theta^ Gamma (no f in it)

    def split(expr):
        """(known part, omega, coefficient of b~) of an expression affine in theta and b."""
        omega = [sp.diff(expr, t) for t in theta]
        pb = sp.diff(expr, b)
        return expr.xreplace({**dict(zip(theta, theta_hat)), b: b_hat}), omega, pb

    # step 4: z4' = x5 - alpha3', x5 = z5 + alpha4; theta^' -> Gamma tau4 (the rest is sigma45 z5 in z4')
    z5s, a4s = sp.symbols("z5 alpha4")
    e4 = _derivative(z4, d, model, rates)
    known4, omega4, p4 = split(e4)
    tau4 = [t + w * z4 for t, w in zip(tau3, omega4)]
    pi4 = pi3 + p4 * z4
    sigma34 = -dot(grad2, omega4)
    known4 = known4.xreplace({**dict(zip(th_rates, [g * t for g, t in zip(adapt, tau4)])), lam_rate: lam_law})
    known4 = known4.xreplace({x5: z5s + a4s})
    alpha4 = _solve_linear(known4, a4s, -b_hat * f * z3 - gains[3] * z4 - sigma34 * z3 + z5s)
    z5 = x5 - alpha4

    # step 5: z5' = u + phi5' theta - alpha4', all estimate rates exact now
    e5 = _derivative(z5, d, model, rates)
    known5, omega5, p5 = split(e5)
    tau5 = [t + w * z5 for t, w in zip(tau4, omega5)]
    pi5 = pi4 + p5 * z5
    grad3 = [partial(alpha3, t) * g for t, g in zip(theta_hat, adapt)]  # BS2OF: through f and S as well
    sigma35 = -dot(grad2, omega5)
    sigma45 = -dot(grad3, omega5)
    theta_law = [g * t for g, t in zip(adapt, tau5)]
    b_law = gamma_b * pi5
    known5 = known5.xreplace({**dict(zip(th_rates, theta_law)), b_rate: b_law, lam_rate: lam_law})
    u_law = _solve_linear(known5, u, -z4 - gains[4] * z5 - sigma35 * z3 - sigma45 * z4)

    d.z = [z1, z2, z3, z4, z5]
    d.alpha_bar = [alpha1, alpha2, v3 - refs[3], alpha4, u_law]
    d.omega = [[0] * 6, omega2, omega3, omega4, omega5]
    d.pi = [pi3, pi4, pi5]
    d.sigma = {"34": sigma34, "35": sigma35, "45": sigma45}
    d.theta_hat_dot = theta_law
    d.estimate_dots = {"b_hat": b_law, "lambda_hat": lam_law}
    d.u = u_law
    d.xdot = {xi: e.subs(u, u_law) for xi, e in model.items()}
    d.outputs = {"u": u_law, "z1": z1, "z2": z2, "z3": z3, "z4": z4, "z5": z5,
                 **{f"theta_hat_dot{j + 1}": e for j, e in enumerate(theta_law)},
                 "b_hat_dot": b_law, "lambda_hat_dot": lam_law}
    return d


def valve_design(name: str, smooth: bool) -> Design:
    """The symbols and model (41)-(45) of a design with valve dynamics, derived by :func:`valve_steps`.

    ``smooth`` (BS2OF): the disturbance terms delta in x2' and delta_p in x3' and the smooth branch S of
    f, instead of the branch s = +-1 of BS2.

    Returns
    -------
    Design
    """
    x = list(sp.symbols("x1:6", real=True))
    theta = list(sp.symbols("theta1:7", real=True))
    theta_hat = list(sp.symbols("theta_hat1:7", real=True))
    refs = list(sp.symbols("yr0:6", real=True))
    gains = list(sp.symbols("L1:6", positive=True))
    adapt = list(sp.symbols("Gamma1:7", positive=True))
    gamma, gamma_b, b, f, m_over_a = sp.symbols("gamma gamma_b b f M_over_A", positive=True)
    lam_hat, b_hat, u = sp.symbols("lambda_hat b_hat u", real=True)
    estimates = {"b_hat": (b_hat, b, 1 / gamma_b), "lambda_hat": (lam_hat, 1 / b, b / gamma)}
    if smooth:
        width = sp.Symbol("width", positive=True)
        branch, delta, delta_p = sp.symbols("S delta delta_p", real=True)
        d = Design(name, x, theta, theta_hat, refs, gains, adapt, gamma, b, f, sp.Integer(1), m_over_a,
                   estimates=estimates, gamma_b=gamma_b, smooth=branch, width=width, delta=delta, delta_p=delta_p)
    else:
        delta = delta_p = 0
        d = Design(name, x, theta, theta_hat, refs, gains, adapt, gamma, b, f, sp.Symbol("s", real=True),
                   m_over_a, estimates=estimates, gamma_b=gamma_b)
    x1, x2, x3, x4, x5 = x
    phi2, phi3, phi5 = [x1, x2, 0, 0, 0, 0], [0, 0, x2, x3, 0, 0], [0, 0, 0, 0, x4, x5]
    model = {x1: x2, x2: x3 + dot(phi2, theta) + delta, x3: b * f * x4 + dot(phi3, theta) + delta_p, x4: x5,
             x5: u + dot(phi5, theta)}
    return valve_steps(d, model, u)
