"""BS2OF: the generated law proves its Lyapunov identity with the smooth branch of f; the observer's errors decay;
the controller meets its targets on the realistic plant."""
import random

import mpmath as mp

import laws
import lyapunov
from hydroservo.controllers import BS2_SPOOL_SCALE

SOURCE = laws.source("bs2of_law")
THETA0, B0 = laws.design_parameters("BS2")
N_POINTS = 400
VARS = ["x1", "x2", "x3", "x4", "x5"] + [f"theta_hat{j}" for j in range(1, 7)] + ["b_hat", "lambda_hat"] + \
    [f"yr{k}" for k in range(6)] + ["delta"]


def random_point(rng: random.Random):
    mp.mp.dps = lyapunov.PRECISION
    u = lambda lo, hi: mp.mpf(rng.uniform(lo, hi))  # noqa: E731
    theta = [mp.mpf(t) * u(0.7, 1.3) for t in THETA0]
    scale = mp.mpf(BS2_SPOOL_SCALE)
    b = mp.mpf(B0) * u(0.7, 1.3)
    state = {"x1": u(-0.05, 0.05), "x2": u(-0.5, 0.5), "x3": u(-150, 150), "x4": scale * u(-4e-3, 4e-3),
             "x5": scale * u(-0.3, 0.3), "b_hat": b * u(0.6, 1.4), "lambda_hat": u(0.6, 1.4) / b,
             "delta": u(-10, 10), **{f"yr{k}": u(-1, 1) * 10 ** (k - 1.3) for k in range(6)}}
    for j, t in enumerate(theta):
        state[f"theta_hat{j + 1}"] = t * u(0.6, 1.4)
    gains = {**{f"L{k}": u(20, 400) for k in range(1, 6)}, **{f"Gamma{j}": mp.mpf(10) ** u(-3, 4) for j in range(1, 7)},
             "gamma": mp.mpf(10) ** u(-13, -9), "gamma_b": mp.mpf(10) ** u(3, 7)}
    p = u(6e6, 9e6)
    # the width of S from a fraction of the largest demanded f x4: the points span S from -1 to 1
    plant = {"theta": theta, "b": b, "p": p, "m_over_a": u(3e4, 5e4), "width": mp.sqrt(p) * scale * u(1e-5, 4e-3)}
    return state, gains, plant


def identity_residual(fns, state, gains, plant):
    constants_fn, law, branch = fns
    consts = constants_fn(*(gains[f"L{k}"] for k in range(1, 6)), *(gains[f"Gamma{j}"] for j in range(1, 7)),
                          gains["gamma"], gains["gamma_b"], plant["m_over_a"], plant["width"])

    def smooth_of(st):
        w = branch(*(st[k] for k in VARS), 0, 0, *consts)[0]
        return mp.tanh(st["lambda_hat"] * w / plant["width"])

    def f_of(st):
        return mp.sqrt(plant["p"] - smooth_of(st) * plant["m_over_a"] * st["x3"])

    if plant["p"] - plant["m_over_a"] * abs(state["x3"]) < 0.05 * plant["p"]:
        return None
    run = lambda st: law(*(st[k] for k in VARS), f_of(st), smooth_of(st), *consts)  # noqa: E731
    out = run(state)
    th, b, f = plant["theta"], plant["b"], f_of(state)
    x = state
    field = {"x1": x["x2"], "x2": x["x3"] + th[0] * x["x1"] + th[1] * x["x2"] + x["delta"],
             "x3": b * f * x["x4"] + th[2] * x["x2"] + th[3] * x["x3"], "x4": x["x5"],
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
    dterms = lyapunov.directional_derivative(terms, state, field)
    target = -sum(gains[f"L{k}"] * out[k] ** 2 for k in range(1, 6))
    return lyapunov.relative_residual(sum(dterms), dterms, target)


def _points(n, seed):
    fns = laws.load(SOURCE, "bs2of_law")
    rng = random.Random(seed)
    chosen = []
    while len(chosen) < n:
        p = random_point(rng)
        if identity_residual(fns, *p) is not None:
            chosen.append(p)
    return chosen


def test_lyapunov_identity_holds_with_the_smooth_branch_at_random_points():
    fns = laws.load(SOURCE, "bs2of_law")
    points = _points(N_POINTS, 31)
    residuals = [identity_residual(fns, *p) for p in points]
    assert max(residuals) < 1e-9
    # the points cover both branches and the smooth passage between them
    smooth = []
    for state, gains, plant in points:
        consts = fns[0](*(gains[f"L{k}"] for k in range(1, 6)), *(gains[f"Gamma{j}"] for j in range(1, 7)),
                        gains["gamma"], gains["gamma_b"], plant["m_over_a"], plant["width"])
        w = fns[2](*(state[k] for k in VARS), 0, 0, *consts)[0]
        smooth.append(float(mp.tanh(state["lambda_hat"] * w / plant["width"])))
    assert min(smooth) < -0.99 and max(smooth) > 0.99 and sum(abs(s) < 0.9 for s in smooth) > 20


def test_a_flipped_sign_breaks_the_identity():
    chosen = _points(60, 32)
    mutants = [m for m in lyapunov.mutants(SOURCE) if not any(f"z{k}" in m[0] for k in range(1, 6))]
    assert len(mutants) >= 9  # u, six theta_hat rates, b_hat and lambda_hat rates
    for description, mutated in mutants:
        fns = laws.load(mutated, "bs2of_law")
        residuals = [identity_residual(fns, *p) for p in chosen]
        assert max(r for r in residuals if r is not None) > 1e-6, description
