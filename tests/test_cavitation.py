"""The aerated two-chamber plant: entrained air, air dissolution and the vapour-pressure floor.

The fluid model is re-implemented here in numpy, from docs/plant.md, to check the generated
equations; the aggressive inputs are those that took the constant-bulk-modulus plant to tens
of bar below zero absolute.
"""
import math

import numpy as np
import pytest

from fmus.plant import layout
from hydroservo.core import CoreError
from fmus.plant import HYDRAULICS, PLANT
from fmus.plant.equations import Equations, Plant
from hydrostudies.scenarios import Scenario
from test_plant import jacobian_error

AERATED, CONSTANT = HYDRAULICS.value("two_chamber_aerated"), HYDRAULICS.value("two_chamber")
Y, V, PA, PB, XV, VV, Z = range(layout.N_STATES)
DEFAULTS = {v.name: v.start for v in PLANT.variables if v.causality == "parameter"}


def mixture_volume(p, q=DEFAULTS):
    """v(p) of docs/plant.md and its derivative dv/dp, at gauge pressure p."""
    absolute = p + q["p_atm"]
    if p <= 0:
        theta, dtheta = 1.0, 0.0
    elif absolute < q["p_crit"]:
        theta, dtheta = (q["p_crit"] - absolute) / (q["p_crit"] - q["p_atm"]), -1.0 / (q["p_crit"] - q["p_atm"])
    else:
        theta, dtheta = 0.0, 0.0
    n, ratio = q["polytropic_index"], q["air_fraction"] / (1 - q["air_fraction"])
    partial = absolute - q["p_vap"]
    gas = ((q["p_atm"] - q["p_vap"]) / partial) ** (1 / n)
    dgas = -gas / (n * partial)
    liquid = math.exp(-p / q["beta"])
    return liquid + ratio * theta * gas, -liquid / q["beta"] + ratio * (dtheta * gas + theta * dgas)


def chamber_masses(s, q=DEFAULTS):
    """Masses of oil in A and B, in units of the liquid's density at atmospheric pressure."""
    v_a = q["V_t"] / 2 + q["A"] * s[Y]
    v_b = q["V_t"] / 2 - q["A"] * s[Y]
    return v_a / mixture_volume(s[PA], q)[0], v_b / mixture_volume(s[PB], q)[0]


def test_bulk_modulus_is_the_mixtures_and_beta_once_the_air_is_dissolved():
    eq = Equations({}, 1, AERATED, 1)
    for p in (-1.0e5 + 2e3, -0.9e5, -0.5e5, 0.0, 1e5, 5e5, 1e6, 2e6, 2.8e6, 2.9e6, 4e6, 8e6):
        out = eq.outputs([0, 0, p, p, 0, 0, 0])
        v, dv = mixture_volume(p)
        assert out["beta_A"] == pytest.approx(-v / dv, rel=1e-12)
        if p + DEFAULTS["p_atm"] >= DEFAULTS["p_crit"]:
            assert out["beta_A"] == DEFAULTS["beta"]
    # near the floor the oil is soft: at 1.1 kPa absolute the mixture gives way almost completely
    near_floor = eq.outputs([0, 0, DEFAULTS["p_vap"] + 100.0 - DEFAULTS["p_atm"], 0, 0, 0, 0])["beta_A"]
    assert near_floor < 1e-4 * DEFAULTS["beta"]
    constant = Equations({}, 1, CONSTANT, 1).outputs([0, 0, -0.5e5, 2e6, 0, 0, 0])
    assert constant["beta_A"] == constant["beta_B"] == DEFAULTS["beta"]


def test_chambers_conserve_mass_at_any_state():
    """d/dt (m_A + m_B) is the valve's mass flow in minus out: the leakage moves mass, creates none."""
    rng = np.random.default_rng(7)
    q = dict(DEFAULTS, c_L=1e-10)  # ten times Table 1's leakage, so that its term is large
    eq = Equations(q, 1, AERATED, 1)
    for _ in range(500):
        s = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-1, 1), rng.uniform(-1.0e5 + 1.5e3, 8e6),
                      rng.uniform(-1.0e5 + 1.5e3, 8e6), rng.uniform(-5e-3, 5e-3), 0.0, 0.0])
        ds = eq.rhs(s)
        out = eq.outputs(s)
        dm = 0.0
        for side, sign in ((PA, 1), (PB, -1)):
            volume = q["V_t"] / 2 + sign * q["A"] * s[Y]
            v, dv = mixture_volume(s[side], q)
            dm += sign * q["A"] * s[V] / v - volume * dv / v ** 2 * ds[side]
        valve = out["Q_A"] / mixture_volume(s[PA], q)[0] - out["Q_B"] / mixture_volume(s[PB], q)[0]
        scale = abs(out["Q_A"]) + abs(out["Q_B"]) + q["c_L"] * abs(s[PA] - s[PB]) + q["A"] * abs(s[V])
        assert dm == pytest.approx(valve, abs=1e-10 * scale)


def test_a_closed_valve_keeps_the_oils_mass_through_cavitation():
    """Load pulses on a closed valve pull one chamber to the floor and back; leakage moves oil across.

    The mass is kept to the integrator's accuracy: 1.6e-6 at rtol 1e-6, 3.2e-10 at rtol 1e-10.
    """
    q = dict(DEFAULTS, c_L=1e-10, rtol=1e-10)
    p = Plant(q)
    m0 = sum(chamber_masses(p.s, q))
    lowest, drift = math.inf, 0.0
    for k in range(1000):
        p.step(1e-3, 0.0, 3e4 if (k * 1e-3) % 0.2 < 0.1 else -3e4)
        assert p.s[XV] == 0.0
        lowest = min(lowest, p.s[PA], p.s[PB])
        drift = max(drift, abs(sum(chamber_masses(p.s, q)) / m0 - 1))
    assert lowest + DEFAULTS["p_atm"] < 0.1e5  # it did cavitate
    assert drift < 3e-9


def _rich_current(t):
    chirp = 3e-4 * math.sin(2 * math.pi * (2 + 4 * t) * t)
    phase = t % 1.0
    return chirp + (1e-3 if phase < 0.02 else (-1e-3 if 0.5 <= phase < 0.52 else 0.0))


AGGRESSIVE = {
    "current reversals of 0.1 A at 10 Hz": (lambda t: 0.1 if (10 * t) % 1 < 0.5 else -0.1, lambda t: 0.0, 2.0),
    "5 kN load pulses on a closed valve": (lambda t: 0.0, lambda t: 5e3 if t % 0.2 < 0.1 else -5e3, 2.0),
    "a chirp 20 times the test chirp with 5 kN pulses": (
        lambda t: 20 * _rich_current(t), lambda t: 5e3 if t % 1 < 0.05 else (-5e3 if 0.5 <= t % 1 < 0.55 else 0.0),
        5.0),
    "200 kN load pulses on a closed valve": (lambda t: 0.0, lambda t: 2e5 if t % 0.2 < 0.1 else -2e5, 0.6),
}


def _lowest_absolute_pressure(case, values, hydraulics):
    current, force, duration = AGGRESSIVE[case]
    p = Plant(values, hydraulics=hydraulics)
    lowest, h = math.inf, 1e-3
    for k in range(int(round(duration / h))):
        p.step(h, current(k * h), force(k * h))
        out = p.out
        assert all(math.isfinite(x) for x in out.values())
        lowest = min(lowest, out["p_A"], out["p_B"], p.s[PA], p.s[PB])
    return lowest + values.get("p_atm", DEFAULTS["p_atm"])


@pytest.mark.parametrize("case", AGGRESSIVE)
@pytest.mark.parametrize("values", [{}, {"rtol": 1e-3}, {"p_vap": 2e4, "air_fraction": 1e-6}],
                         ids=["default", "rtol=1e-3", "p_vap=20kPa, least air"])
def test_aggressive_inputs_never_take_a_chamber_below_the_vapour_pressure(case, values):
    floor = values.get("p_vap", DEFAULTS["p_vap"])
    assert _lowest_absolute_pressure(case, values, AERATED) >= floor


@pytest.mark.parametrize("case", list(AGGRESSIVE)[:3])
def test_without_the_air_the_same_inputs_pull_the_oil_below_zero_absolute(case):
    """two_chamber switches cavitation off: the constant bulk modulus lets the pressure go negative."""
    assert _lowest_absolute_pressure(case, {}, CONSTANT) < -5e5


def _run(controller, reference, hydraulics, **plant):
    rec = Scenario(controller, reference, engine="core",
                   parameters={"Plant": dict(plant, hydraulics=hydraulics)}).run()
    return rec["y"], min(rec["p_A"].min(), rec["p_B"].min()) + DEFAULTS["p_atm"]


@pytest.mark.parametrize("controller", ["pi", "bs2"])
def test_nominal_closed_loops_change_little_where_the_pressures_stay_high(controller):
    y_air, lowest = _run(controller, "sine", AERATED)
    y_constant, _ = _run(controller, "sine", CONSTANT)
    assert lowest > 20e5
    assert np.abs(y_air - y_constant).max() < 0.2e-3


def test_a_closed_loop_that_reaches_the_floor_is_held_above_it():
    """BS2 on half the supply pressure: constant beta goes to -9 bar absolute; aerated oil stops above p_vap."""
    y_air, lowest_air = _run("bs2", "step", AERATED, p_s=4e6)
    y_constant, lowest_constant = _run("bs2", "step", CONSTANT, p_s=4e6)
    assert lowest_constant < -5e5
    assert DEFAULTS["p_vap"] <= lowest_air < 2e5
    assert np.abs(y_air - y_constant).max() > 1e-3


@pytest.mark.parametrize("values, culprit", [({"p_vap": 2e5, "p_atm": 1e5}, "p_vap"),
                                             ({"p_crit": 1.5e5, "p_atm": 1.8e5}, "p_crit")])
def test_inconsistent_fluid_parameters_are_refused_by_name(values, culprit):
    with pytest.raises(CoreError, match=f"parameter {culprit} ="):
        Plant(values)


@pytest.mark.parametrize("friction, valve", [(0, 0), (1, 1)])
def test_jacobian_near_the_floor_and_in_the_dissolution_band(friction, valve):
    """The generated Jacobian against central differences where the bulk modulus changes fastest."""
    eq = Equations({}, friction, AERATED, valve)
    rng = np.random.default_rng(11)
    floor = DEFAULTS["p_vap"] - DEFAULTS["p_atm"]
    for _ in range(200):
        pressures = floor + 10 ** rng.uniform(2.5, 6.5, size=2)
        s = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.5, 0.5), *pressures, rng.uniform(-4e-3, 4e-3),
                      rng.uniform(-0.3, 0.3), rng.uniform(-3e-5, 3e-5)])
        step = lambda j, s: 1e-7 * (abs(s[j] - floor) if j in (PA, PB) else max(abs(s[j]), layout.STATE_SCALE[j]))  # noqa: E731
        assert jacobian_error(eq, s, rng.uniform(-4e-3, 4e-3), step) < 1e-5
