"""Table 1 in SI, the checks on plant parameters, and the SI model against the paper's eqs. (2)-(4)."""
import math

import numpy as np
import pytest

from fmus.plant import layout
from fmus import plant as P
from hydroservo.parameters import TABLE_1_HYDRAULIC, UNCERTAINTY_FACTORS, table_1_si
from hydroservo.core import CoreError, Instance
from fmus.plant import DESIGN, PLANT
from fmus.plant.equations import Equations
from hydroservo.units import BAR, MM


def test_table_1_conversion_to_si():
    si = table_1_si()
    assert si["A"] == pytest.approx(946e-6, rel=1e-15)
    assert si["beta"] == pytest.approx(1.2665e9, rel=1e-15)
    assert si["V_t"] == pytest.approx(782e-6, rel=1e-15)
    assert si["w"] == pytest.approx(7e-3, rel=1e-15)
    assert si["p_s"] == pytest.approx(8e6, rel=1e-15)
    assert si["x_v_max"] == pytest.approx(5e-3, rel=1e-15)
    assert si["c_L"] == pytest.approx(1e-11, rel=1e-15)  # 1 cm3/(s bar)
    assert si["sigma_0"] == pytest.approx(5.88e6, rel=1e-15)  # 5880 N/mm
    assert P.default_plant_parameters()["M"] == 41.0
    # the Plant's defaults are Table 1, converted
    for name, value in si.items():
        assert PLANT.variable(name).start == value


def _paper_rhs(y, v, p_l_bar, x_v_mm, v_v_mm, u, t1):
    """Right-hand sides of eqs. (2), (3) (with the sign of eq. 12) and (4) in hydraulic units."""
    m, k, d, sigma = t1["M"][0], t1["k"][0], t1["d"][0], t1["sigma_2"][0]
    area, beta, v_t = t1["A"][0], t1["beta"][0], t1["V_t"][0]
    c_d, w, p, c_l, k_v = t1["C_d"][0], t1["w"][0], t1["p_s"][0], t1["c_L"][0], t1["K_v"][0]
    rho, omega, damp = t1["rho"][0], t1["omega_v"][0], t1["D"][0]
    acc = -k / m * y - (d + sigma) / m * v + area / (10 * m) * p_l_bar                                  # (2)
    dp = (-4 * beta * area / v_t * v - 4 * beta / v_t * c_l * p_l_bar
          + 400 * math.sqrt(10) * beta * c_d * w * k_v / v_t * math.sqrt(1 / rho)
          * math.sqrt(p - math.copysign(1.0, x_v_mm) * p_l_bar) * x_v_mm)                                # (3), (12)
    acc_v = -omega ** 2 * (2 * damp / omega * v_v_mm + x_v_mm) + k_v * u                                # (4)
    return acc, dp, acc_v


def test_si_load_pressure_model_reproduces_paper_equations(plant_values):
    """At random states the core's SI design model equals eqs. (2)-(4) converted from hydraulic units.

    Eq. (4) as printed has static gain K_v / omega_v^2; the plant's valve has
    the static gain K_v of Table 1, i.e. the paper's u is omega_v^2 times the
    current (docs/plant.md).  The orifice is compared without its laminar
    regularisation (dp_lam = 0), and eq. (3) with the sign(x_v) of eq. (12).
    """
    values = dict(plant_values, dp_lam=0.0)
    eq = Equations(values, DESIGN["friction"], DESIGN["hydraulics"], DESIGN["valve"])
    rng = np.random.default_rng(2)
    for _ in range(500):
        y, v = rng.uniform(-0.1, 0.1), rng.uniform(-1, 1)
        p_l = rng.uniform(-0.95, 0.95) * values["p_s"]
        x_v = rng.uniform(-4.9e-3, 4.9e-3)
        v_v = rng.uniform(-0.5, 0.5)
        i_v = rng.uniform(-5e-3, 5e-3)
        out = eq.rhs([y, v, p_l, 0.0, x_v, v_v, 0.0], i_v)
        acc, dp_bar, acc_v_mm = _paper_rhs(y, v, p_l / BAR, x_v / MM, v_v / MM, values["omega_v"] ** 2 * i_v / MM,
                                           TABLE_1_HYDRAULIC)
        assert out[layout.INDEX["v"]] == pytest.approx(acc, rel=1e-12, abs=1e-12)
        assert out[layout.INDEX["p_A"]] / BAR == pytest.approx(dp_bar, rel=1e-12, abs=1e-9)
        assert out[layout.INDEX["v_v"]] / MM == pytest.approx(acc_v_mm, rel=1e-12, abs=1e-9)


def _refused(parameters, when="set"):
    plant = Instance("Plant")
    plant.instantiate()
    plant.setup_experiment(0.0)
    plant.enter_initialization_mode()
    with pytest.raises(CoreError) as err:
        for name, value in parameters.items():
            plant.set(name, value)
        plant.exit_initialization_mode()
    return str(err.value)


@pytest.mark.parametrize("name, value", [("M", 0.0), ("M", -41.0), ("beta", 0.0), ("beta", -1e9), ("beta", 1e30),
                                         ("p_s", 1e30), ("V_t", 0.0), ("rho", -900.0), ("x_v_max", -5e-3),
                                         ("M", math.nan), ("k", -1.0), ("F_c", 0.0), ("F_c", 1e30),
                                         ("v_s", math.inf)])
def test_non_physical_parameter_is_named(name, value):
    message = _refused({name: value})
    assert f"parameter {name} = " in message and ("range" in message or "finite" in message)


@pytest.mark.parametrize("changes, culprit", [({"p_L0": 9e6}, "p_L0"), ({"p_T": 9e6}, "p_T"),
                                              ({"y0": 0.5}, "y0")])
def test_inconsistent_parameters_are_named(changes, culprit):
    assert f"parameter {culprit} = " in _refused(changes)


def test_uncertain_controller_model():
    true, star = P.default_plant_parameters(), P.controller_model_parameters()
    for name, factor in UNCERTAINTY_FACTORS.items():
        assert star[name] == pytest.approx(factor * true[name])
    assert star["sigma_2"] == true["sigma_2"]
