"""Units: the SI units of every variable, their base-unit exponents, and the units users read.

Everything inside the project is SI.  The paper prints Table 1 in hydraulic
units (bar, mm, mm², cm³); the factors below convert at that boundary, and
the display units below show values the same way to users of the FMUs (an
FMI tool shows ``display = factor * value``).
"""
from __future__ import annotations

import re

#: Conversion factors from the paper's hydraulic units to SI.
BAR = 1e5  # Pa
MM = 1e-3  # m
MM2 = 1e-6  # m²
CM3 = 1e-6  # m³

#: The atoms a unit is written with, as SI base-unit exponents (kg, m, s, A, rad).  A unit is a product of
#: atoms with integer or ``^`` powers, ``.`` between factors, ``/`` before a divisor, parentheses to group:
#: ``m3/(s.Pa)``, ``A.s/m``, ``1/s2``, ``s3.Pa^0.5/m``.  No prefixes but kg's: SI inside.
ATOMS = {
    "1": {}, "kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "rad": {"rad": 1},
    "Hz": {"s": -1}, "N": {"kg": 1, "m": 1, "s": -2}, "Pa": {"kg": 1, "m": -1, "s": -2},
}
#: The order FMI lists base units in.
ORDER = ("kg", "m", "s", "A", "rad")
#: Units declared by a model's folder beyond what the atoms compose (:func:`declare`): name -> exponents.
DECLARED: dict[str, dict] = {}
_TOKEN = re.compile(r"\s*(?:(?P<atom>kg|rad|Pa|Hz|N|A|m|s|1)(?:\^(?P<power>-?\d+(?:\.\d+)?)|(?P<digits>\d+))?"
                    r"|(?P<op>[./()]))")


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


def base_exponents(unit: str) -> dict | None:
    """The SI base-unit exponents of ``unit``, in FMI's order, or None if it is not one.

    Composed from :data:`ATOMS` (``"A.s/m"`` -> ``{"s": 1, "A": 1, "m": -1}`` in the order kg, m, s, A,
    rad), or as :func:`declare` gave it.  Exponents are ints where whole (a square root of a pascal is 0.5).

    Returns
    -------
    dict or None
    """
    if unit in DECLARED:
        return dict(DECLARED[unit])
    tokens, at = [], 0
    while at < len(unit):
        m = _TOKEN.match(unit, at)
        if m is None or m.end() == at:
            return None
        tokens.append(m)
        at = m.end()
    position = 0

    def product(stop: str | None) -> dict | None:
        nonlocal position
        total, sign, expect_factor = {}, 1, True
        while position < len(tokens):
            m = tokens[position]
            if stop is not None and m["op"] == stop and not expect_factor:
                return total
            if m["op"] in (".", "/"):
                if expect_factor:
                    return None
                sign, expect_factor = (1 if m["op"] == "." else -1), True
                position += 1
                continue
            if not expect_factor:
                return None
            if m["op"] == "(":
                position += 1
                inner = product(")")
                if inner is None or position >= len(tokens):
                    return None
                position += 1  # the ")"
                factor = inner
            elif m["atom"]:
                power = float(m["power"]) if m["power"] else int(m["digits"]) if m["digits"] else 1
                factor = {k: e * power for k, e in ATOMS[m["atom"]].items()}
                position += 1
            else:
                return None
            for k, e in factor.items():
                total[k] = total.get(k, 0) + sign * e
            sign, expect_factor = 1, False
        return None if expect_factor or stop is not None else total

    total = product(None)
    if total is None:
        return None
    return {k: (int(total[k]) if float(total[k]).is_integer() else total[k]) for k in ORDER if total.get(k, 0) != 0}


def fmi_base_units(unit: str) -> dict | None:
    """The exponents of ``unit`` that FMI's BaseUnit can carry (integers), or None (not a unit, or a fractional
    power: such a unit is declared by its name only).

    Returns
    -------
    dict or None
    """
    exponents = base_exponents(unit)
    if exponents is None or any(not isinstance(e, int) for e in exponents.values()):
        return None
    return exponents


def declare(unit: str, exponents: dict, display: tuple[str, float] | None = None) -> None:
    """Declare a unit the atoms do not compose (from a model's folder), with its display unit if it has one.

    Parameters
    ----------
    exponents : dict
        Base-unit exponents over kg, m, s, A, rad.
    display : (str, float), optional
        The unit users read and its factor (display value = factor * SI value).
    """
    unknown = set(exponents) - set(ORDER)
    if unknown:
        raise ValueError(f"unit {unit}: base units {sorted(unknown)} are not among {ORDER}")
    composed = base_exponents(unit) if unit not in DECLARED else None
    if composed is not None and composed != {k: exponents[k] for k in ORDER if exponents.get(k)}:
        raise ValueError(f"unit {unit}: composes to {composed}, not {exponents}")
    DECLARED[unit] = {k: exponents[k] for k in ORDER if exponents.get(k)}
    if display is not None:
        DISPLAY_UNITS[unit] = display


def is_known(unit: str) -> bool:
    """Whether ``unit`` has a definition (composed from the atoms, or declared).

    Returns
    -------
    bool
    """
    return base_exponents(unit) is not None
