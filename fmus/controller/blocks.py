"""Building blocks of a controller's variables, with the units and ranges of what they connect to.

A controller's inputs take the unit and range of the Plant or Reference output
of the same name (the master wires them by that name); its model parameters
those of the Plant's physical parameters.
"""
from __future__ import annotations

import math
from hydroservo.parameters import UNCERTAINTY_FACTORS, table_1_si
from hydroservo.sources import core_constant
from hydroservo.spec import Variable, real

from fmus import plant, reference

_T1 = table_1_si()
#: The current that puts the spool at its 5 mm limit: every controller's output limit.
I_MAX = _T1["x_v_max"] / _T1["K_v"]
#: The most sample instants one communication step takes (the component layer's HS_SAMPLE_BUDGET): a longer step is refused.
SAMPLE_BUDGET = core_constant("HS_SAMPLE_BUDGET")
#: An adaptive estimate or an error of the design: no physics bounds it, so none is declared (a value that is not
#: finite ends the run, naming it; the models' own state checks keep their divergence guards).
ESTIMATE_RANGE = (-math.inf, math.inf)


def sample_period() -> Variable:
    """The ``T_s`` parameter every sampled controller has (first variable, by convention).

    Returns
    -------
    Variable
    """
    return real("T_s", "parameter", "s", "sample period of the controller: it samples its inputs at k T_s, "
                f"held across a longer communication step (at most {SAMPLE_BUDGET:.0e} samples in one step)",
                1e-3, 1e-6, 1.0)


def measurement_inputs(names) -> list[Variable]:
    """Inputs ``<name>_m`` for the measured signals ``names`` (the Plant's sensor outputs of those names).

    Returns
    -------
    list of Variable
    """
    out = []
    for name in names:
        source = plant.PLANT.variable(f"{name}_m")
        out.append(real(f"{name}_m", "input", source.unit, f"measured {plant.MEASURED[name]}", 0.0, source.min,
                        source.max))
    return out


def reference_inputs(count: int) -> list[Variable]:
    """Inputs y_r, y_r_d1, ... (``count`` of them), with the Reference's units and ranges.

    Returns
    -------
    list of Variable
    """
    out = []
    for source in reference.REFERENCE.of("output")[:count]:
        k = source.name[-1]
        text = "reference position" if source.name == "y_r" else f"derivative {k} of the reference"
        out.append(real(source.name, "input", source.unit, text, 0.0, source.min, source.max))
    return out


def command_output() -> Variable:
    """The valve current ``i_v``, the first output of every controller.

    Returns
    -------
    Variable
    """
    return real("i_v", "output", "A", "valve current (held between samples, limited to +-i_max)", None, -1.0, 1.0,
                discrete=True)


def current_limit() -> Variable:
    """The output limit ``i_max``.

    Returns
    -------
    Variable
    """
    return real("i_max", "parameter", "A", "output limit: the current of the 5 mm spool limit", I_MAX, 1e-6, 1.0)


def design_model(names, chosen=None) -> list[Variable]:
    """The controller's model parameters ``names``: section 5.1's uncertain values, the plant's ranges.

    Parameters
    ----------
    chosen : dict, optional
        name -> (value, why): a design's own choice for a parameter instead of section 5.1's.

    Returns
    -------
    list of Variable
    """
    star = plant.controller_model_parameters()
    chosen = chosen or {}
    out = []
    for name in names:
        factor = UNCERTAINTY_FACTORS.get(name)
        note = f" ({factor:g} x Table 1, section 5.1)" if factor else " (Table 1)"
        value = star[name]
        if name in chosen:
            value, why = chosen[name]
            note = f" ({why})"
        out.append(plant.physical(name, f"controller model: {plant.PHYSICAL[name][3]}{note}", value))
    return out


def diagnostic(name, unit, description, lo=ESTIMATE_RANGE[0], hi=ESTIMATE_RANGE[1]) -> Variable:
    """A held diagnostic output of a controller.

    Returns
    -------
    Variable
    """
    return real(name, "output", unit, description, None, lo, hi, discrete=True)
