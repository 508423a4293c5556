"""BS2OF: the generated law proves its Lyapunov identity with the smooth branch of f; the observer's errors decay;
the controller meets its targets on the realistic plant."""
import math
import random

import mpmath as mp
import numpy as np
import pytest
import sympy as sp

import laws
import lyapunov
from fmus.controller.blocks import I_MAX
from fmus.controller.bs2 import BS2_SPOOL_SCALE
from hydroservo.core import Instance
from hydrostudies import criteria
from hydrostudies.scenarios import Scenario, spool_limit

SOURCE = laws.source("bs2of_law")
THETA0, B0 = laws.design_parameters("BS2")
N_POINTS = 200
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
    return lyapunov.valve_design_residual(run, state, gains, plant["theta"], plant["b"], f_of(state), delta=state["delta"])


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


def test_c_law_computes_the_same_numbers_as_its_proven_rendering():
    """The core's compiled law and the Python rendering (proven above) return the same floats, bit for bit."""
    laws.compiled_and_rendered_agree("bs2of_law", cases=100)


# -- the observer --------------------------------------------------------------------------------

def _observer_gains():
    """The current estimator's gains that put its three error poles at z0, solved by sympy."""
    T, z0, z, k1, k2, k3 = sp.symbols("T z0 z k1 k2 k3")
    F = sp.Matrix([[1, T, T ** 2 / 2], [0, 1, T], [0, 0, 1]])
    H = sp.Matrix([[1, 0, 0]])
    K = sp.Matrix([k1, k2, k3])
    poly = sp.expand((z * sp.eye(3) - (sp.eye(3) - K * H) * F).det())
    target = sp.expand((z - z0) ** 3)
    solution = sp.solve([sp.Eq(poly.coeff(z, i), target.coeff(z, i)) for i in range(3)], [k1, k2, k3])
    return sp.lambdify((T, z0), [solution[k1], solution[k2], solution[k3]]), F, H


def _error_matrix(k, T):
    F = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
    return (np.eye(3) - np.outer(k, [1, 0, 0])) @ F


@pytest.mark.parametrize("omega_o, T", [(1000.0, 1e-3), (300.0, 1e-3), (2000.0, 2e-4)])
def test_observer_error_decays_with_its_three_poles_at_exp_minus_omega_o_t(omega_o, T):
    gains, _, _ = _observer_gains()
    z0 = math.exp(-omega_o * T)
    k = np.array(gains(T, z0), dtype=float)
    eigenvalues = np.linalg.eigvals(_error_matrix(k, T))
    assert np.allclose(eigenvalues, z0, atol=2e-4 * (1 + z0))  # a triple root: computed to ~ eps^(1/3)
    start = np.array([1e-3, 0.1, 10.0])
    e = start.copy()
    for _ in range(int(round(20.0 / (omega_o * T)))):  # twenty time constants 1/omega_o
        e = _error_matrix(k, T) @ e
    assert np.abs(e / start).max() < 1e-3
    for j in range(3):  # a flipped sign in one gain and the error grows
        mutated = k.copy()
        mutated[j] = -mutated[j]
        assert np.abs(np.linalg.eigvals(_error_matrix(mutated, T))).max() > 1.0


def test_the_core_runs_that_observer():
    """BS2OF's velocity and disturbance estimates, fed a position record, are those of the sympy-derived observer."""
    gains, _, _ = _observer_gains()
    c = Instance("BS2OF", parameters={**{f"Gamma{j}": 0.0 for j in range(1, 7)}, "gamma": 0.0, "gamma_b": 0.0})
    c.start()
    T, omega_o = c.get("T_s"), c.get("omega_o")
    k = np.array(gains(T, math.exp(-omega_o * T)), dtype=float)
    theta1, theta2 = c.get("theta_hat1"), c.get("theta_hat2")
    m_over_a = c.get("M") / c.get("A")
    rng = np.random.default_rng(3)
    ys = 0.01 * np.sin(2 * np.pi * 1.3 * T * np.arange(400)) + 1e-6 * rng.standard_normal(400)
    ps = 2e6 * np.cos(2 * np.pi * 0.7 * T * np.arange(400))
    ours, mine = [], []
    xi, accel = None, 0.0
    for n, (y, p) in enumerate(zip(ys, ps)):
        c.set("y_m", y)
        c.set("p_L_m", p)
        c.do_step(n * T, T)
        ours.append((c.get("v_hat"), c.get("delta_hat")))
        if xi is None:
            xi = np.array([y, 0.0, 0.0])
        else:
            a = accel + xi[2]
            predicted = np.array([xi[0] + T * xi[1] + 0.5 * T * T * a, xi[1] + T * a, xi[2]])
            xi = predicted + k * (y - predicted[0])
        accel = p / m_over_a + theta1 * xi[0] + theta2 * xi[1]
        mine.append((xi[1], xi[2]))
    assert np.allclose(np.array(ours), np.array(mine), rtol=1e-9, atol=1e-12)


# -- on the realistic plant ------------------------------------------------------------------------

def _run(controller, reference, plant=None, scheme="gauss-seidel"):
    return Scenario(controller, reference, engine="core", scheme=scheme, parameters={"Plant": dict(plant or {})}).run()


def _mpa(rec):
    return criteria.run_criteria(criteria.Run(rec.time, rec["y_r"] - rec["y"], rec["x_v"], spool_limit(rec)), 0.0)["MPA"]


def test_the_spool_estimate_is_the_plants_spool():
    """The valve model driven by the command reproduces the spool: its parameters are the plant's (section 5.1)."""
    rec = _run("bs2of", "step")
    assert np.abs(rec["x_v_hat"] - rec["x_v"]).max() < 1e-8
    assert np.abs(rec["v_v_hat"] - rec["v_v"]).max() < 1e-5
    assert np.abs(rec["x_v"]).max() > 1e-4


@pytest.mark.parametrize("reference", ["sine", "step"])
def test_mpa_is_within_one_and_a_half_of_bs2s_and_below_bs1s(reference):
    of, bs2, bs1 = (_mpa(_run(c, reference)) for c in ("bs2of", "bs2", "bs1"))
    assert of <= 1.5 * bs2 and of < bs1


@pytest.mark.parametrize("reference", ["sine", "step"])
def test_with_the_sensor_models_it_stays_below_bs2(reference):
    of, bs2 = (_mpa(_run(c, reference, {"sensors": 1})) for c in ("bs2of", "bs2"))
    assert of < bs2


def _hold_velocities(rec):
    """RMS piston velocity in the last second of each +-50 mm hold of the point-to-point reference."""
    t = rec.time
    out = []
    for end in (3.0, 7.0, 11.0, 15.0, 19.0):
        window = (t >= end - 1.0) & (t < end)
        out.append(float(np.sqrt(np.mean(rec["v"][window] ** 2))))
    return out


def test_no_limit_cycle_in_the_holds():
    ours, theirs = _hold_velocities(_run("bs2of", "step")), _hold_velocities(_run("bs2", "step"))
    assert max(ours) < 0.5e-3
    assert max(theirs) > 5e-3  # BS2 hunts there: the test tells the two apart


def test_at_half_supply_the_command_is_at_its_limit_less_than_one_percent_of_the_time():
    for reference in ("sine", "step"):
        rec = _run("bs2of", reference, {"p_s": 4e6})
        assert np.mean(np.abs(rec["i_v"]) >= I_MAX * (1 - 1e-9)) < 0.01
    assert np.mean(np.abs(_run("bs2", "step", {"p_s": 4e6})["i_v"]) >= I_MAX * (1 - 1e-9)) > 0.1


def test_in_jacobi_coupling_the_command_steps_stay_small():
    for reference in ("sine", "step"):
        rec = _run("bs2of", reference, scheme="jacobi")
        assert np.sqrt(np.mean(np.diff(rec["i_v"]) ** 2)) < 0.5e-3
    assert np.sqrt(np.mean(np.diff(_run("bs2", "step", scheme="jacobi")["i_v"]) ** 2)) > 1e-3


def test_no_spike_where_the_demanded_flow_changes_sign():
    """After the start, the largest sample-to-sample step of the command: BS2 jumps where its branch flips."""
    for reference in ("sine", "step"):
        ours, theirs = (np.abs(np.diff(_run(c, reference)["i_v"][200:])).max() for c in ("bs2of", "bs2"))
        assert ours < 0.2e-3 < 0.5e-3 < theirs
