"""The plant's equations, Jacobian and integrator."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydroservo import parameters as P
from hydroservo import plant, plant_kernels as K

REALISTIC = (P.REALISTIC["friction"], P.REALISTIC["hydraulics"], P.REALISTIC["valve"])
ALL_MODES = [(f, h, v) for f in (0, 1) for h in (0, 1) for v in (0, 1)]


def random_state(rng, hydraulics):
    s = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.5, 0.5), rng.uniform(0.5e6, 7.5e6),
                  rng.uniform(0.5e6, 7.5e6), rng.uniform(-4e-3, 4e-3), rng.uniform(-0.3, 0.3),
                  rng.uniform(-3e-5, 3e-5)])
    if hydraulics == P.HYDRAULICS_LOAD_PRESSURE:
        s[plant.PA] = rng.uniform(-6e6, 6e6)
    return s


@pytest.mark.parametrize("modes", ALL_MODES)
def test_jacobian_matches_central_differences(plant_values, modes):
    pv = plant.parameter_vector(plant_values)
    rng = np.random.default_rng(3)
    jac, fp, fm = np.empty((7, 7)), np.empty(7), np.empty(7)
    for _ in range(100):
        s, i_v = random_state(rng, modes[1]), rng.uniform(-4e-3, 4e-3)
        K.jacobian(s, i_v, pv, *modes, jac)
        numeric = np.empty((7, 7))
        for j in range(7):
            d = 1e-7 * max(abs(s[j]), plant.STATE_SCALE[j])
            sp, sm = s.copy(), s.copy()
            sp[j] += d
            sm[j] -= d
            K.rhs(sp, i_v, 0.0, pv, *modes, fp)
            K.rhs(sm, i_v, 0.0, pv, *modes, fm)
            numeric[:, j] = (fp - fm) / (2 * d)
        row_scale = np.abs(numeric).max(axis=1, keepdims=True) + 1e-300
        assert np.max(np.abs(jac - numeric) / row_scale) < 1e-5


def test_two_chamber_model_reduces_to_load_pressure_model(plant_values):
    """With the piston centred and the chambers symmetric about p_s/2, dp_A/dt - dp_B/dt = dp_L/dt."""
    pv = plant.parameter_vector(plant_values)
    rng = np.random.default_rng(4)
    two, one = np.empty(7), np.empty(7)
    for _ in range(200):
        p_l = rng.uniform(-0.9, 0.9) * plant_values["p_s"]
        x_v, v = rng.uniform(-5e-3, 5e-3), rng.uniform(-1, 1)
        s2 = np.array([0.0, v, 0.5 * (plant_values["p_s"] + p_l), 0.5 * (plant_values["p_s"] - p_l), x_v, 0, 0])
        s1 = np.array([0.0, v, p_l, 0.0, x_v, 0, 0])
        K.rhs(s2, 0.0, 0.0, pv, 0, P.HYDRAULICS_TWO_CHAMBER, P.VALVE_SECOND_ORDER, two)
        K.rhs(s1, 0.0, 0.0, pv, 0, P.HYDRAULICS_LOAD_PRESSURE, P.VALVE_SECOND_ORDER, one)
        assert two[plant.PA] - two[plant.PB] == pytest.approx(one[plant.PA], rel=1e-9, abs=1e-3)
        assert two[plant.V] == pytest.approx(one[plant.V], rel=1e-12)


def test_signed_square_root_is_odd_monotone_and_c1():
    dp_lam = 1e4
    assert K.signed_sqrt(-4e6, dp_lam) == -K.signed_sqrt(4e6, dp_lam) == -2000.0
    assert K.signed_sqrt(0.0, dp_lam) == 0.0
    grid = np.linspace(-3 * dp_lam, 3 * dp_lam, 60001)
    values = np.array([K.signed_sqrt(x, dp_lam) for x in grid])
    assert np.all(np.diff(values) > 0)
    for edge in (dp_lam, -dp_lam):
        h = math.copysign(1e-6 * dp_lam, edge)
        assert K.signed_sqrt(edge - h, dp_lam) == pytest.approx(K.signed_sqrt(edge + h, dp_lam), rel=1e-5)
        slope_inside = (K.signed_sqrt(edge, dp_lam) - K.signed_sqrt(edge - h, dp_lam)) / h
        slope_outside = (K.signed_sqrt(edge + h, dp_lam) - K.signed_sqrt(edge, dp_lam)) / h
        assert slope_inside == pytest.approx(0.5 / math.sqrt(dp_lam), rel=1e-4)
        assert slope_outside == pytest.approx(slope_inside, rel=1e-4)


def test_flow_reverses_without_nan_when_the_load_pumps_against_supply(plant_values):
    """A large external force pushes chamber A above supply while the valve is open: Q_A turns negative."""
    p = plant.Plant(dict(plant_values), *REALISTIC)
    p_a, q_a = [], []
    for _ in range(300):
        assert p.step(1e-3, 2e-3, f_ext=-12000.0) == plant.OK
        assert np.all(np.isfinite(p.out))
        p_a.append(p.out[5])
        q_a.append(p.out[8])
    assert max(p_a) > plant_values["p_s"]
    assert min(q_a) < 0.0


def _rich_current(t):
    """A chirp (2 Hz rising by 4 Hz/s) plus 20 ms current pulses, all within the spool limits."""
    chirp = 3e-4 * math.sin(2 * math.pi * (2 + 4 * t) * t)
    phase = t % 1.0
    pulse = 1e-3 if phase < 0.02 else (-1e-3 if 0.5 <= phase < 0.52 else 0.0)
    return chirp + pulse


def _reference_run(values, modes, currents, h):
    pv = plant.parameter_vector(values)
    s = plant.initial_state(values, modes[1])
    states = [s.copy()]
    for i_v in currents:
        def f(t, x, i_v=i_v):
            out = np.empty(7)
            K.rhs(x, i_v, 0.0, pv, *modes, out)
            return out

        def jac(t, x, i_v=i_v):
            out = np.empty((7, 7))
            K.jacobian(x, i_v, pv, *modes, out)
            return out
        sol = solve_ivp(f, (0.0, h), s, method="LSODA", jac=jac, rtol=1e-10, atol=plant.STATE_SCALE * 1e-10)
        assert sol.success
        s = sol.y[:, -1].copy()
        states.append(s)
    return np.array(states)


def test_five_second_open_loop_matches_tight_scipy_reference(plant_values):
    """Default tolerance: position within 1e-8 m, pressures within 1e-3 bar of LSODA at rtol 1e-10."""
    h = 1e-3
    currents = [_rich_current(k * h) for k in range(5000)]
    assert max(abs(i) for i in currents) * plant_values["K_v"] < plant_values["x_v_max"]
    reference = _reference_run(plant_values, REALISTIC, currents, h)
    p = plant.Plant(dict(plant_values), *REALISTIC)
    states = [p.s.copy()]
    for i_v in currents:
        assert p.step(h, i_v) == plant.OK
        states.append(p.s.copy())
    err = np.abs(np.array(states) - reference).max(axis=0)
    assert np.ptp(reference[:, plant.Y]) > 5e-3  # the run moves the piston
    assert err[plant.Y] < 1e-8
    assert max(err[plant.PA], err[plant.PB]) < 1e-3 * P.BAR
    p_l_err = np.abs((np.array(states)[:, plant.PA] - np.array(states)[:, plant.PB])
                     - (reference[:, plant.PA] - reference[:, plant.PB])).max()
    assert p_l_err < 1e-3 * P.BAR


@pytest.mark.parametrize("step", [1e-5, 1e-4, 1e-3, 1e-2, 0.1, 0.5])
def test_any_communication_step_size_gives_the_same_trajectory(plant_values, step):
    """0.5 s at constant current, stepped in communication steps from 10 us to the whole run."""
    p = plant.Plant(dict(plant_values), *REALISTIC)
    for _ in range(int(round(0.5 / step))):
        assert p.step(step, 1e-3) == plant.OK
    reference = _reference_run(plant_values, REALISTIC, [1e-3], 0.5)[-1]
    assert abs(p.s[plant.Y] - reference[plant.Y]) < 1e-8
    assert abs(p.s[plant.PA] - reference[plant.PA]) < 1e-3 * P.BAR


def test_stiff_fast_motion_is_integrated_cheaply(plant_values):
    """Full spool opening drives the piston at over 1 m/s, where the LuGre bristles are stiffest."""
    p = plant.Plant(dict(plant_values), *REALISTIC)
    v_max = 0.0
    for _ in range(30):
        assert p.step(1e-3, 5e-3) == plant.OK
        v_max = max(v_max, abs(p.s[plant.V]))
    assert v_max > 1.0
    assert p.steps < 30 * 40  # an explicit method would need thousands of steps per millisecond


def test_spool_stays_within_its_limit_and_reaches_it(plant_values):
    for damping in (1.0, 0.3):
        p = plant.Plant(dict(plant_values, D=damping), *REALISTIC)
        opening = []
        for k in range(200):
            p.step(1e-3, 20e-3 if k < 100 else -20e-3)
            opening.append(p.out[3])
        assert max(np.abs(opening)) <= plant_values["x_v_max"] * (1 + 1e-12)
        assert max(opening) > 0.999 * plant_values["x_v_max"]
        assert min(opening) < -0.999 * plant_values["x_v_max"]
    p = plant.Plant(dict(plant_values), P.FRICTION_LUGRE, P.HYDRAULICS_TWO_CHAMBER, P.VALVE_PROPORTIONAL)
    p.step(1e-3, 0.02)
    assert p.out[3] == plant_values["x_v_max"]
    p.step(1e-3, 0.002)
    assert p.out[3] == pytest.approx(0.002 * plant_values["K_v"])


@pytest.mark.parametrize("modes", ALL_MODES)
def test_every_model_variant_runs(plant_values, modes):
    p = plant.Plant(dict(plant_values), *modes)
    for k in range(500):
        assert p.step(1e-3, 3e-4 * math.sin(2 * math.pi * 2 * k * 1e-3)) == plant.OK
    assert np.all(np.isfinite(p.out))
    assert 1e-4 < np.ptp([p.out[0]]) + abs(p.out[0]) < 0.2


def test_end_of_stroke_is_reported(plant_values):
    p = plant.Plant(dict(plant_values, V_t=2e-5), *REALISTIC)
    statuses = {p.step(1e-3, 3e-3) for _ in range(300)}
    assert plant.END_OF_STROKE in statuses


def test_bad_tolerance_is_named(plant_values):
    with pytest.raises(P.ParameterError, match="rtol"):
        plant.Plant(dict(plant_values), *REALISTIC, rtol=0.0)
    with pytest.raises(P.ParameterError, match="friction"):
        plant.Plant(dict(plant_values), 7, 1, 1)
