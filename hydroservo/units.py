"""Units: the SI units of every variable, their base-unit exponents, and the units users read.

Everything inside the project is SI.  The paper prints Table 1 in hydraulic
units (bar, mm, mm², cm³); the factors below convert at that boundary, and
the display units below show values the same way to users of the FMUs (an
FMI tool shows ``display = factor * value``).
"""
from __future__ import annotations

#: Conversion factors from the paper's hydraulic units to SI.
BAR = 1e5  # Pa
MM = 1e-3  # m
MM2 = 1e-6  # m²
CM3 = 1e-6  # m³

#: SI base-unit exponents (kg, m, s, A, rad) of every unit the models use.
BASE_UNITS = {
    "1": {}, "s": {"s": 1}, "Hz": {"s": -1}, "kg": {"kg": 1}, "A": {"A": 1},
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "m/s3": {"m": 1, "s": -3},
    "m/s4": {"m": 1, "s": -4}, "m/s5": {"m": 1, "s": -5}, "m.s": {"m": 1, "s": 1},
    "m2": {"m": 2}, "m3": {"m": 3}, "m3/s": {"m": 3, "s": -1}, "kg/m3": {"kg": 1, "m": -3},
    "Pa": {"kg": 1, "m": -1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2}, "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1}, "m3/(s.Pa)": {"kg": -1, "m": 4, "s": 1}, "m/A": {"m": 1, "A": -1},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "1/s": {"s": -1}, "1/s2": {"s": -2}, "1/s3": {"s": -3},
    "A/m": {"A": 1, "m": -1}, "A/(m.s)": {"A": 1, "m": -1, "s": -1}, "1/m": {"m": -1},
    "1/Pa": {"kg": -1, "m": 1, "s": 2}, "Pa/s": {"kg": 1, "m": -1, "s": -3},
}
#: Units with a fractional exponent (the orifice coefficient b of the backstepping design has
#: Pa^-1/2): declared by name only, since FMI base units take integer exponents.
NAMED_ONLY = {"s3.A.Pa^0.5/m", "s3.Pa^0.5/m", "m/(s3.Pa^0.5)"}

#: Display units: SI unit -> (display unit, factor), display value = factor * SI value.
DISPLAY_UNITS = {
    "m": ("mm", 1e3),
    "m/s": ("mm/s", 1e3),
    "m/s2": ("mm/s2", 1e3),
    "Pa": ("bar", 1.0 / BAR),
    "A": ("mA", 1e3),
    "m3/s": ("L/min", 6e4),
    "m2": ("mm2", 1.0 / MM2),
    "m3": ("cm3", 1.0 / CM3),
    "m3/(s.Pa)": ("cm3/(s.bar)", BAR / CM3),
    "N/m": ("N/mm", MM),
    "m/A": ("mm/mA", 1.0),
    "A/m": ("mA/mm", 1.0),
    "A/(m.s)": ("mA/(mm.s)", 1.0),
    "1/Pa": ("1/bar", BAR),
    "Pa/s": ("bar/s", 1.0 / BAR),
}


def is_known(unit: str) -> bool:
    """Whether ``unit`` has a definition (base exponents or a name).

    Returns
    -------
    bool
    """
    return unit in BASE_UNITS or unit in NAMED_ONLY
