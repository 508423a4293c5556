"""The plant's state vector and the model variants: one definition for the generator, the core and Python.

State ``s`` (SI)::

    s = [y, v, p_A, p_B, x_v, v_v, z]

piston position and velocity, chamber pressures, spool position and
velocity, LuGre bristle deflection.  In the load-pressure model ``s[2]``
holds p_L and ``s[3]`` is unused; with linear friction ``z`` is unused; with
the proportional valve ``x_v`` and ``v_v`` are unused.  Unused entries have
zero derivative.  The parameters are the Plant model's Real variables
(:data:`fmus.plant.PLANT`), read from the instance by name.
"""
from __future__ import annotations

import itertools

from . import FRICTION, HYDRAULICS, VALVE

STATES = ("y", "v", "p_A", "p_B", "x_v", "v_v", "z")
N_STATES = len(STATES)
INDEX = {name: i for i, name in enumerate(STATES)}

#: Magnitudes of the states in normal operation: the absolute tolerance of each is rtol times it.
STATE_SCALE = (1e-2, 1e-1, 1e6, 1e6, 1e-3, 1e-1, 1e-5)

#: The variants of the plant's equations, each generated as its own C functions:
#: (friction, hydraulics, valve) codes, in the order of the generated dispatch table.
VARIANTS = tuple(itertools.product(range(len(FRICTION.items)), range(len(HYDRAULICS.items)),
                                   range(len(VALVE.items))))


def variant_index(friction: int, hydraulics: int, valve: int) -> int:
    """Position of a variant in :data:`VARIANTS` (and in the core's dispatch table).

    Returns
    -------
    int
    """
    return VARIANTS.index((friction, hydraulics, valve))


def variant_name(friction: int, hydraulics: int, valve: int) -> str:
    """C-friendly name of a variant, e.g. ``lugre_two_chamber_second_order``.

    Returns
    -------
    str
    """
    return "_".join((FRICTION.items[friction][0], HYDRAULICS.items[hydraulics][0], VALVE.items[valve][0]))
