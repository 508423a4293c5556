"""The plant's equations (generated), Jacobian and integrator, through the core."""
import math

import numpy as np
import pytest
from scipy.integrate import odeint

from fmus.plant import binding, layout
from hydroservo.core import CoreError
from fmus.plant import REALISTIC, VALVE
from fmus.plant.equations import Equations, Plant
from hydroservo.units import BAR

MODES = (REALISTIC["friction"], REALISTIC["hydraulics"], REALISTIC["valve"])
Y, V, PA, PB, XV, VV, Z = range(layout.N_STATES)


def random_state(rng, hydraulics):
    s = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.5, 0.5), rng.uniform(0.5e6, 7.5e6),
                  rng.uniform(0.5e6, 7.5e6), rng.uniform(-4e-3, 4e-3), rng.uniform(-0.3, 0.3),
                  rng.uniform(-3e-5, 3e-5)])
    if hydraulics == 0:
        s[PA] = rng.uniform(-6e6, 6e6)
    return s


def jacobian_error(eq, s, i_v, step=None) -> float:
    """The generated Jacobian against central differences: the largest difference relative to its row."""
    jac = eq.jacobian(s, i_v)
    numeric = np.empty((7, 7))
    for j in range(7):
        d = step(j, s) if step else 1e-7 * max(abs(s[j]), layout.STATE_SCALE[j])
        sp, sm = s.copy(), s.copy()
        sp[j] += d
        sm[j] -= d
        numeric[:, j] = (eq.rhs(sp, i_v) - eq.rhs(sm, i_v)) / (2 * d)
    row_scale = np.abs(numeric).max(axis=1, keepdims=True) + 1e-300
    return float(np.max(np.abs(jac - numeric) / row_scale))


@pytest.mark.parametrize("modes", layout.VARIANTS)
def test_jacobian_matches_central_differences(plant_values, modes):
    eq = Equations(plant_values, *modes)
    rng = np.random.default_rng(3)
    for _ in range(100):
        s, i_v = random_state(rng, modes[1]), rng.uniform(-4e-3, 4e-3)
        assert jacobian_error(eq, s, i_v) < 1e-5


@pytest.mark.parametrize("modes", layout.VARIANTS)
def test_the_valve_leads_the_integrators_block_triangular_solve(plant_values, modes):
    """RODAS decomposes its matrix block by block in the generated order: the leading states' derivatives must
    not move with any other state (central differences of the right-hand side, in every variant), and they
    do drive the others (else the order would buy nothing)."""
    from fmus.plant.generate import solve_order
    order, n_lead = solve_order()
    assert order == ("x_v", "v_v", "y", "v", "p_A", "p_B", "z") and n_lead == 2
    lead = [layout.INDEX[name] for name in order[:n_lead]]
    rest = [layout.INDEX[name] for name in order[n_lead:]]
    eq = Equations(plant_values, *modes)
    rng = np.random.default_rng(5)
    coupled = 0.0
    for _ in range(50):
        s, i_v = random_state(rng, modes[1]), rng.uniform(-4e-3, 4e-3)
        for j in range(7):
            d = 1e-4 * max(abs(s[j]), layout.STATE_SCALE[j])
            sp, sm = s.copy(), s.copy()
            sp[j] += d
            sm[j] -= d
            change = (eq.rhs(sp, i_v) - eq.rhs(sm, i_v)) / (2 * d) * layout.STATE_SCALE[j]
            if j in rest:
                assert np.all(change[lead] == 0.0), (layout.STATES[j], change[lead])
            else:
                coupled = max(coupled, float(np.max(np.abs(change[rest]) / np.array(layout.STATE_SCALE)[rest])))
    # the spool drives the chambers, at a rate of 1/s or more in the states' scales (a proportional valve's
    # opening is the current's, and its states stay still)
    assert coupled > 1.0 or modes[2] != VALVE.value("second_order")


def test_two_chamber_model_reduces_to_load_pressure_model(plant_values):
    """With the piston centred and the chambers symmetric about p_s/2, dp_A/dt - dp_B/dt = dp_L/dt."""
    two, one = Equations(plant_values, 0, 1, 1), Equations(plant_values, 0, 0, 1)
    rng = np.random.default_rng(4)
    for _ in range(200):
        p_l = rng.uniform(-0.9, 0.9) * plant_values["p_s"]
        x_v, v = rng.uniform(-5e-3, 5e-3), rng.uniform(-1, 1)
        d2 = two.rhs([0.0, v, 0.5 * (plant_values["p_s"] + p_l), 0.5 * (plant_values["p_s"] - p_l), x_v, 0, 0])
        d1 = one.rhs([0.0, v, p_l, 0.0, x_v, 0, 0])
        assert d2[PA] - d2[PB] == pytest.approx(d1[PA], rel=1e-9, abs=1e-3)
        assert d2[V] == pytest.approx(d1[V], rel=1e-12)


def test_signed_square_root_is_odd_monotone_and_c1():
    dp_lam = 1e4
    assert binding.signed_sqrt(-4e6, dp_lam) == -binding.signed_sqrt(4e6, dp_lam) == -2000.0
    assert binding.signed_sqrt(0.0, dp_lam) == 0.0
    grid = np.linspace(-3 * dp_lam, 3 * dp_lam, 60001)
    values = np.array([binding.signed_sqrt(x, dp_lam) for x in grid])
    assert np.all(np.diff(values) > 0)
    for edge in (dp_lam, -dp_lam):
        h = math.copysign(1e-6 * dp_lam, edge)
        assert binding.signed_sqrt(edge - h, dp_lam) == pytest.approx(binding.signed_sqrt(edge + h, dp_lam), rel=1e-5)
        slope_inside = (binding.signed_sqrt(edge, dp_lam) - binding.signed_sqrt(edge - h, dp_lam)) / h
        slope_outside = (binding.signed_sqrt(edge + h, dp_lam) - binding.signed_sqrt(edge, dp_lam)) / h
        assert slope_inside == pytest.approx(0.5 / math.sqrt(dp_lam), rel=1e-4)
        assert slope_outside == pytest.approx(slope_inside, rel=1e-4)


def test_flow_reverses_without_nan_when_the_load_pumps_against_supply(plant_values):
    """A large external force pushes chamber A above supply while the valve is open: Q_A turns negative."""
    p = Plant()
    p_a, q_a = [], []
    for _ in range(300):
        p.step(1e-3, 2e-3, f_ext=-12000.0)
        out = p.out
        assert all(np.isfinite(list(out.values())))
        p_a.append(out["p_A"])
        q_a.append(out["Q_A"])
    assert max(p_a) > plant_values["p_s"]
    assert min(q_a) < 0.0


def _rich_current(t):
    """A chirp (2 Hz rising by 4 Hz/s) plus 20 ms current pulses, all within the spool limits."""
    chirp = 3e-4 * math.sin(2 * math.pi * (2 + 4 * t) * t)
    phase = t % 1.0
    pulse = 1e-3 if phase < 0.02 else (-1e-3 if 0.5 <= phase < 0.52 else 0.0)
    return chirp + pulse


def _reference_run(values, modes, currents, h):
    """The states at every communication point, by LSODA (ODEPACK's, through odeint: its stepping in Fortran,
    1.7x faster here than solve_ivp's LSODA, which steps from Python) at rtol 1e-10, a call per step."""
    eq = Equations(values, *modes)
    s = Plant(values, *modes).s
    states = [s.copy()]
    atol = np.array(layout.STATE_SCALE) * 1e-10
    for i_v in currents:
        out, info = odeint(lambda x, t: eq.rhs(x, i_v), s, [0.0, h], Dfun=lambda x, t: eq.jacobian(x, i_v),
                           rtol=1e-10, atol=atol, mxstep=100000, full_output=True)
        assert info["message"] == "Integration successful.", info["message"]
        s = out[-1].copy()
        states.append(s)
    return np.array(states)


def test_three_second_open_loop_matches_tight_scipy_reference(plant_values):
    """Default tolerance: position within 1e-8 m, pressures within 1e-3 bar of LSODA at rtol 1e-10."""
    h = 1e-3
    currents = [_rich_current(k * h) for k in range(3000)]
    assert max(abs(i) for i in currents) * plant_values["K_v"] < plant_values["x_v_max"]
    reference = _reference_run(plant_values, MODES, currents, h)
    p = Plant()
    states = [p.s]
    for i_v in currents:
        p.step(h, i_v)
        states.append(p.s)
    states = np.array(states)
    err = np.abs(states - reference).max(axis=0)
    assert np.ptp(reference[:, Y]) > 5e-3  # the run moves the piston
    assert err[Y] < 1e-8
    assert max(err[PA], err[PB]) < 1e-3 * BAR
    p_l_err = np.abs((states[:, PA] - states[:, PB]) - (reference[:, PA] - reference[:, PB])).max()
    assert p_l_err < 1e-3 * BAR


@pytest.mark.parametrize("step", [1e-5, 1e-4, 1e-3, 1e-2, 0.1, 0.5])
def test_any_communication_step_size_gives_the_same_trajectory(plant_values, step):
    """0.5 s at constant current, stepped in communication steps from 10 us to the whole run."""
    p = Plant()
    for _ in range(int(round(0.5 / step))):
        p.step(step, 1e-3)
    reference = _reference_run(plant_values, MODES, [1e-3], 0.5)[-1]
    assert abs(p.s[Y] - reference[Y]) < 1e-8
    assert abs(p.s[PA] - reference[PA]) < 1e-3 * BAR


def test_stiff_fast_motion_is_integrated_cheaply():
    """Full spool opening drives the piston at over 1 m/s, where the LuGre bristles are stiffest."""
    p = Plant()
    v_max = 0.0
    for _ in range(30):
        p.step(1e-3, 5e-3)
        v_max = max(v_max, abs(p.s[V]))
    assert v_max > 1.0
    assert p.steps < 30 * 40  # an explicit method would need thousands of steps per millisecond


def test_spool_stays_within_its_limit_and_reaches_it(plant_values):
    for damping in (1.0, 0.3):
        p = Plant({"D": damping})
        opening = []
        for k in range(200):
            p.step(1e-3, 20e-3 if k < 100 else -20e-3)
            opening.append(p.out["x_v"])
        assert max(np.abs(opening)) <= plant_values["x_v_max"] * (1 + 1e-12)
        assert max(opening) > 0.999 * plant_values["x_v_max"]
        assert min(opening) < -0.999 * plant_values["x_v_max"]
    p = Plant(valve=0)
    p.step(1e-3, 0.02)
    assert p.out["x_v"] == plant_values["x_v_max"]
    p.step(1e-3, 0.002)
    assert p.out["x_v"] == pytest.approx(0.002 * plant_values["K_v"])


@pytest.mark.parametrize("modes", layout.VARIANTS)
def test_every_model_variant_runs(modes):
    p = Plant({}, *modes)
    ys = []
    for k in range(500):
        p.step(1e-3, 3e-4 * math.sin(2 * math.pi * 2 * k * 1e-3))
        ys.append(p.out["y"])
    assert all(np.isfinite(list(p.out.values())))
    assert 1e-4 < np.ptp(ys) < 0.2  # it moves, and stays within the stroke


def test_end_of_stroke_is_reported():
    p = Plant({"V_t": 2e-5})
    with pytest.raises(CoreError, match="end of the stroke"):
        for _ in range(300):
            p.step(1e-3, 3e-3)


def test_bad_tolerance_and_model_codes_are_named():
    with pytest.raises(CoreError, match="rtol"):
        Plant({"rtol": 0.0})
    with pytest.raises(CoreError, match="friction = 7 is not one of 0 = linear, 1 = lugre"):
        Plant({}, 7, 1, 1)


@pytest.mark.parametrize("variant", range(len(layout.VARIANTS)))
def test_the_constants_hoisted_from_the_equations_depend_on_the_parameters_alone_and_give_them_back(variant):
    """The generated functions take what depends on the parameters alone from k[], computed once at initialisation
    (fmus/plant/generate.py): each constant is a function of the parameters (and of the constants before it), and
    putting the constants back gives the variant's equations, term for term."""
    from fmus.plant import generate, model
    rhs_h, jac_h, out_h, constants = generate._hoisted(variant)
    _, rhs, outputs = generate._variants()[variant]
    back = {}
    for symbol, definition in constants:
        assert definition.free_symbols <= set(generate.PARAMETERS) | set(back), symbol
        back[symbol] = definition.xreplace(back)
    assert not any(model.REAL[u] in back[c].free_symbols for c in back for u in model.INPUTS)
    equations = [rhs[s] for s in layout.STATES]
    jacobian = [e for row in model.jacobian(rhs) for e in row] + equations
    named = [outputs[o.name] for o in generate.PLANT.of("output") if o.name in outputs]
    for hoisted, original in ((rhs_h, equations), (jac_h, jacobian), (out_h, named)):
        assert len(hoisted) == len(original)
        assert [e.xreplace(back) for e in hoisted] == original
    assert len(constants) <= generate.n_constants()


def test_the_equations_exp_is_within_an_ulp_and_libm_s_where_it_calls_libm():
    """hs_exp: the Taylor polynomial for |x| <= 2^-5 (the oil's exp(-p/beta)), +0 below -746, libm's exp between."""
    import mpmath
    rng = np.random.default_rng(11)
    small = np.concatenate([rng.uniform(-2 ** -5, 2 ** -5, 20000), rng.uniform(-1e-3, 1e-3, 5000),
                            [0.0, -0.0, 2 ** -5, -2 ** -5, 1e-300, -1e-300, 5e-324]])
    worst = 0.0
    with mpmath.workdps(40):
        for x in small:
            exact = mpmath.exp(mpmath.mpf(float(x)))
            got = binding.exp(float(x))
            worst = max(worst, float(abs(mpmath.mpf(got) - exact) / np.spacing(got)))
    assert worst <= 0.6, worst  # libm's own exp is within 0.51 ulp
    beyond = np.concatenate([rng.uniform(2 ** -5, 700, 2000), -rng.uniform(2 ** -5, 745.9, 2000),
                             [np.nextafter(2 ** -5, 1), np.nextafter(-2 ** -5, -1), -745.9]])
    assert all(binding.exp(float(x)) == math.exp(x) for x in beyond)
    assert all(binding.exp(x) == 0.0 and math.copysign(1, binding.exp(x)) == 1 for x in (-746.5, -1e4, -1e300))
    assert math.isnan(binding.exp(math.nan)) and binding.exp(-math.inf) == 0.0 and binding.exp(math.inf) == math.inf
