"""Symbolic derivation of the adaptive backstepping controllers, and their code.

    python -m hydroservo.derive            # regenerate hydroservo/bs1_law.py (and bs2_law.py)
    python -m hydroservo.derive --check    # exit 1 if the committed files differ from a regeneration

The designs are derived from the design model, not transcribed from the
paper.  At step i the error coordinate z_i is differentiated along the
model's vector field (sympy does every partial derivative); the next state
is written as x_{i+1} = z_{i+1} + (reference term) + alpha_i, the unknown
parameters as estimate + error, the estimate's derivative as the tuning
function; and alpha_i is *solved for* so that the known part of z_i' equals
the target error dynamics.  The update laws are what makes the parameter
errors drop out of the Lyapunov function's derivative.  docs/derivation.md
compares the result with the paper's printed equations.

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
guard against f -> 0 are the run-time code's business
(:mod:`hydroservo.backstepping`).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp
from sympy.printing.precedence import PRECEDENCE
from sympy.printing.pycode import PythonCodePrinter

HERE = Path(__file__).resolve().parent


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

    def lyapunov(self):
        """V = z'z/2 + theta~' Gamma^-1 theta~/2 + the estimate terms (see each design)."""
        v = sum(zi ** 2 for zi in self.z) / 2
        v += sum((t - th) ** 2 / (2 * g) for t, th, g in zip(self.theta, self.theta_hat, self.adapt))
        for name, (symbol, true, weight) in self.estimates.items():
            v += weight * (true - symbol) ** 2 / 2
        return v


def _derivative(expr, d: Design, xdot: dict, estimate_dot: dict):
    """Time derivative of ``expr`` along the model (``xdot``) and the update laws."""
    out = sum(sp.diff(expr, xi) * xdot[xi] for xi in d.x)
    out += sum(sp.diff(expr, r) * d.refs[k + 1] for k, r in enumerate(d.refs[:-1]))
    for symbol, rate in estimate_dot.items():
        out += sp.diff(expr, symbol) * rate
    if expr.has(d.f):
        out += sp.diff(expr, d.f) * (-d.s * d.m_over_a * xdot[d.x[2]] / (2 * d.f))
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


def _dot(row, column):
    return sum(r * c for r, c in zip(row, column))


def _first_three_steps(d: Design, model: dict, drive, lam_hat, rate_placeholders: dict):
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


def derive_bs1() -> Design:
    """Tuning-function design of section 3 (eqs. 13-35) from the model (15)-(17)."""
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
    model = {x1: x2, x2: x3 + _dot(phi2, theta), x3: b * f * u + _dot(phi3, theta)}
    rates = dict(zip(theta_hat, sp.symbols("theta_hat_dot1:5", real=True)))
    z1, z2, z3, alpha1, alpha2, v, omega2, omega3, tau3, _ = _first_three_steps(d, model, u, lam_hat, rates)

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


def derive_bs2() -> Design:
    """Extended tuning-function design of section 4 (eqs. 46-77) from the model (41)-(45).

    Beyond BS1: b f(x3) multiplies the state x4, so its estimate b^ enters
    (tuning functions pi, update law for b^), and the virtual controls
    alpha3, alpha4 depend on f(x3), whose derivative the CAS takes.  The
    adaptation gain of b^ is gamma_b; the paper uses one gamma for b^ and
    lambda^, which is gamma_b = gamma.
    """
    x = list(sp.symbols("x1:6", real=True))
    theta = list(sp.symbols("theta1:7", real=True))
    theta_hat = list(sp.symbols("theta_hat1:7", real=True))
    refs = list(sp.symbols("yr0:6", real=True))
    gains = list(sp.symbols("L1:6", positive=True))
    adapt = list(sp.symbols("Gamma1:7", positive=True))
    gamma, gamma_b, b, f, m_over_a = sp.symbols("gamma gamma_b b f M_over_A", positive=True)
    s = sp.Symbol("s", real=True)
    lam_hat, b_hat, u = sp.symbols("lambda_hat b_hat u", real=True)
    d = Design("BS2", x, theta, theta_hat, refs, gains, adapt, gamma, b, f, s, m_over_a,
               estimates={"b_hat": (b_hat, b, 1 / gamma_b), "lambda_hat": (lam_hat, 1 / b, b / gamma)})
    d.gamma_b = gamma_b
    x1, x2, x3, x4, x5 = x
    phi2, phi3, phi5 = [x1, x2, 0, 0, 0, 0], [0, 0, x2, x3, 0, 0], [0, 0, 0, 0, x4, x5]
    model = {x1: x2, x2: x3 + _dot(phi2, theta), x3: b * f * x4 + _dot(phi3, theta), x4: x5,
             x5: u + _dot(phi5, theta)}
    th_rates = sp.symbols("theta_hat_dot1:7", real=True)
    b_rate, lam_rate = sp.symbols("b_hat_dot lambda_hat_dot", real=True)
    rates = {**dict(zip(theta_hat, th_rates)), b_hat: b_rate, lam_hat: lam_rate}
    z1, z2, z3, alpha1, alpha2, v3, omega2, omega3, tau3, _ = _first_three_steps(d, model, x4, lam_hat, rates)
    lam_law = -gamma * v3 * z3                      # as BS1: lambda~ appears in z3' only
    alpha3 = lam_hat * v3 / f                       # the whole virtual control of x4
    z4 = x4 - alpha3
    pi3 = f * z3 * z4                               # z3' holds b~ f z4
    grad2 = [sp.diff(alpha2, t) * g for t, g in zip(theta_hat, adapt)]   # d alpha2/d theta^ Gamma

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
    sigma34 = -_dot(grad2, omega4)
    known4 = known4.xreplace({**dict(zip(th_rates, [g * t for g, t in zip(adapt, tau4)])), lam_rate: lam_law})
    known4 = known4.xreplace({x5: z5s + a4s})
    alpha4 = _solve_linear(known4, a4s, -b_hat * f * z3 - gains[3] * z4 - sigma34 * z3 + z5s)
    z5 = x5 - alpha4

    # step 5: z5' = u + phi5' theta - alpha4', all estimate rates exact now
    e5 = _derivative(z5, d, model, rates)
    known5, omega5, p5 = split(e5)
    tau5 = [t + w * z5 for t, w in zip(tau4, omega5)]
    pi5 = pi4 + p5 * z5
    grad3 = [sp.diff(alpha3, t) * g for t, g in zip(theta_hat, adapt)]
    sigma35 = -_dot(grad2, omega5)
    sigma45 = -_dot(grad3, omega5)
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


def paper_bs1(d: Design) -> dict:
    """Section 3's printed stabilising functions and laws (27)-(35), transcribed, in the symbols of ``d``.

    Used only to compare with the derivation (docs/derivation.md).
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


# -- code generation -----------------------------------------------------------

HEADER = '''"""{title}

GENERATED by ``python -m hydroservo.derive`` from the derivation in
hydroservo/derive.py (sympy {sympy}); do not edit.  tests/test_derive.py
checks that a regeneration reproduces this file.
"""
'''


class _Printer(PythonCodePrinter):
    """Plain arithmetic (integer powers as products) so the code runs on floats and on mpmath numbers."""

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and exp == 1:
            return self._print(base)
        if exp.is_Integer and 1 < exp <= 4:
            # parenthesised: the Mul printer writes a*b**-2 as a/<this>
            b = self.parenthesize(base, PRECEDENCE["Mul"] + 1)
            return "(" + "*".join([b] * int(exp)) + ")"
        if exp.is_Integer and -4 <= exp < 0:
            b = self.parenthesize(base, PRECEDENCE["Mul"] + 1)
            return "1/(" + "*".join([b] * int(-exp)) + ")"
        return super()._print_Pow(expr, rational)


def _cse(exprs):
    # sympy's 'basic' optimisations cost minutes on BS2 and buy less than _pull_common_factors
    return sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations=None, order="none")


def _hoist(exprs, constants: set):
    """Move the subexpressions that depend on ``constants`` only (gains, model ratios) out of the law.

    Returns the expressions with those parts replaced by symbols c0, c1, ... and
    the list of (symbol, definition); the definitions are computed once per run.
    Partial products and partial sums of constants are hoisted too.
    """
    names, order, memo, known = {}, [], {}, set(constants)

    def pure(e):
        return e.free_symbols <= known

    def name(e):
        if e not in names:
            symbol = sp.Symbol(f"c{len(order)}", real=True)
            names[e] = symbol
            order.append((symbol, e))
            known.add(symbol)
        return names[e]

    def visit(e):
        if e in memo:
            return memo[e]
        if e.is_Number:
            result = e
        elif pure(e):
            result = name(e)  # a gain on its own too: the law then takes only c0, c1, ...
        elif e.is_Atom:
            result = e
        else:
            args = [visit(a) for a in e.args]
            if e.is_Mul or e.is_Add:
                const = [a for a in args if pure(a) and not a.is_Number]
                numbers = [a for a in args if a.is_Number]
                rest = [a for a in args if not pure(a)]
                if const and len(const) + len(numbers) >= 2:
                    args = [name(e.func(*const, *numbers))] + rest
            result = e.func(*args)
        memo[e] = result
        return result

    return [visit(e) for e in exprs], order


def _pull_common_factors(exprs):
    """a b + a c -> a (b + c) wherever the terms of a sum share factors (memoised over the DAG)."""
    memo = {}

    def powers(term):
        _, rest = term.as_coeff_Mul()
        out = {}
        for factor in sp.Mul.make_args(rest):
            base, exp = factor.as_base_exp()
            if exp.is_Integer:
                out[base] = out.get(base, 0) + int(exp)
            else:
                out[factor] = out.get(factor, 0) + 1
        return out

    def visit(e):
        if e in memo:
            return memo[e]
        if e.is_Atom:
            result = e
        else:
            args = [visit(a) for a in e.args]
            result = e.func(*args)
            if e.is_Add:
                decomposed = [powers(a) for a in args]
                common = dict(decomposed[0])
                for other in decomposed[1:]:
                    for base in list(common):
                        if base in other and (other[base] > 0) == (common[base] > 0):
                            common[base] = (min if common[base] > 0 else max)(common[base], other[base])
                        else:
                            del common[base]
                if common:
                    g = sp.Mul(*[base ** exp for base, exp in common.items()])
                    inner = sp.Add(*[a / g for a in args])
                    result = g * (visit(inner) if inner.is_Add and inner != e else inner)
        memo[e] = result
        return result

    return [visit(e) for e in exprs]


def optimise(outputs: dict, constants: set):
    """(outputs rewritten, constant definitions): hoisting, then common factors; CSE follows when printed."""
    names = list(outputs)
    exprs, definitions = _hoist([outputs[n] for n in names], constants)
    return dict(zip(names, _pull_common_factors(exprs))), definitions


def function_source(function: str, inputs: list, outputs: dict, optimise: bool = True) -> str:
    """Source of one function computing ``outputs`` (name -> expression) from ``inputs``."""
    names = list(outputs)
    exprs = [outputs[n] for n in names]
    replacements, reduced = _cse(exprs) if optimise else ([], exprs)
    printer = _Printer()
    lines = [f"def {function}({', '.join(str(a) for a in inputs)}):",
             f'    """Returns ({", ".join(names)})."""']
    for symbol, expr in replacements:
        lines.append(f"    {symbol} = {printer.doprint(expr)}")
    lines.append("    return (")
    for name, expr in zip(names, reduced):
        lines.append(f"        {printer.doprint(expr)},  # {name}")
    lines.append("    )")
    return "\n".join(lines) + "\n"


def generate(title: str, name: str, variables: list, constants: list, outputs: dict,
             extra: dict | None = None) -> str:
    """A module with ``<name>_constants(constants)`` (once per run) and ``<name>(variables, c...)`` (each sample).

    ``extra`` adds functions ``<name>_<key>(variables, c...)`` computing other outputs with the same constants.
    """
    extra = extra or {}
    every = dict(outputs)
    for key, more in extra.items():
        every.update({f"{key}:{k}": v for k, v in more.items()})
    rewritten, definitions = optimise(every, set(constants))
    printer = _Printer()
    consts = [f"def {name}_constants({', '.join(str(c) for c in constants)}):",
              f'    """The parts of {name} that depend on gains and model constants only: once per run."""']
    consts += [f"    {s} = {printer.doprint(e)}" for s, e in definitions]
    consts += [f"    return ({', '.join(str(s) for s, _ in definitions)},)"]
    consts = "\n".join(consts) + "\n"
    args = variables + [s for s, _ in definitions]
    law = function_source(name, args, {k: rewritten[k] for k in outputs})
    for key, more in extra.items():
        law += "\n\n" + function_source(f"{name}_{key}", args, {k: rewritten[f"{key}:{k}"] for k in more})
    return HEADER.format(title=title, sympy=sp.__version__) + "\n\n" + consts + "\n\n" + law


def bs1_variables(d: Design) -> list:
    return d.x + d.theta_hat + [d.estimates["lambda_hat"][0]] + d.refs


def bs1_constants(d: Design) -> list:
    return d.gains + d.adapt + [d.gamma]


def bs2_variables(d: Design) -> list:
    return (d.x + d.theta_hat + [d.estimates["b_hat"][0], d.estimates["lambda_hat"][0]] + d.refs
            + [d.f, d.s])


def bs2_constants(d: Design) -> list:
    return d.gains + d.adapt + [d.gamma, d.gamma_b, d.m_over_a]


def bs1_source(d: Design | None = None) -> str:
    d = d or derive_bs1()
    return generate("BS1 control law: adaptive backstepping without valve dynamics (paper section 3).",
                    "bs1_law", bs1_variables(d), bs1_constants(d), d.outputs)


def bs2_source(d: Design | None = None) -> str:
    d = d or derive_bs2()
    # the branch s of f is the sign of the spool opening alpha3 asks for, i.e. of v = alpha3_bar + yr3
    # (lambda_hat > 0); bs2_law_branch computes v before f is known
    return generate("BS2 control law: adaptive backstepping with valve dynamics (paper section 4).",
                    "bs2_law", bs2_variables(d), bs2_constants(d), d.outputs,
                    extra={"branch": {"v": d.alpha_bar[2] + d.refs[3]}})


# -- operation counts (the paper's Table 3) ------------------------------------------

#: Table 3 of the paper: (multiplications, additions) original; (multiplications, additions, assignments) optimised.
PAPER_TABLE_3 = {
    "alpha1": ((1, 2), (1, 2, None)),
    "alpha2": ((6, 9), (6, 9, None)),
    "alpha3": ((43, 67), (27, 30, 7)),
    "alpha4": ((707, 1085), (128, 122, 53)),
    "alpha5": ((29591, 44486), (699, 513, 222)),
}


def count_operations(source: str) -> dict:
    """Operations in Python source: a division counts as a multiplication, a subtraction and a
    negation as an addition, a power as a call (the printer writes small integer powers as products);
    assignments are the statements that store a value, the returned values included."""
    import ast
    counts = {"mul": 0, "add": 0, "assign": 0, "call": 0}
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, (ast.Mult, ast.Div)):
                counts["mul"] += 1
            elif isinstance(node.op, (ast.Add, ast.Sub)):
                counts["add"] += 1
            else:
                counts["call"] += 1
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            counts["add"] += 1
        elif isinstance(node, ast.Assign):
            counts["assign"] += 1
        elif isinstance(node, ast.Return) and isinstance(node.value, ast.Tuple):
            counts["assign"] += len(node.value.elts)
        elif isinstance(node, ast.Call):
            counts["call"] += 1
    return counts


def stabilising_functions(d: Design) -> dict:
    """alpha1 ... alpha5 of BS2 as this project computes them (alpha3 with its reference term; alpha5 = u)."""
    lam_hat = d.estimates["lambda_hat"][0]
    alpha3 = lam_hat * (d.alpha_bar[2] + d.refs[3]) / d.f
    return {"alpha1": d.alpha_bar[0], "alpha2": d.alpha_bar[1], "alpha3": alpha3, "alpha4": d.alpha_bar[3],
            "alpha5": d.u}


def _print_cse(replacements, reduced) -> str:
    printer = _Printer()
    lines = ["def law():"] + [f"    {s} = {printer.doprint(e)}" for s, e in replacements]
    lines.append("    return (" + ", ".join(printer.doprint(e) for e in reduced) + ",)")
    return "\n".join(lines) + "\n"


def trade_assignments(replacements, reduced, max_assignments: int):
    """Inline one-operation temporaries used twice (each trades an assignment for an operation) until
    at most ``max_assignments`` remain.  Neutral in the sum of the three counts."""
    printer = _Printer()

    def cost(e):
        c = count_operations("x = " + printer.doprint(e))
        return c["mul"] + c["add"]
    replacements = list(replacements)
    while len(replacements) + len(reduced) > max_assignments:
        uses = {s: 0 for s, _ in replacements}
        for e in [e for _, e in replacements] + list(reduced):
            for node in sp.preorder_traversal(e):
                if node in uses:
                    uses[node] += 1
        candidates = [(uses[s], i) for i, (s, e) in enumerate(replacements) if cost(e) <= 1 and uses[s] <= 2]
        if not candidates:
            break
        _, i = min(candidates)
        symbol, expr = replacements.pop(i)
        replacements = [(s, e.xreplace({symbol: expr})) for s, e in replacements]
        reduced = [e.xreplace({symbol: expr}) for e in reduced]
    return replacements, reduced


def cost_table(d: Design | None = None) -> dict:
    """Operation counts per stabilising function of BS2.

    'unoptimised': the expression as derived, one tree.  'optimised': per evaluation, after hoisting
    the gain-only parts (computed once per run, counted apart), pulling common factors and CSE.
    'alpha5 traded': the optimised alpha5 with one-operation temporaries inlined down to the paper's
    222 assignments.
    """
    d = d or derive_bs2()
    rows = {}
    constants = set(bs2_constants(d))
    for name, expr in stabilising_functions(d).items():
        plain = count_operations(_print_cse([], [expr]))
        rewritten, definitions = optimise({name: expr}, constants)
        replacements, reduced = _cse([rewritten[name]])
        rows[name] = {"unoptimised": plain, "optimised": count_operations(_print_cse(replacements, reduced)),
                      "once per run": count_operations(_print_cse(*_cse([e for _, e in definitions])))}
        if name == "alpha5":
            traded = trade_assignments(replacements, reduced, PAPER_TABLE_3["alpha5"][1][2] - 1)
            rows["alpha5 traded"] = {"unoptimised": None, "optimised": count_operations(_print_cse(*traded)),
                                     "once per run": rows[name]["once per run"]}
    rewritten, definitions = optimise(d.outputs, constants)
    rows["whole law"] = {"unoptimised": None,
                         "optimised": count_operations(_print_cse(*_cse(list(rewritten.values())))),
                         "once per run": count_operations(_print_cse(*_cse([e for _, e in definitions])))}
    return rows


def print_cost_table(rows: dict) -> None:
    print("Cost of the BS2 stabilising functions: multiplications x, additions +, assignments =")
    print("(a division counts as a multiplication, a subtraction or a negation as an addition; integer powers")
    print("are written as products and f = sqrt(p_s - s p_L) is computed once outside, so no calls remain)")
    print()
    print(f"{'':14} | {'paper original':>15} | {'paper optimised':>17} | {'ours unoptimised':>17} | "
          f"{'ours optimised':>17} | {'ours once per run':>17}")

    def fmt(c, assign=True):
        if c is None:
            return ""
        return f"{c['mul']}x {c['add']}+" + (f" {c['assign']}=" if assign else "")
    for name, row in rows.items():
        paper = PAPER_TABLE_3.get(name)
        p_orig = f"{paper[0][0]}x {paper[0][1]}+" if paper else ""
        p_opt = (f"{paper[1][0]}x {paper[1][1]}+" + (f" {paper[1][2]}=" if paper[1][2] else "")) if paper else ""
        print(f"{name:14} | {p_orig:>15} | {p_opt:>17} | {fmt(row['unoptimised'], False):>17} | "
              f"{fmt(row['optimised']):>17} | {fmt(row['once per run']):>17}")
    print()
    print("'whole law': u, z1..z5 and every update law, as hydroservo/bs2_law.py computes them each sample;")
    print("'alpha5 traded': alpha5 with one-operation temporaries inlined until fewer than 222 assignments remain")


TARGETS = {"bs1_law.py": bs1_source, "bs2_law.py": bs2_source}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Derive the backstepping laws and generate their code.")
    parser.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    parser.add_argument("--cost", action="store_true", help="print the operation counts beside the paper's Table 3")
    args = parser.parse_args(argv)
    if args.cost:
        print_cost_table(cost_table())
        return 0
    status = 0
    for name, source in TARGETS.items():
        text = source()
        path = HERE / name
        if args.check:
            if not path.exists() or path.read_text() != text:
                print(f"{path} differs from its regeneration")
                status = 1
        else:
            path.write_text(text)
            print(f"wrote {path}")
    return status


if __name__ == "__main__":
    sys.exit(main())
