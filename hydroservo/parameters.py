"""Table 1 of the paper, its conversion to SI, and the uncertain design model of section 5.1.

Table 1 is printed in "hydraulic units" (bar, mm, mm², cm³).  Everything
inside the project is SI; the paper's values enter only through
:data:`TABLE_1_HYDRAULIC` and the factors of :mod:`hydroservo.units`, and the
tests check the converted model against the paper's equations (2) to (4).

Units assumed for Table 1's entries that carry none (reasons in docs/plant.md):

* ``c_L = 1``: cm³/(s·bar), the only reading under which eq. (3) is
  dimensionally consistent, i.e. 1e-11 m³/(s·Pa).
* ``sigma_2 = 500``: N·s/m; it is added to d (N·s/m) in eqs. (2) and (13).
* ``F_c = 100``, ``F_s = 200``: N.  ``v_s = 0.001``: m/s (y is in m).
* ``sigma_1 = 108``: N·s/m.
* ``sigma_0 = 5880``: N/mm, i.e. 5.88e6 N/m (read as N/m the bristles would
  deflect 34 mm before sliding, leaving neither Stribeck nor Coulomb effect).
"""
from __future__ import annotations

from .units import BAR, CM3, MM, MM2

#: Table 1 exactly as printed (hydraulic units), plus the spool limit of section 5.1.
TABLE_1_HYDRAULIC = {
    "M": (41.0, "kg"),
    "K_v": (1.0, "m/A"),
    "k": (65000.0, "N/m"),
    "d": (500.0, "N s/m"),
    "A": (946.0, "mm2"),
    "beta": (12665.0, "bar"),
    "rho": (900.0, "kg/m3"),
    "V_t": (782.0, "cm3"),
    "C_d": (0.65, "1"),
    "w": (7.0, "mm"),
    "p_s": (80.0, "bar"),
    "c_L": (1.0, "cm3/(s bar)"),
    "sigma_0": (5880.0, "N/mm"),
    "sigma_1": (108.0, "N s/m"),
    "sigma_2": (500.0, "N s/m"),
    "F_c": (100.0, "N"),
    "F_s": (200.0, "N"),
    "v_s": (0.001, "m/s"),
    "omega_v": (100.0, "rad/s"),
    "D": (1.0, "1"),
    "x_v_max": (5.0, "mm"),
}

#: Factor that turns a value in the unit named by TABLE_1_HYDRAULIC into SI.
TO_SI = {
    "kg": 1.0, "m/A": 1.0, "N/m": 1.0, "N s/m": 1.0, "mm2": MM2, "bar": BAR,
    "kg/m3": 1.0, "cm3": CM3, "1": 1.0, "mm": MM, "cm3/(s bar)": CM3 / BAR,
    "N/mm": 1.0 / MM, "N": 1.0, "m/s": 1.0, "rad/s": 1.0,
}


def table_1_si() -> dict[str, float]:
    """Table 1 converted to SI units, keyed by parameter name.

    Returns
    -------
    dict
        Parameter name -> SI value.
    """
    return {name: value * TO_SI[unit] for name, (value, unit) in TABLE_1_HYDRAULIC.items()}


#: Factors of section 5.1: the controllers' model parameter = factor × true value.
UNCERTAINTY_FACTORS = {
    "M": 0.9, "A": 1.1, "k": 0.8, "d": 0.8, "C_d": 0.9, "w": 1.1,
    "V_t": 0.8, "beta": 0.8, "rho": 0.9, "p_s": 0.9,
}
