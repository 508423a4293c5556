"""The Plant: the hydraulic-mechanical system of the paper, declared once (its variables, ranges, modes).

This folder holds everything that is the Plant's own: this declaration, its
symbolic model (:mod:`.model`, from which ``python -m fmus.generate`` writes
``plant_equations.c``), its state layout (:mod:`.layout`), its C file
(``plant.c``, integrated by the core's RODAS) and the Python view of its
equations (:mod:`.equations`).

Ranges are physical: what a hydraulic servo of this kind can have, wide
enough for any study of the system, narrow enough that nothing outside them
reaches the integrator.  docs/plant.md gives the reasons where they are not
obvious.
"""
from __future__ import annotations

import math
import json
from pathlib import Path

from hydroservo.parameters import UNCERTAINTY_FACTORS, table_1_si
from hydroservo.spec import Enumeration, Exchange, ModelSpec, Variable, enumeration, integer, real

HERE = Path(__file__).resolve().parent

_T1 = table_1_si()

FRICTION = Enumeration("FrictionModel", "friction model of the cylinder",
                       (("linear", "viscous friction sigma_2 v (eq. 1)"),
                        ("lugre", "LuGre: bristles with Stribeck and Coulomb effects, plus sigma_2 v")))
HYDRAULICS = Enumeration("HydraulicsModel", "hydraulics of the cylinder",
                         (("load_pressure", "one load pressure p_L (eq. 3)"),
                          ("two_chamber", "two compressible chambers with internal leakage, constant bulk modulus"),
                          ("two_chamber_aerated",
                           "two chambers of oil with entrained air that dissolves with pressure (mixture bulk "
                           "modulus of the Simscape isothermal liquid); cavitates, never below the vapour pressure")))
VALVE = Enumeration("ValveModel", "servo-valve spool dynamics",
                    (("proportional", "x_v = K_v i_v"),
                     ("second_order", "second order (eq. 4 with static gain K_v)")))
SENSORS = Enumeration("SensorModel", "what the Plant's measurement outputs (*_m) are",
                      (("ideal", "the physical values"),
                       ("modelled", "a first-order lag, position quantisation and seeded pressure noise")))
#: Physical parameters of the plant (and of the controllers' design models): name -> (default,
#: unit, range, description).  One range per physical quantity, used wherever it is a parameter.
PHYSICAL = {
    "M": (_T1["M"], "kg", (0.1, 1e4), "moving mass (piston, rod and load)"),
    "k": (_T1["k"], "N/m", (0.0, 1e8), "stiffness of the load spring"),
    "d": (_T1["d"], "N.s/m", (0.0, 1e6), "viscous damping of the load"),
    "A": (_T1["A"], "m2", (1e-6, 0.1), "piston area (both sides)"),
    "beta": (_T1["beta"], "Pa", (1e7, 1e10), "effective bulk modulus of the oil"),
    "rho": (_T1["rho"], "kg/m3", (500.0, 2000.0), "oil density"),
    "V_t": (_T1["V_t"], "m3", (1e-6, 1.0), "total volume of both cylinder chambers and lines"),
    "C_d": (_T1["C_d"], "1", (0.1, 1.0), "discharge coefficient of the valve orifices"),
    "w": (_T1["w"], "m", (1e-4, 0.1), "area gradient (port width) of the valve"),
    "p_s": (_T1["p_s"], "Pa", (1e5, 1e8), "supply pressure (gauge)"),
    "p_T": (0.0, "Pa", (0.0, 1e7), "tank pressure (gauge; 0 is a reservoir vented to the atmosphere)"),
    "c_L": (_T1["c_L"], "m3/(s.Pa)", (0.0, 1e-8), "internal leakage coefficient across the piston"),
    "K_v": (_T1["K_v"], "m/A", (1e-3, 1e3), "static gain from valve current to spool position"),
    "omega_v": (_T1["omega_v"], "rad/s", (1.0, 1e5), "natural frequency of the valve spool"),
    "D": (_T1["D"], "1", (0.01, 10.0), "damping ratio of the valve spool"),
    "x_v_max": (_T1["x_v_max"], "m", (1e-5, 0.1), "spool position limit (valve saturation)"),
    "sigma_0": (_T1["sigma_0"], "N/m", (1e2, 1e10), "LuGre bristle stiffness"),
    "sigma_1": (_T1["sigma_1"], "N.s/m", (0.0, 1e6), "LuGre bristle damping"),
    "sigma_2": (_T1["sigma_2"], "N.s/m", (0.0, 1e6), "viscous friction coefficient"),
    "F_c": (_T1["F_c"], "N", (1e-3, 1e6), "Coulomb friction force"),
    "F_s": (_T1["F_s"], "N", (1e-3, 1e6), "static (stiction) friction force"),
    "v_s": (_T1["v_s"], "m/s", (1e-6, 10.0), "Stribeck velocity"),
}


def physical(name: str, description: str | None = None, start: float | None = None):
    """The parameter ``name`` of :data:`PHYSICAL` as a variable (another description or start if given).

    Returns
    -------
    hydroservo.spec.Variable
    """
    default, unit, (lo, hi), text = PHYSICAL[name]
    return real(name, "parameter", unit, description or text, default if start is None else start, lo, hi)


#: The Plant's physical outputs (the sensors' outputs <name>_m follow F_fric, before the flows).
_PHYSICAL_OUTPUTS = (
    real("y", "output", "m", "piston (load) position", None, -10.0, 10.0),
    real("v", "output", "m/s", "piston velocity", None, -1e3, 1e3),
    real("p_L", "output", "Pa", "load pressure p_A - p_B", None, -1e9, 1e9),
    real("x_v", "output", "m", "valve spool opening (limited to +-x_v_max)", None, -0.1, 0.1),
    real("v_v", "output", "m/s", "valve spool velocity (0 for the proportional valve)", None, -1e3, 1e3),
    real("p_A", "output", "Pa",
         "gauge pressure in chamber A (load-pressure model: mean of supply and tank plus p_L/2)", None, -1e9, 1e9),
    real("p_B", "output", "Pa",
         "gauge pressure in chamber B (load-pressure model: mean of supply and tank minus p_L/2)", None, -1e9, 1e9),
    real("beta_A", "output", "Pa", "effective bulk modulus of the oil in chamber A (beta without entrained air)",
         None, 0.0, 1e10),
    real("beta_B", "output", "Pa", "effective bulk modulus of the oil in chamber B (beta without entrained air)",
         None, 0.0, 1e10),
    real("F_fric", "output", "N", "friction force on the piston", None, -1e8, 1e8),
    real("Q_A", "output", "m3/s", "valve flow into chamber A (load-pressure model: load flow Q_L)", None, -10.0, 10.0),
    real("Q_B", "output", "m3/s", "valve flow out of chamber B (load-pressure model: load flow Q_L)", None, -10.0,
         10.0),
)
_OUTPUT = {v.name: v for v in _PHYSICAL_OUTPUTS}
#: The Plant's measured signals, each with what its sensor measures: output as <name>_m (what the sensor reports,
#: the controllers' inputs <name>_m), in this order.
MEASURED = {"y": "piston position", "v": "piston velocity", "p_L": "load pressure p_A_m - p_B_m",
            "p_A": "gauge pressure in chamber A", "p_B": "gauge pressure in chamber B", "x_v": "spool opening",
            "v_v": "spool velocity"}
MEASURED_SIGNALS = tuple(MEASURED)

#: The continuous states of Model Exchange, in the order of the state vector (layout.STATES): unit, range,
#: description; each has a local variable s_<name> and its derivative der(s_<name>).
STATE_VARIABLES = {
    "y": ("m", 10.0, "piston position"),
    "v": ("m/s", 1e3, "piston velocity"),
    "p_A": ("Pa", 1e9, "gauge pressure in chamber A (load-pressure model: the load pressure p_L)"),
    "p_B": ("Pa", 1e9, "gauge pressure in chamber B (unused in the load-pressure model)"),
    "x_v": ("m", 1.0, "valve spool position, before the limit x_v_max (unused for the proportional valve)"),
    "v_v": ("m/s", 1e3, "valve spool velocity (unused for the proportional valve)"),
    "z": ("m", 1.0, "LuGre bristle deflection (unused with linear friction)"),
}
#: Units of the states' time derivatives
_PER_SECOND = {"m": "m/s", "m/s": "m/s2", "Pa": "Pa/s"}
#: what plant_structure.json (generated with the equations) says of Model Exchange
STRUCTURE = json.loads((HERE / "plant_structure.json").read_text())
#: Event indicators beyond the equations' switches: both ends of the stroke, each chamber's vapour pressure
DOMAIN_INDICATORS = 4


def _state_locals() -> tuple[Variable, ...]:
    from dataclasses import replace

    from .layout import STATE_SCALE, STATES
    states = []
    for name, (unit, bound, text) in STATE_VARIABLES.items():
        # nominal: the state's magnitude in normal operation, which the Plant's own integrator scales by too
        states.append(replace(real(f"s_{name}", "local", unit, f"continuous state: {text}", None, -bound, bound),
                              nominal=STATE_SCALE[STATES.index(name)]))
    derivatives = [real(f"der(s_{name})", "local", _PER_SECOND[unit], f"time derivative of s_{name}", None, -math.inf,
                        math.inf) for name, (unit, _, _) in STATE_VARIABLES.items()]
    return (*states, *derivatives)


def _exchange() -> Exchange:
    assert tuple(STRUCTURE["states"]) == tuple(STATE_VARIABLES)
    local = {name: f"s_{name}" for name in STATE_VARIABLES}
    dependencies = {}
    for name, known in STRUCTURE["dependencies"].items():
        target = f"der(s_{name[4:-1]})" if name.startswith("der(") else name
        dependencies[target] = tuple(local.get(k, k) for k in known)
    for name in MEASURED_SIGNALS:  # a measured output depends on what its physical output depends on
        dependencies[f"{name}_m"] = dependencies[name]
    return Exchange(tuple((f"s_{n}", f"der(s_{n})") for n in STATE_VARIABLES),
                    STRUCTURE["n_switches"] + DOMAIN_INDICATORS, dependencies, _indicator_descriptions())


def _indicator_descriptions() -> tuple[str, ...]:
    """Each event indicator's switch in the default (realistic) variant, then the domain's four; another variant's
    switches are listed in plant_structure.json."""
    from .layout import variant_name
    default = variant_name(REALISTIC["friction"], REALISTIC["hydraulics"], REALISTIC["valve"])
    found = STRUCTURE["switches"][default]
    texts = [f"{text}; scaled dimensionless (a pressure in MPa, a position in mm, a velocity in dm/s). In the "
             f"default variant; plant_structure.json lists every variant's" for text in found]
    texts += ["1: the default variant has no such switch (another variant's is in plant_structure.json)"] * (
        STRUCTURE["n_switches"] - len(found))
    texts += ["the piston's distance to the end of the stroke at +y (mm): zero where it reaches it",
              "the piston's distance to the end of the stroke at -y (mm): zero where it reaches it",
              "chamber A's pressure above the oil's vapour pressure (MPa; 1 without aerated chambers): zero where it "
              "cavitates",
              "chamber B's pressure above the oil's vapour pressure (MPa; 1 without aerated chambers): zero where it "
              "cavitates"]
    return tuple(texts)


#: The realistic plant of section 5.1: the default variant.
REALISTIC = {"friction": FRICTION.value("lugre"), "hydraulics": HYDRAULICS.value("two_chamber_aerated"),
             "valve": VALVE.value("second_order")}

PLANT = ModelSpec(
    name="Plant",
    description=("Hydraulic-mechanical system of the adaptive backstepping paper: servo valve, cylinder, "
                 "spring-loaded mass; SI units"),
    variables=(
        *(physical(name) for name in PHYSICAL),
        real("dp_lam", "parameter", "Pa",
             "pressure drop below which the orifice flow turns laminar (regularises the square root)",
             1e4, 0.0, 1e6),
        real("y0", "parameter", "m", "initial piston position", 0.0, -1.0, 1.0),
        real("v0", "parameter", "m/s", "initial piston velocity", 0.0, -10.0, 10.0),
        real("p_L0", "parameter", "Pa",
             "initial load pressure (chambers symmetric about the mean of supply and tank)", 0.0, -1e8, 1e8),
        real("p_atm", "parameter", "Pa",
             "atmospheric pressure, absolute: every other pressure of the Plant is a gauge pressure above it",
             101325.0, 1e4, 2e5),
        real("air_fraction", "parameter", "1",
             "volume fraction of entrained (undissolved) air in the oil at atmospheric pressure "
             "(two_chamber_aerated; at least 1e-6: oil always holds the nuclei that it cavitates from)",
             1e-3, 1e-6, 0.5),
        real("polytropic_index", "parameter", "1",
             "polytropic index of the entrained air: 1 isothermal, 1.4 adiabatic (two_chamber_aerated)",
             1.4, 1.0, 1.4),
        real("p_crit", "parameter", "Pa",
             "absolute pressure at and above which all entrained air is dissolved (two_chamber_aerated)",
             3e6, 1.1e5, 1e8),
        real("p_vap", "parameter", "Pa",
             "vapour pressure of the oil, absolute: the floor of the chamber pressures (two_chamber_aerated)",
             1e3, 1.0, 5e4),
        enumeration("sensors", "sensor models of the measurement outputs *_m", SENSORS, "ideal"),
        real("y_resolution", "parameter", "m", "quantisation step of the position sensor (sensors = modelled)",
             1e-6, 0.0, 1e-2),
        real("p_noise", "parameter", "Pa", "RMS of the pressure sensors' white noise, each of p_A and p_B "
             "(sensors = modelled)", 5e3, 0.0, 1e6),
        real("tau_sensor", "parameter", "s", "time constant of every sensor's first-order lag (sensors = modelled)",
             2e-4, 0.0, 1.0),
        integer("noise_seed", "seed of the pressure noise (sensors = modelled): the same seed, the same noise",
                1, 0, 2147483647),
        real("rtol", "parameter", "1", "relative tolerance of the integrator (absolute tolerances scale with it)",
             1e-6, 1e-12, 1e-2),
        enumeration("friction", "friction model", FRICTION, "lugre"),
        enumeration("hydraulics", "hydraulics model", HYDRAULICS, "two_chamber_aerated"),
        enumeration("valve", "valve model", VALVE, "second_order"),
        real("i_v", "input", "A", "valve current", 0.0, -1.0, 1.0),
        real("F_ext", "input", "N", "external force on the load", 0.0, -1e7, 1e7),
        *_PHYSICAL_OUTPUTS[:-2],
        *(real(f"{name}_m", "output", _OUTPUT[name].unit, f"{text} as its sensor measures it (the physical value "
               "when sensors = ideal)", None, _OUTPUT[name].min, _OUTPUT[name].max)
          for name, text in MEASURED.items()),
        *_PHYSICAL_OUTPUTS[-2:],
        *_state_locals(),
    ),
    sources=(HERE / "plant.c", HERE / "plant_equations.c", HERE / "plant_lanes.c"),
    stop_time=5.0,
    exchange=_exchange(),
)

#: The design model, that of eqs. (2)-(4).
DESIGN = {"friction": FRICTION.value("linear"), "hydraulics": HYDRAULICS.value("load_pressure"),
          "valve": VALVE.value("second_order")}


def default_plant_parameters() -> dict[str, float]:
    """The plant's parameters as the Plant declares them (Table 1 in SI, and the rest).

    Returns
    -------
    dict
        Name -> start value of every parameter of the Plant.
    """
    return PLANT.defaults()


def controller_model_parameters(uncertain: bool = True) -> dict[str, float]:
    """The model parameters a controller is designed with.

    Parameters
    ----------
    uncertain : bool
        With it (the default, as in section 5.1) every parameter listed in
        :data:`hydroservo.parameters.UNCERTAINTY_FACTORS` is off by its factor; otherwise the true values.

    Returns
    -------
    dict
        Name -> SI value.
    """
    values = default_plant_parameters()
    if uncertain:
        for name, factor in UNCERTAINTY_FACTORS.items():
            values[name] *= factor
    return values
