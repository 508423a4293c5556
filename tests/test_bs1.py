"""BS1: the generated law proves its Lyapunov identity, drives z to zero, runs in the core and as an FMU."""
import math
import random

import mpmath as mp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import laws
import lyapunov
from fmus.controller.bs1 import derivation
from fmus import plant as P
from fmus.controller.bs1 import BS1_ADAPT

# the derivation's tests share one worker (and one derivation, cached per process), derived when first needed
pytestmark = pytest.mark.xdist_group("derivations")


def _source() -> str:
    """The Python rendering of the generated bs1_law (laws.source)."""
    return laws.source("bs1_law")


THETA0, B0 = laws.design_parameters("BS1")
N_POINTS = 300


def random_point(rng: random.Random):
    """A random closed-loop state inside the valid region, with true parameters and gains."""
    mp.mp.dps = lyapunov.PRECISION
    u = lambda lo, hi: mp.mpf(rng.uniform(lo, hi))
    theta = [mp.mpf(t) * u(0.7, 1.3) for t in THETA0]
    b = mp.mpf(B0) * u(0.7, 1.3)
    state = {"x1": u(-0.05, 0.05), "x2": u(-0.5, 0.5), "x3": u(-150, 150),
             "lambda_hat": u(0.5, 1.5) / b, **{f"yr{k}": u(-1, 1) * 10 ** (k - 1.3) for k in range(5)}}
    for j, t in enumerate(theta):
        state[f"theta_hat{j + 1}"] = t * u(0.6, 1.4)
    gains = {"L1": u(20, 400), "L2": u(20, 400), "L3": u(20, 400),
             **{f"Gamma{j + 1}": mp.mpf(10) ** u(-3, 4) for j in range(4)}, "gamma": mp.mpf(10) ** u(-13, -9)}
    plant = {"theta": theta, "b": b, "p": u(6e6, 9e6), "m_over_a": u(3e4, 5e4)}
    return state, gains, plant


def identity_residual(fns, state, gains, plant):
    """Relative residual of V' = -sum L z^2 at one point (None if the point is outside the valid region)."""
    constants_fn, law = fns[:2]
    consts = constants_fn(gains["L1"], gains["L2"], gains["L3"], *(gains[f"Gamma{j}"] for j in range(1, 5)),
                          gains["gamma"])
    args = lambda st: [st["x1"], st["x2"], st["x3"], *(st[f"theta_hat{j}"] for j in range(1, 5)), st["lambda_hat"],
                       *(st[f"yr{k}"] for k in range(4)), *consts]
    out = law(*args(state))
    v, z = out[0], out[1:4]
    s = 1 if state["lambda_hat"] * v >= 0 else -1
    radicand = plant["p"] - s * plant["m_over_a"] * state["x3"]
    if radicand < 0.05 * plant["p"]:
        return None
    f = mp.sqrt(radicand)
    th, b = plant["theta"], plant["b"]
    u = state["lambda_hat"] * v / f
    field = {"x1": state["x2"], "x2": state["x3"] + th[0] * state["x1"] + th[1] * state["x2"],
             "x3": b * f * u + th[2] * state["x2"] + th[3] * state["x3"],
             **{f"theta_hat{j + 1}": out[4 + j] for j in range(4)}, "lambda_hat": out[8],
             **{f"yr{k}": state[f"yr{k + 1}"] for k in range(4)}}

    def terms(st):
        o = law(*args(st))
        parts = [zk * zk / 2 for zk in o[1:4]]
        parts += [(th[j] - st[f"theta_hat{j + 1}"]) ** 2 / (2 * gains[f"Gamma{j + 1}"]) for j in range(4)]
        parts.append(b / (2 * gains["gamma"]) * (1 / b - st["lambda_hat"]) ** 2)
        return parts
    dterms = lyapunov.directional_derivative(terms, state, field)
    target = -(gains["L1"] * z[0] ** 2 + gains["L2"] * z[1] ** 2 + gains["L3"] * z[2] ** 2)
    return lyapunov.relative_residual(sum(dterms), dterms, target)


def test_lyapunov_identity_holds_at_300_random_points():
    fns = laws.load(_source(), "bs1_law")
    residuals = lyapunov.residuals_at_valid_points(
        lambda *p: identity_residual(fns, *p), random_point, random.Random(11), N_POINTS)
    assert max(residuals) < 1e-9


def test_a_flipped_sign_breaks_the_identity():
    rng = random.Random(12)
    points = []
    fns = laws.load(_source(), "bs1_law")
    while len(points) < 20:
        p = random_point(rng)
        if identity_residual(fns, *p) is not None:
            points.append(p)
    mutants = [m for m in lyapunov.mutants(_source()) if not any(f"z{k}" in m[0] for k in range(1, 4))]
    assert len(mutants) >= 6  # v, four theta_hat rates, lambda_hat rate
    for description, source in mutants:
        fns = laws.load(source, "bs1_law")
        residuals = [identity_residual(fns, *p) for p in points]
        # the identity test's tolerance is 1e-9; a flipped sign misses it by three orders of magnitude or more
        assert max(r for r in residuals if r is not None) > 1e-6, description


def test_continuous_closed_loop_decreases_v_and_drives_z_to_zero():
    """Design model with Table 1's values as plant, the continuous law of BS1 (the Python rendering)."""
    constants_fn, law = laws.load(_source(), "bs1_law")[:2]
    values = P.default_plant_parameters()
    theta, b = THETA0, B0
    m_over_a, p_s = values["M"] / values["A"], values["p_s"]
    gains = (180.0, 180.0, 180.0)
    adapt, gamma = (3.9, 0.034, 9.0e4, 0.032), 8.8e-11  # the start of the adaptation-gain search
    consts = constants_fn(*gains, *adapt, gamma)

    def reference(t):
        w = 2 * math.pi
        return [0.02 * w ** k * math.sin(w * t + k * math.pi / 2) for k in range(4)]

    def rhs(t, x):
        out = law(x[0], x[1], x[2], *x[3:7], x[7], *reference(t), *consts)
        s = 1.0 if x[7] * out[0] >= 0 else -1.0
        f = math.sqrt(p_s - s * m_over_a * x[2])
        u = x[7] * out[0] / f
        return [x[1], x[2] + theta[0] * x[0] + theta[1] * x[1], b * f * u + theta[2] * x[1] + theta[3] * x[2],
                *out[4:8], out[8]]

    def run(start_theta, start_lambda, t_end=5.0):
        sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0, 0.0, *start_theta, start_lambda], method="LSODA", rtol=1e-10,
                        atol=1e-12, dense_output=True)
        assert sol.success
        times = np.linspace(0.0, t_end, 5001)
        V, z = [], []
        for t in times:
            x = sol.sol(t)
            out = law(x[0], x[1], x[2], *x[3:7], x[7], *reference(t), *consts)
            zs = out[1:4]
            V.append(0.5 * sum(zk * zk for zk in zs) + sum((th - xh) ** 2 / (2 * g) for th, xh, g in
                                                           zip(theta, x[3:7], adapt))
                     + b / (2 * gamma) * (1 / b - x[7]) ** 2)
            z.append(np.abs(zs))
        return times, np.array(V), np.array(z)

    uncertain_theta, uncertain_b = _uncertain_design()
    times, V, z = run(uncertain_theta, 1.0 / uncertain_b)
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    power = (np.array(gains) * z ** 2).sum(axis=1)
    assert power[times >= 4.0].mean() < 0.01 * power[times < 1.0].mean()
    times, V, z = run(theta, 1.0 / b)  # exact start
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert np.all(z[times >= 4.0].max(axis=0) < 1e-3 * z[:50].max(axis=0))


def _uncertain_design():
    from hydroservo.core import Instance
    c = Instance("BS1")
    c.start()
    return [c.get(f"theta_hat{j}") for j in range(1, 5)], 1.0 / c.get("lambda_hat")


def test_c_law_computes_the_same_numbers_as_its_proven_rendering():
    """The core's compiled law and the Python rendering (proven above) return the same floats, bit for bit."""
    laws.compiled_and_rendered_agree("bs1_law", cases=200)


def test_bs1_tracks_on_the_realistic_plant(fmu_dir):
    from hydrostudies.scenarios import Scenario, summary
    for reference, rms_limit in (("sine", 1e-3), ("step", 1.5e-3)):
        rec = Scenario("bs1", reference, fmu_dir=fmu_dir).run()
        result = summary(rec)
        assert result["rms_error"] < rms_limit
        assert np.all(np.abs(rec["i_v"]) <= 5e-3 + 1e-15)
        assert np.isfinite(rec["V"]).all()


def test_bs1_diverging_adaptation_is_an_error_naming_the_estimate():
    from cosim.participant import CoSimulationError
    from hydrostudies.scenarios import Scenario
    huge = {f"Gamma{j}": 1e3 * g for j, g in enumerate(BS1_ADAPT, start=1)}
    with pytest.raises(CoSimulationError) as err:
        Scenario("bs1", "sine", parameters={"BS1": huge}, engine="core").run()
    assert err.value.fmu == "BS1" and err.value.status == 3
    assert "diverged" in err.value.message or "theta_hat" in err.value.message


def test_derivation_agrees_with_the_printed_equations_of_section_3():
    """For BS1 the printed (27)-(35) and the derivation are the same functions (docs/derivation.md)."""
    import sympy as sp
    d = derivation.derive_bs1()
    printed = derivation.paper_bs1(d)
    for mine, theirs in zip(d.z + d.alpha_bar, printed["z"] + printed["alpha_bar"]):
        assert sp.expand(mine - theirs) == 0
    assert sp.expand(d.u - printed["u"]) == 0
    for mine, theirs in zip(d.theta_hat_dot, printed["theta_hat_dot"]):
        assert sp.expand(mine - theirs) == 0
    assert sp.expand(d.estimate_dots["lambda_hat"] - printed["lambda_hat_dot"]) == 0
