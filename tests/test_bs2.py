"""BS2: the generated law proves its Lyapunov identity (eqs. 86-87), drives z to zero, runs in the core and as FMU."""
import math
import random

import mpmath as mp
import numpy as np
import pytest

import laws
import lyapunov
from fmus.controller.bs2 import BS2_SPOOL_SCALE

# the derivation's tests share one worker (and one derivation, cached per process), derived when first needed
pytestmark = pytest.mark.xdist_group("derivations")


def _source() -> str:
    """The Python rendering of the generated bs2_law (laws.source)."""
    return laws.source("bs2_law")


THETA0, B0 = laws.design_parameters("BS2")   # b of the scaled spool coordinate
N_POINTS = 300
VARS = ["x1", "x2", "x3", "x4", "x5"] + [f"theta_hat{j}" for j in range(1, 7)] + ["b_hat", "lambda_hat"] + \
    [f"yr{k}" for k in range(6)]


def random_point(rng: random.Random):
    mp.mp.dps = lyapunov.PRECISION
    u = lambda lo, hi: mp.mpf(rng.uniform(lo, hi))
    theta = [mp.mpf(t) * u(0.7, 1.3) for t in THETA0]
    scale = mp.mpf(BS2_SPOOL_SCALE)
    b = mp.mpf(B0) * u(0.7, 1.3)
    state = {"x1": u(-0.05, 0.05), "x2": u(-0.5, 0.5), "x3": u(-150, 150), "x4": scale * u(-4e-3, 4e-3),
             "x5": scale * u(-0.3, 0.3),
             "b_hat": b * u(0.6, 1.4), "lambda_hat": u(0.6, 1.4) / b,
             **{f"yr{k}": u(-1, 1) * 10 ** (k - 1.3) for k in range(6)}}
    for j, t in enumerate(theta):
        state[f"theta_hat{j + 1}"] = t * u(0.6, 1.4)
    gains = {**{f"L{k}": u(20, 400) for k in range(1, 6)}, **{f"Gamma{j}": mp.mpf(10) ** u(-3, 4) for j in range(1, 7)},
             "gamma": mp.mpf(10) ** u(-13, -9), "gamma_b": mp.mpf(10) ** u(3, 7)}
    plant = {"theta": theta, "b": b, "p": u(6e6, 9e6), "m_over_a": u(3e4, 5e4)}
    return state, gains, plant


def identity_residual(fns, state, gains, plant):
    constants_fn, law, branch = fns
    consts = constants_fn(*(gains[f"L{k}"] for k in range(1, 6)), *(gains[f"Gamma{j}"] for j in range(1, 7)),
                          gains["gamma"], gains["gamma_b"], plant["m_over_a"])
    w = branch(*(state[k] for k in VARS), 0, 0, *consts)[0]
    s = 1 if state["lambda_hat"] * w >= 0 else -1
    if (state["x4"] >= 0) != (s > 0):
        return None  # the branch of f must be the sign of the opening
    f_of = lambda st: mp.sqrt(plant["p"] - s * plant["m_over_a"] * st["x3"])
    if plant["p"] - s * plant["m_over_a"] * state["x3"] < 0.05 * plant["p"]:
        return None
    run = lambda st: law(*(st[k] for k in VARS), f_of(st), s, *consts)
    return lyapunov.valve_design_residual(run, state, gains, plant["theta"], plant["b"], f_of(state))


def test_lyapunov_identity_holds_at_300_random_points():
    fns = laws.load(_source(), "bs2_law")
    residuals = lyapunov.residuals_at_valid_points(
        lambda *p: identity_residual(fns, *p), random_point, random.Random(21), N_POINTS)
    assert max(residuals) < 1e-9


def test_a_flipped_sign_breaks_the_identity():
    chosen = []
    rng = random.Random(22)
    fns = laws.load(_source(), "bs2_law")
    while len(chosen) < 25:  # a flipped sign breaks the identity almost everywhere
        p = random_point(rng)
        if identity_residual(fns, *p) is not None:
            chosen.append(p)
    mutants = [m for m in lyapunov.mutants(_source()) if not any(f"z{k}" in m[0] for k in range(1, 6))]
    assert len(mutants) >= 9  # u, six theta_hat rates, b_hat and lambda_hat rates
    for description, mutated in mutants:
        fns = laws.load(mutated, "bs2_law")
        residuals = [identity_residual(fns, *p) for p in chosen]
        assert max(r for r in residuals if r is not None) > 1e-6, description


def test_c_law_computes_the_same_numbers_as_its_proven_rendering():
    """The core's compiled law and the Python rendering (proven above) return the same floats, bit for bit."""
    laws.compiled_and_rendered_agree("bs2_law", cases=100)


def matched_closed_loop(start_theta, start_b, t_end=1.0):
    """Design model with Table 1's values as plant and the continuous BS2 law (the Python rendering)."""
    from scipy.integrate import solve_ivp
    from fmus import plant as P
    constants_fn, law, branch = laws.load(_source(), "bs2_law")
    values = P.default_plant_parameters()
    adapt = (1.8e-10, 2.4e-13, 1.6e-6, 1.3e-12, 2.3e-5, 2.3e-8)   # the start of the adaptation-gain search
    gamma, gamma_b = 2.2e-5, 4.3e-19
    theta, b = THETA0, B0
    m_over_a, p_s = values["M"] / values["A"], values["p_s"]
    consts = constants_fn(180.0, 180.0, 180.0, 350.0, 350.0, *adapt, gamma, gamma_b, m_over_a)

    def reference(t):
        w = 2 * math.pi
        return [0.02 * w ** k * math.sin(w * t + k * math.pi / 2) for k in range(6)]

    def evaluate(t, x):
        args = (*x[:11], x[11], x[12], *reference(t))
        w = branch(*args, 0.0, 0.0, *consts)[0]
        s = 1.0 if x[12] * w >= 0 else -1.0
        f = math.sqrt(p_s - s * m_over_a * x[2])
        return law(*args, f, s, *consts), s

    def rhs(t, x):
        out, s = evaluate(t, x)
        f = math.sqrt(p_s - s * m_over_a * x[2])
        return [x[1], x[2] + theta[0] * x[0] + theta[1] * x[1], b * f * x[3] + theta[2] * x[1] + theta[3] * x[2],
                x[4], out[0] + theta[4] * x[3] + theta[5] * x[4], *out[6:12], out[12], out[13]]

    sol = solve_ivp(rhs, (0.0, t_end), [0.0] * 5 + [*start_theta, start_b, 1.0 / start_b], method="LSODA",
                    rtol=1e-9, atol=1e-12, dense_output=True)
    assert sol.success
    times = np.linspace(0.0, t_end, 2001)
    V, z, branches = [], [], []
    for t in times:
        x = sol.sol(t)
        out, s = evaluate(t, x)
        zs = out[1:6]
        V.append(0.5 * sum(zk * zk for zk in zs) + sum((th - xh) ** 2 / (2 * g) for th, xh, g in
                                                       zip(theta, x[5:11], adapt))
                 + (b - x[11]) ** 2 / (2 * gamma_b) + b / (2 * gamma) * (1 / b - x[12]) ** 2)
        z.append(np.abs(zs))
        branches.append(s > 0)
    return times, np.array(V), np.array(z), np.array(branches)


def non_increasing_within_branches(V, branch):
    """V' = -sum L z^2 holds within a branch of f; where the branch switches, z4 and z5 jump."""
    same = branch[1:] == branch[:-1]
    return np.all(np.diff(V)[same] <= 1e-9 * V[0]), int((~same).sum())


def test_continuous_closed_loop_on_the_matched_model_decreases_v_and_drives_z_to_zero():
    times, V, z, branch = matched_closed_loop(THETA0, B0)
    monotone, switches = non_increasing_within_branches(V, branch)
    assert monotone and switches < 10
    assert V[-1] < 1e-4 * V[0]
    assert np.all(z[times >= 0.9].max(axis=0) < 1e-2 * z[:40].max(axis=0))


def test_continuous_closed_loop_with_uncertain_start_does_not_increase_v():
    from hydroservo.core import Instance
    c = Instance("BS2")
    c.start()
    theta, b = [c.get(f"theta_hat{j}") for j in range(1, 7)], c.get("b_hat")
    times, V, z, branch = matched_closed_loop(theta, b, t_end=0.5)
    monotone, switches = non_increasing_within_branches(V, branch)
    assert monotone and switches < 10
    assert z[times >= 0.4, 0].max() < 0.2 * z[:, 0].max()


def test_bs2_beats_bs1_on_the_sine(fmu_dir):
    from hydrostudies.scenarios import Scenario, summary
    results = {c: summary(Scenario(c, "sine", fmu_dir=fmu_dir).run()) for c in ("bs1", "bs2")}
    assert results["bs2"]["rms_error"] < results["bs1"]["rms_error"]
    assert results["bs2"]["max_error"] < results["bs1"]["max_error"]
    assert not results["bs2"]["spool_saturated"]
