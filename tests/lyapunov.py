"""Numerical proof of the Lyapunov identity V' = -sum L_k z_k^2 for the generated laws.

The generated source is executed on mpmath numbers (150 digits).  V' is the
derivative of V along the closed-loop vector field of the design model with
the true parameters known to the test, taken as a central difference whose
step moves no coordinate by more than 1e-45 of its size (truncation error
~1e-90, rounding ~1e-100): the check uses nothing of the symbolic derivation
but the generated code itself.
"""
from __future__ import annotations

import re

import mpmath as mp

PRECISION = 150
RELATIVE_STEP = mp.mpf("1e-45")


def load(source: str, function: str):
    """The generated ``function`` from ``source`` (it runs on mpmath numbers as on floats)."""
    namespace = {}
    exec(compile(source, "<generated>", "exec"), namespace)
    return namespace[function]


def mutants(source: str):
    """(description, source) pairs, each with the sign of one returned expression flipped."""
    lines = source.splitlines()
    start = lines.index("    return (")  # the law's (the constants function returns on one line)
    end = lines.index("    )", start)
    for i in range(start + 1, end):
        match = re.match(r"(\s+)(.+),  # (\w+)$", lines[i])
        if match:
            indent, expr, name = match.groups()
            mutated = lines[:i] + [f"{indent}-({expr}),  # {name}"] + lines[i + 1:]
            yield f"sign of {name} flipped", "\n".join(mutated) + "\n"


def directional_derivative(fn, state: dict, field: dict):
    """d/dt fn(state) along ``field`` (central difference, see the module docstring)."""
    rate = max(abs(field[k]) / max(abs(state[k]), mp.mpf("1e-6")) for k in field)
    eps = RELATIVE_STEP / rate
    ahead = {k: v + eps * field.get(k, 0) for k, v in state.items()}
    behind = {k: v - eps * field.get(k, 0) for k, v in state.items()}
    a, b = fn(ahead), fn(behind)
    if isinstance(a, (list, tuple)):
        return [(x - y) / (2 * eps) for x, y in zip(a, b)]
    return (a - b) / (2 * eps)


def relative_residual(vdot, terms, target):
    """|V' - target| relative to |target| plus the largest single term of V'."""
    scale = abs(target) + max(abs(t) for t in terms)
    return abs(vdot - target) / scale


def residuals_at_valid_points(residual, random_point, rng, n: int) -> list:
    """``residual(*random_point(rng))`` at the first ``n`` points where it is defined (not None)."""
    found = []
    while len(found) < n:
        r = residual(*random_point(rng))
        if r is not None:
            found.append(r)
    return found


def valve_design_residual(run, state, gains, theta, b, f, delta=0, delta_p=0):
    """The identity's residual for a design with valve dynamics (BS2, BS2OF) at ``state``.

    ``run(state)`` returns the law's outputs (u, z1..z5, the six theta_hat rates, b_hat's and
    lambda_hat's); the plant is the design model with the true ``theta``, ``b``, ``f`` (and the
    disturbances ``delta`` in x2' and ``delta_p`` in x3').
    """
    out, x, th = run(state), state, theta
    field = {"x1": x["x2"], "x2": x["x3"] + th[0] * x["x1"] + th[1] * x["x2"] + delta,
             "x3": b * f * x["x4"] + th[2] * x["x2"] + th[3] * x["x3"] + delta_p, "x4": x["x5"],
             "x5": out[0] + th[4] * x["x4"] + th[5] * x["x5"],
             **{f"theta_hat{j + 1}": out[6 + j] for j in range(6)}, "b_hat": out[12], "lambda_hat": out[13],
             **{f"yr{k}": x[f"yr{k + 1}"] for k in range(5)}}

    def terms(st):
        o = run(st)
        parts = [z * z / 2 for z in o[1:6]]
        parts += [(th[j] - st[f"theta_hat{j + 1}"]) ** 2 / (2 * gains[f"Gamma{j + 1}"]) for j in range(6)]
        parts.append((b - st["b_hat"]) ** 2 / (2 * gains["gamma_b"]))
        parts.append(b / (2 * gains["gamma"]) * (1 / b - st["lambda_hat"]) ** 2)
        return parts
    dterms = directional_derivative(terms, state, field)
    target = -sum(gains[f"L{k}"] * out[k] ** 2 for k in range(1, 6))
    return relative_residual(sum(dterms), dterms, target)
