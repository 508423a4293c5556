"""The Plant's own functions of the core, from Python: its generated equations of one variant, its orifice
function and exp, and an instance's state vector.

The core library exports them beside the component layer (``plant.c``'s "direct access" functions, where
the Plant is one of the library's models); this module declares their C types on a library once and calls
them.  :mod:`.equations` builds on it; the tests compare the equations with reference solvers through it.
"""
from __future__ import annotations

import ctypes

import numpy as np

from hydroservo import core

_DOUBLES = ctypes.POINTER(ctypes.c_double)
#: name -> (result type, argument types) of the Plant's functions in a core library
SIGNATURES = {
    "hs_plant_rhs": (None, [ctypes.c_int, _DOUBLES, _DOUBLES, _DOUBLES]),
    "hs_plant_jacobian": (None, [ctypes.c_int, _DOUBLES, _DOUBLES, _DOUBLES]),
    "hs_plant_outputs": (None, [ctypes.c_int, _DOUBLES, _DOUBLES]),
    "hs_plant_state": (ctypes.c_int, [ctypes.c_void_p, _DOUBLES, ctypes.POINTER(ctypes.c_int64)]),
    "hs_plant_signed_sqrt": (ctypes.c_double, [ctypes.c_double, ctypes.c_double]),
    "hs_plant_exp": (ctypes.c_double, [ctypes.c_double]),
    "hs_plant_lanes_done": (ctypes.c_int64, []),
}
_DECLARED: dict = {}


def functions(lib: core.Library | None = None) -> dict:
    """The Plant's functions of ``lib`` (this package's core by default), their C types declared.

    Returns
    -------
    dict
        name (without ``hs_plant_``) -> ctypes function.
    """
    lib = lib or core.library()
    key = str(lib.path)
    if key not in _DECLARED:
        if not hasattr(lib.dll, "hs_plant_rhs"):
            raise core.CoreError(f"the core library {lib.path} holds no Plant")
        declared = {}
        for name, (restype, argtypes) in SIGNATURES.items():
            f = getattr(lib.dll, name)
            f.restype, f.argtypes = restype, argtypes
            declared[name[len("hs_plant_"):]] = f
        _DECLARED[key] = declared
    return _DECLARED[key]


def real_values(values: dict, lib: core.Library | None = None) -> np.ndarray:
    """The Plant's Real storage (parameters, inputs, outputs) in the core's order, from named values.

    Names not in ``values`` take their start values.

    Returns
    -------
    numpy.ndarray
    """
    info = (lib or core.library()).model("Plant")
    reals = [v for v in info.variables if v.type == "Real"]
    r = np.zeros(len(reals))
    for v in reals:
        r[v.index] = float(values.get(v.name, v.start if v.causality != "output" else 0.0))
    return r


def rhs(variant: int, s, r, lib: core.Library | None = None) -> np.ndarray:
    """ds/dt of the generated equations of ``variant`` at state ``s`` with the Real storage ``r``.

    Returns
    -------
    numpy.ndarray
    """
    s = np.ascontiguousarray(s, dtype=float)
    r = np.ascontiguousarray(r, dtype=float)
    out = np.zeros(len(s))
    functions(lib)["rhs"](variant, core.doubles(s), core.doubles(r), core.doubles(out))
    return out


def jacobian(variant: int, s, r, lib: core.Library | None = None) -> np.ndarray:
    """The analytic Jacobian d(rhs)/ds of ``variant``.

    Returns
    -------
    numpy.ndarray
        Shape (n, n).
    """
    s = np.ascontiguousarray(s, dtype=float)
    r = np.ascontiguousarray(r, dtype=float)
    out = np.zeros((len(s), len(s)))
    functions(lib)["jacobian"](variant, core.doubles(s), core.doubles(r), core.doubles(out))
    return out


def outputs(variant: int, s, r, lib: core.Library | None = None) -> np.ndarray:
    """``r`` with the Plant's outputs at state ``s`` written into it.

    Returns
    -------
    numpy.ndarray
    """
    s = np.ascontiguousarray(s, dtype=float)
    r = np.array(r, dtype=float)
    functions(lib)["outputs"](variant, core.doubles(s), core.doubles(r))
    return r


def exp(x: float) -> float:
    """The Plant's equations' exp (its Taylor polynomial near 0, +0 far below; libm's between), for the tests.

    Returns
    -------
    float
    """
    return functions()["exp"](x)


def signed_sqrt(dp: float, dp_lam: float) -> float:
    """The orifice's signed square root, laminar below ``dp_lam`` (as the plant's equations call it).

    Returns
    -------
    float
    """
    return functions()["signed_sqrt"](dp, dp_lam)


def state(instance: core.Instance) -> tuple[np.ndarray, int, int]:
    """The state vector of a Plant instance, and its integrator's accepted and rejected steps.

    Returns
    -------
    tuple
    """
    s = np.zeros(7)
    counters = (ctypes.c_int64 * 2)()
    instance._check(functions(instance.lib)["state"](instance.handle, core.doubles(s), counters))
    return s, counters[0], counters[1]


def lanes_done(lib: core.Library | None = None) -> int:
    """How many plant steps the core's batched step (``hs_do_step_lanes``) took in AVX2's lanes in this process:
    -1 for a core built without them (not x86-64, or an FMU's).

    Returns
    -------
    int
    """
    return int(functions(lib)["lanes_done"]())
