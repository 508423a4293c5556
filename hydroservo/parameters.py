"""Parameters of the hydraulic-mechanical system, in SI units.

Table 1 of the paper is printed in "hydraulic units" (bar, mm, mm², cm³).
Everything inside this package is SI; the paper's values enter only through
:data:`TABLE_1_HYDRAULIC` and the conversion factors below, and the tests
check the converted model against the paper's equations (2) to (4).

Units assumed for Table 1's entries that carry none:

* ``c_L = 1``: cm³/(s·bar), the only reading under which eq. (3) is
  dimensionally consistent (its leakage term is (4β/V_t)·c_L·p_L with β in
  bar and V_t in cm³), i.e. 1e-11 m³/(s·Pa).
* ``sigma_2 = 500``: N·s/m; it is added to d (N·s/m) in eqs. (2) and (13).
* ``F_c = 100``, ``F_s = 200``: N.  ``v_s = 0.001``: m/s (y is in m).
* ``sigma_1 = 108``: N·s/m.
* ``sigma_0 = 5880``: N/mm, i.e. 5.88e6 N/m.  Read as N/m, the bristles
  would deflect up to F_s/σ0 = 34 mm before sliding, so the friction would be
  a soft spring over the whole working range and show neither the Stribeck
  nor the Coulomb effect that section 5.1 says the realistic model has; in
  N/mm the pre-sliding range is 34 µm, the usual order for LuGre bristles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: Conversion factors from the paper's hydraulic units to SI.
BAR = 1e5  # Pa
MM = 1e-3  # m
MM2 = 1e-6  # m²
CM3 = 1e-6  # m³
L_PER_MIN = 1e-3 / 60.0  # m³/s

#: Table 1 exactly as printed (hydraulic units), plus the spool limit of §5.1.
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
    """Table 1 converted to SI units, keyed by parameter name."""
    return {name: value * TO_SI[unit] for name, (value, unit) in TABLE_1_HYDRAULIC.items()}


class ParameterError(ValueError):
    """A parameter or signal has a value that is not physical.

    ``name`` is the culprit, so that FMU wrappers and the command line can
    name it in their messages.
    """

    def __init__(self, name: str, message: str):
        super().__init__(f"{name}: {message}")
        self.name = name


@dataclass(frozen=True)
class Parameter:
    """One named, documented, SI-valued parameter.

    ``check`` is the admissible range: ``"positive"`` (> 0),
    ``"nonnegative"`` (>= 0) or ``"finite"``.
    """

    name: str
    default: float
    unit: str
    description: str
    check: str = "positive"

    def validate(self, value: float) -> float:
        """Return ``value`` as float, or raise :class:`ParameterError`."""
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(self.name, f"{value} is not a finite number ({self.description})")
        if self.check == "positive" and not value > 0.0:
            raise ParameterError(self.name, f"{value} {self.unit} is not physical: must be > 0 ({self.description})")
        if self.check == "nonnegative" and not value >= 0.0:
            raise ParameterError(self.name, f"{value} {self.unit} is not physical: must be >= 0 ({self.description})")
        return value


_T1 = table_1_si()

#: The plant's physical parameters, in the order of the parameter vector that
#: :mod:`hydroservo.plant` integrates with.
PLANT_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("M", _T1["M"], "kg", "moving mass (piston, rod and load)"),
    Parameter("k", _T1["k"], "N/m", "stiffness of the load spring", "nonnegative"),
    Parameter("d", _T1["d"], "N.s/m", "viscous damping of the load", "nonnegative"),
    Parameter("A", _T1["A"], "m2", "piston area (both sides)"),
    Parameter("beta", _T1["beta"], "Pa", "effective bulk modulus of the oil"),
    Parameter("rho", _T1["rho"], "kg/m3", "oil density"),
    Parameter("V_t", _T1["V_t"], "m3", "total volume of both cylinder chambers and lines"),
    Parameter("C_d", _T1["C_d"], "1", "discharge coefficient of the valve orifices"),
    Parameter("w", _T1["w"], "m", "area gradient (port width) of the valve"),
    Parameter("p_s", _T1["p_s"], "Pa", "supply pressure"),
    Parameter("p_T", 0.0, "Pa", "tank pressure", "nonnegative"),
    Parameter("c_L", _T1["c_L"], "m3/(s.Pa)", "internal leakage coefficient across the piston", "nonnegative"),
    Parameter("K_v", _T1["K_v"], "m/A", "static gain from valve current to spool position"),
    Parameter("omega_v", _T1["omega_v"], "rad/s", "natural frequency of the valve spool"),
    Parameter("D", _T1["D"], "1", "damping ratio of the valve spool"),
    Parameter("x_v_max", _T1["x_v_max"], "m", "spool position limit (valve saturation)"),
    Parameter("sigma_0", _T1["sigma_0"], "N/m", "LuGre bristle stiffness"),
    Parameter("sigma_1", _T1["sigma_1"], "N.s/m", "LuGre bristle damping", "nonnegative"),
    Parameter("sigma_2", _T1["sigma_2"], "N.s/m", "viscous friction coefficient", "nonnegative"),
    Parameter("F_c", _T1["F_c"], "N", "Coulomb friction force"),
    Parameter("F_s", _T1["F_s"], "N", "static (stiction) friction force"),
    Parameter("v_s", _T1["v_s"], "m/s", "Stribeck velocity"),
    Parameter("dp_lam", 1e4, "Pa",
              "pressure drop below which the orifice flow turns laminar (regularises the square root)",
              "nonnegative"),
)

#: Initial state of the plant.
PLANT_INITIAL: tuple[Parameter, ...] = (
    Parameter("y0", 0.0, "m", "initial piston position", "finite"),
    Parameter("v0", 0.0, "m/s", "initial piston velocity", "finite"),
    Parameter("p_L0", 0.0, "Pa", "initial load pressure (chambers symmetric about the mean of supply and tank)",
              "finite"),
)

#: Fidelity choices: integer codes of the plant model variants.
FRICTION_LINEAR, FRICTION_LUGRE = 0, 1
HYDRAULICS_LOAD_PRESSURE, HYDRAULICS_TWO_CHAMBER = 0, 1
VALVE_PROPORTIONAL, VALVE_SECOND_ORDER = 0, 1
MODEL_CHOICES = {
    "friction": {"linear": FRICTION_LINEAR, "lugre": FRICTION_LUGRE},
    "hydraulics": {"load_pressure": HYDRAULICS_LOAD_PRESSURE, "two_chamber": HYDRAULICS_TWO_CHAMBER},
    "valve": {"proportional": VALVE_PROPORTIONAL, "second_order": VALVE_SECOND_ORDER},
}
#: The realistic plant of section 5.1 is the default.
REALISTIC = {"friction": FRICTION_LUGRE, "hydraulics": HYDRAULICS_TWO_CHAMBER, "valve": VALVE_SECOND_ORDER}
#: The design model of eqs. (2)-(4).
DESIGN = {"friction": FRICTION_LINEAR, "hydraulics": HYDRAULICS_LOAD_PRESSURE, "valve": VALVE_SECOND_ORDER}

#: Factors of section 5.1: the controllers' model parameter = factor × true value.
UNCERTAINTY_FACTORS = {
    "M": 0.9, "A": 1.1, "k": 0.8, "d": 0.8, "C_d": 0.9, "w": 1.1,
    "V_t": 0.8, "beta": 0.8, "rho": 0.9, "p_s": 0.9,
}


def default_plant_parameters() -> dict[str, float]:
    """Table 1 (plus tank pressure and orifice regularisation) in SI units."""
    return {p.name: p.default for p in PLANT_PARAMETERS}


def controller_model_parameters(uncertain: bool = True) -> dict[str, float]:
    """The model parameters a controller is designed with.

    With ``uncertain`` (the default, as in section 5.1) every parameter listed in
    :data:`UNCERTAINTY_FACTORS` is off by its factor; otherwise the true values.
    """
    values = default_plant_parameters()
    if uncertain:
        for name, factor in UNCERTAINTY_FACTORS.items():
            values[name] *= factor
    return values


def validate_plant(values: dict[str, float]) -> None:
    """Raise :class:`ParameterError` naming the first non-physical plant parameter.

    Beyond the sign of each parameter this checks the relations between them:
    a tank pressure below supply, an initial load pressure within the supply
    range, and an initial piston position that leaves both chambers a volume.
    """
    for p in PLANT_PARAMETERS + PLANT_INITIAL:
        p.validate(values[p.name])
    if values["p_T"] >= values["p_s"]:
        raise ParameterError("p_T", f"tank pressure {values['p_T']} Pa must be below the supply pressure "
                                    f"p_s = {values['p_s']} Pa")
    if abs(values["p_L0"]) > values["p_s"] - values["p_T"]:
        raise ParameterError("p_L0", f"initial load pressure {values['p_L0']} Pa is beyond supply "
                                     f"(|p_L0| must not exceed p_s - p_T = {values['p_s'] - values['p_T']} Pa)")
    stroke = values["V_t"] / (2.0 * values["A"])
    if abs(values["y0"]) >= stroke:
        raise ParameterError("y0", f"initial position {values['y0']} m leaves a chamber without volume "
                                   f"(|y0| must be below V_t/(2A) = {stroke:.4g} m)")
