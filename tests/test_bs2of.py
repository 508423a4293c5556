"""BS2OF: the generated law proves its Lyapunov identity with the smooth branch of f; the observer's errors decay;
the controller meets its targets on the realistic plant."""
import math
import random

import mpmath as mp
import numpy as np
import pytest

import laws
import lyapunov
from fmus.controller.blocks import I_MAX
from fmus.controller.bs2 import BS2_SPOOL_SCALE
from hydroservo.core import Instance
from hydrostudies import criteria
from hydrostudies.scenarios import Scenario, spool_limit

# the derivation's tests share one worker (and one derivation, cached per process), derived when first needed
pytestmark = pytest.mark.xdist_group("derivations")


def _source() -> str:
    """The Python rendering of the generated bs2of_law (laws.source)."""
    return laws.source("bs2of_law")


THETA0, B0 = laws.design_parameters("BS2")
N_POINTS = 200
VARS = ["x1", "x2", "x3", "x4", "x5"] + [f"theta_hat{j}" for j in range(1, 7)] + ["b_hat", "lambda_hat"] + \
    [f"yr{k}" for k in range(6)] + ["delta", "delta_p"]


def random_point(rng: random.Random):
    mp.mp.dps = lyapunov.PRECISION
    u = lambda lo, hi: mp.mpf(rng.uniform(lo, hi))  # noqa: E731
    theta = [mp.mpf(t) * u(0.7, 1.3) for t in THETA0]
    scale = mp.mpf(BS2_SPOOL_SCALE)
    b = mp.mpf(B0) * u(0.7, 1.3)
    state = {"x1": u(-0.05, 0.05), "x2": u(-0.5, 0.5), "x3": u(-150, 150), "x4": scale * u(-4e-3, 4e-3),
             "x5": scale * u(-0.3, 0.3), "b_hat": b * u(0.6, 1.4), "lambda_hat": u(0.6, 1.4) / b,
             "delta": u(-10, 10), "delta_p": u(-3e3, 3e3), **{f"yr{k}": u(-1, 1) * 10 ** (k - 1.3) for k in range(6)}}
    for j, t in enumerate(theta):
        state[f"theta_hat{j + 1}"] = t * u(0.6, 1.4)
    gains = {**{f"L{k}": u(20, 400) for k in range(1, 6)}, **{f"Gamma{j}": mp.mpf(10) ** u(-3, 4) for j in range(1, 7)},
             "gamma": mp.mpf(10) ** u(-13, -9), "gamma_b": mp.mpf(10) ** u(3, 7)}
    p = u(6e6, 9e6)
    # the width of S from a fraction of the largest demanded f x4: the points span S from -1 to 1
    plant = {"theta": theta, "b": b, "p": p, "m_over_a": u(3e4, 5e4), "width": mp.sqrt(p) * scale * u(1e-5, 4e-3)}
    return state, gains, plant


def _defined(state, plant) -> bool:
    """Where the identity is checked: f's radicand at least 5 % of p on either branch of f."""
    return not plant["p"] - plant["m_over_a"] * abs(state["x3"]) < 0.05 * plant["p"]


def identity_residual(fns, state, gains, plant):
    constants_fn, law, branch = fns
    consts = constants_fn(*(gains[f"L{k}"] for k in range(1, 6)), *(gains[f"Gamma{j}"] for j in range(1, 7)),
                          gains["gamma"], gains["gamma_b"], plant["m_over_a"], plant["width"])

    def smooth_of(st):
        w = branch(*(st[k] for k in VARS), 0, 0, *consts)[0]
        return mp.tanh(st["lambda_hat"] * w / plant["width"])

    def f_of(st):
        return mp.sqrt(plant["p"] - smooth_of(st) * plant["m_over_a"] * st["x3"])

    if not _defined(state, plant):
        return None
    run = lambda st: law(*(st[k] for k in VARS), f_of(st), smooth_of(st), *consts)  # noqa: E731
    return lyapunov.valve_design_residual(run, state, gains, plant["theta"], plant["b"], f_of(state), delta=state["delta"],
                                          delta_p=state["delta_p"])


def _points(n, seed):
    """The first n random points where the identity is checked (each residual is computed once, by the test)."""
    rng = random.Random(seed)
    chosen = []
    while len(chosen) < n:
        p = random_point(rng)
        if _defined(p[0], p[2]):
            chosen.append(p)
    return chosen


def test_lyapunov_identity_holds_with_the_smooth_branch_at_random_points():
    fns = laws.load(_source(), "bs2of_law")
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
    chosen = _points(20, 32)  # a flipped sign breaks the identity almost everywhere
    mutants = [m for m in lyapunov.mutants(_source()) if not any(f"z{k}" in m[0] for k in range(1, 6))]
    assert len(mutants) >= 9  # u, six theta_hat rates, b_hat and lambda_hat rates
    for description, mutated in mutants:
        fns = laws.load(mutated, "bs2of_law")
        residuals = [identity_residual(fns, *p) for p in chosen]
        assert max(r for r in residuals if r is not None) > 1e-6, description


def test_c_law_computes_the_same_numbers_as_its_proven_rendering():
    """The core's compiled law and the Python rendering (proven above) return the same floats, bit for bit."""
    laws.compiled_and_rendered_agree("bs2of_law", cases=100)


# -- the observers ---------------------------------------------------------------------------------

def _expm_blocks(a: np.ndarray, n: int):
    """F and G of x+ = F x + G w over one sample of x' = A x + B w, w held: exp of the block matrix [[A, B], 0]."""
    from scipy.linalg import expm
    e = expm(a)
    return e[:n, :n], e[:n, n:]


def _ackermann(F: np.ndarray, roots) -> np.ndarray:
    """The current estimator's gains k: (I - k h) F with eigenvalues ``roots``, h = (1, 0, ...)."""
    n = len(F)
    o = np.array([np.linalg.matrix_power(F, j)[0] for j in range(1, n + 1)])
    alpha = np.poly(roots)  # highest power first
    a_of_f = sum(c * np.linalg.matrix_power(F, n - j) for j, c in enumerate(alpha))
    return a_of_f @ np.linalg.solve(o, np.eye(n)[-1])


def _design(c):
    T = c.get("T_s")
    th = [c.get(f"theta_hat{j}") for j in range(1, 7)]
    b_hat = c.get("lambda_hat") ** -1
    return T, th, b_hat


def _mechanics(c):
    T, th, _ = _design(c)
    a = np.zeros((4, 4))
    a[0, 1], a[1, 0], a[1, 1], a[1, 2], a[1, 3] = T, th[0] * T, th[1] * T, T, T
    return _expm_blocks(a, 3)


def _valve(c):
    T, th, b_hat = _design(c)
    c0 = b_hat * math.sqrt(c.get("p_s"))
    a = np.zeros((6, 6))
    a[0, 0], a[0, 1], a[0, 3], a[0, 5] = th[3] * T, c0 * T, T, T
    a[1, 2], a[2, 1], a[2, 2], a[2, 4] = T, th[4] * T, th[5] * T, T
    return _expm_blocks(a, 4), c0


@pytest.mark.parametrize("omega_o, T", [(1000.0, 1e-3), (300.0, 1e-3), (2000.0, 2e-4)])
def test_the_implemented_observer_of_the_mechanics_has_its_three_poles_at_exp_minus_omega_o_t(omega_o, T):
    """Black box: the free response of the core's estimates (no adaptation, no pressure), fitted by a third-order
    recurrence, has the characteristic roots of the error map e+ = (I - k h) F e, all at exp(-omega_o T)."""
    c = laws.current("BS2OF", parameters={"omega_o": omega_o, "T_s": T, "projection": 0.0})
    c.start()
    series = []
    for n in range(60):
        c.set("y_m", 1e-3 if n == 0 else 0.0)  # the first sample starts the estimate at 1 mm: an initial error
        c.set("p_L_m", 0.0)
        c.do_step(n * T, T)
        series.append((c.get("v_hat"), c.get("delta_hat")))
    rows, rhs = [], []
    for sig in np.array(series).T:
        sig = sig / np.abs(sig).max()
        for k in range(1, 25):
            rows.append(sig[k:k + 3])
            rhs.append(sig[k + 3])
    coefficients = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    roots = np.roots(np.concatenate(([1.0], -coefficients[::-1])))
    z0 = math.exp(-omega_o * T)
    assert np.allclose(roots, z0, atol=3e-3), (roots, z0)  # a triple root: its computation is ill-conditioned
    F, _ = _mechanics(c)
    k = _ackermann(F, [z0] * 3)
    assert np.allclose(np.linalg.eigvals((np.eye(3) - np.outer(k, [1, 0, 0])) @ F), z0, atol=1e-4)


def test_the_core_runs_those_observers_and_their_poles_are_where_the_parameters_put_them():
    """The core's estimates of velocity, disturbance, spool and unexplained flow, fed position and pressure records
    (no adaptation), are those of the observers written out here from their design; their error maps have the poles
    exp(-omega_o T) (three), exp(-omega_p T) (two) and exp(-omega_s T) (two)."""
    c = laws.current("BS2OF", parameters={**{f"Gamma{j}": 0.0 for j in range(1, 7)}, "gamma": 0.0, "gamma_b": 0.0,
                                          "projection": 0.0, "x_w": 0.1})
    c.start()
    T, th, b_hat = _design(c)
    (Fm, Gm), ((Fv, Gv), c0) = _mechanics(c), _valve(c)
    km = _ackermann(Fm, [math.exp(-c.get("omega_o") * T)] * 3)
    zp, zs = math.exp(-c.get("omega_p") * T), math.exp(-c.get("omega_s") * T)
    kv = _ackermann(Fv, [zp, zp, zs, zs])
    for F, k, roots in ((Fm, km, [math.exp(-c.get("omega_o") * T)] * 3), (Fv, kv, [zp, zp, zs, zs])):
        h = np.eye(len(F))[0]
        assert np.allclose(np.sort(np.abs(np.linalg.eigvals((np.eye(len(F)) - np.outer(k, h)) @ F))), np.sort(roots),
                           atol=1e-3)
    for j in range(3):  # a flipped sign in one gain of the mechanics' observer and its error grows
        mutated = km.copy()
        mutated[j] = -mutated[j]
        assert np.abs(np.linalg.eigvals((np.eye(3) - np.outer(mutated, [1, 0, 0])) @ Fm)).max() > 1.0
    m_over_a, scale = c.get("M") / c.get("A"), c.get("spool_scale")
    current_per_u = 1.0 / (scale * c.get("omega_v") ** 2 * c.get("K_v"))
    rng = np.random.default_rng(3)
    n_samples = 400
    ys = 0.01 * np.sin(2 * np.pi * 1.3 * T * np.arange(n_samples)) + 1e-6 * rng.standard_normal(n_samples)
    ps = 2e6 * np.cos(2 * np.pi * 0.7 * T * np.arange(n_samples)) + 5e3 * rng.standard_normal(n_samples)
    ours, mine = [], []
    m = v = None
    x3_prev = command = 0.0
    for n, (y, p) in enumerate(zip(ys, ps)):
        c.set("y_m", y)
        c.set("p_L_m", p)
        c.do_step(n * T, T)
        ours.append((c.get("v_hat"), c.get("delta_hat"), c.get("x_v_hat"), c.get("delta_p_hat")))
        if m is None:
            m, v = np.array([y, 0.0, 0.0]), np.array([p / m_over_a, 0.0, 0.0, 0.0])
        else:
            f = math.sqrt(c.get("p_s"))  # x_w = 0.1 m: the branch S is within 1e-4 of 0
            w3 = th[2] * m[1] + (b_hat * f - c0) * v[1]
            w5 = command / current_per_u
            predicted = Fv @ v + Gv @ np.array([w5, w3])
            v = predicted + kv * (p / m_over_a - predicted[0])
            predicted = Fm @ m + Gm[:, 0] * x3_prev
            m = predicted + km * (y - predicted[0])
        x3_prev, command = p / m_over_a, c.get("i_v")
        mine.append((m[1], m[2], v[1] / scale, v[3]))
    ours, mine = np.array(ours), np.array(mine)
    # the valve's within 3e-3 and 1e-2: the branch S (about 1e-4 here, not an output) moves f and the flow a
    # little, and delta_p_hat integrates that
    for j, tolerance in enumerate((1e-6, 1e-6, 3e-3, 1e-2)):
        assert np.abs(ours[:, j] - mine[:, j]).max() < tolerance * np.abs(mine[:, j]).max(), j


# -- on the realistic plant ------------------------------------------------------------------------

def _run(controller, reference, plant=None, scheme="gauss-seidel"):
    return Scenario(controller, reference, engine="core", scheme=scheme, parameters={"Plant": dict(plant or {})}).run()


def _mpa(rec):
    return criteria.run_criteria(criteria.Run(rec.time, rec["y_r"] - rec["y"], rec["x_v"], spool_limit(rec)), 0.0)["MPA"]


def test_the_spool_estimate_follows_the_plants_spool():
    """The spool estimate, the design's valve (faster and less damped than the plant's) corrected by the measured
    pressure, stays within a tenth of the spool's travel on the run."""
    rec = _run("bs2of", "step")
    travel = np.abs(rec["x_v"]).max()
    assert np.abs(rec["x_v_hat"] - rec["x_v"]).max() < 0.1 * travel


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
