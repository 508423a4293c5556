"""BS1: the generated law proves its Lyapunov identity, drives z to zero, and runs as an FMU."""
import math
import random

import mpmath as mp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import lyapunov
from hydroservo import backstepping as B
from hydroservo import derive
from hydroservo import parameters as P

SOURCE = derive.bs1_source()
THETA0, B0 = B.design_parameters(P.default_plant_parameters())
N_POINTS = 1000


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
    constants_fn, law = fns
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


def laws(source):
    return lyapunov.load(source, "bs1_law_constants"), lyapunov.load(source, "bs1_law")


def test_lyapunov_identity_holds_at_1000_random_points():
    law = laws(SOURCE)
    residuals = lyapunov.residuals_at_valid_points(
        lambda *p: identity_residual(law, *p), random_point, random.Random(11), N_POINTS)
    assert max(residuals) < 1e-9


def test_a_flipped_sign_breaks_the_identity():
    rng = random.Random(12)
    points = []
    while len(points) < 20:
        p = random_point(rng)
        if identity_residual(laws(SOURCE), *p) is not None:
            points.append(p)
    mutants = list(lyapunov.mutants(SOURCE))
    assert len(mutants) >= 6
    for description, source in mutants:
        if "z1" in description or "z2" in description or "z3" in description:
            continue  # the coordinates themselves, not the law
        law = laws(source)
        residuals = [identity_residual(law, *p) for p in points]
        # the identity test's tolerance is 1e-9; a flipped sign misses it by three orders of magnitude or more
        assert max(r for r in residuals if r is not None) > 1e-6, description


def test_generated_code_is_reproduced_by_the_derivation():
    assert (derive.HERE / "bs1_law.py").read_text() == SOURCE


def closed_loop(model_values, t_end=5.0):
    """Design model with Table 1's values as plant, the continuous law of BS1."""
    from hydroservo.bs1_law import bs1_law
    from hydroservo.reference import Sine
    values = P.default_plant_parameters()
    theta, b = B.design_parameters(values)
    # the start of the adaptation-gain search (docs/derivation.md): quick adaptation on the matched model
    c = B.BS1Controller(model_values, adapt=(3.9, 0.034, 9.0e4, 0.032), gamma=8.8e-11)
    m_over_a, p_s = values["M"] / values["A"], values["p_s"]
    ref = Sine(0.02, 1.0)

    def law(t, x):
        out = bs1_law(x[0], x[1], x[2], *x[3:7], x[7], *ref(t)[:4], *c.constants)
        s = 1.0 if x[7] * out[0] >= 0 else -1.0
        return out, math.sqrt(p_s - s * m_over_a * x[2])

    def rhs(t, x):
        out, f = law(t, x)
        u = x[7] * out[0] / f
        return [x[1], x[2] + theta[0] * x[0] + theta[1] * x[1], b * f * u + theta[2] * x[1] + theta[3] * x[2],
                *out[4:8], out[8]]

    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0, 0.0, *c.theta_hat, c.lambda_hat], method="LSODA", rtol=1e-10,
                    atol=1e-12, dense_output=True)
    assert sol.success
    times = np.linspace(0.0, t_end, 5001)
    V, z = [], []
    for t in times:
        x = sol.sol(t)
        out, _ = law(t, x)
        c.z, c.theta_hat, c.lambda_hat = out[1:4], list(x[3:7]), x[7]
        V.append(c.lyapunov())
        z.append(out[1:4])
    return times, np.array(V), np.abs(np.array(z)), np.array(c.gains)


def test_continuous_closed_loop_with_uncertain_start_decreases_v_and_the_tracking_error():
    times, V, z, gains = closed_loop(P.controller_model_parameters())
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    power = (gains * z ** 2).sum(axis=1)
    assert power[times >= 4.0].mean() < 0.01 * power[times < 1.0].mean()


def test_continuous_closed_loop_with_exact_start_drives_z_to_zero():
    times, V, z, _ = closed_loop(P.default_plant_parameters())
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert np.all(z[times >= 4.0].max(axis=0) < 1e-3 * z[:50].max(axis=0))


def test_bs1_fmu_tracks_on_the_realistic_plant(fmu_dir):
    from cosim.scenarios import Scenario, summary
    for reference, rms_limit in (("sine", 1e-3), ("step", 1.5e-3)):
        rec = Scenario("bs1", reference, t_end=20.0, fmu_dir=fmu_dir).run()
        result = summary(rec)
        assert result["rms_error"] < rms_limit
        assert np.all(np.abs(rec["i_v"]) <= 5e-3 + 1e-15)
        assert np.isfinite(rec["V"]).all()


def test_bs1_diverging_adaptation_is_an_error(fmu_dir):
    from cosim.master import CoSimulationError
    from cosim.scenarios import Scenario
    huge = {f"Gamma{j}": 1e3 * g for j, g in enumerate(B.BS1_ADAPT, start=1)}
    with pytest.raises(CoSimulationError) as err:
        Scenario("bs1", "sine", t_end=20.0, fmu_dir=fmu_dir, parameters={"BS1": huge}).run()
    assert err.value.fmu == "BS1" and err.value.status == 3 and "diverged" in err.value.message


def test_derivation_agrees_with_the_printed_equations_of_section_3():
    """For BS1 the printed (27)-(35) and the derivation are the same functions (docs/derivation.md)."""
    import sympy as sp
    d = derive.derive_bs1()
    printed = derive.paper_bs1(d)
    for mine, theirs in zip(d.z + d.alpha_bar, printed["z"] + printed["alpha_bar"]):
        assert sp.expand(mine - theirs) == 0
    assert sp.expand(d.u - printed["u"]) == 0
    for mine, theirs in zip(d.theta_hat_dot, printed["theta_hat_dot"]):
        assert sp.expand(mine - theirs) == 0
    assert sp.expand(d.estimate_dots["lambda_hat"] - printed["lambda_hat_dot"]) == 0
