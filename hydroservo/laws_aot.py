"""Ahead-of-time compilation of the generated control laws (bs1_law.py, bs2_law.py) with numba.

The laws are plain Python; :mod:`hydroservo.backstepping` runs them as they
are unless the extension module ``_laws_aot`` that :func:`compile_ahead_of_time`
builds from them is importable (``build_fmus.py`` puts it into the controller
FMUs).  The compiled functions compute the same expressions in the same order
(no fast-math), so they return the same numbers.
"""
from __future__ import annotations

import inspect

from . import bs1_law, bs2_law

AOT_MODULE = "_laws_aot"
#: (module, function, number of outputs)
FUNCTIONS = ((bs1_law, "bs1_law", 9), (bs2_law, "bs2_law", 14), (bs2_law, "bs2_law_branch", 1))


def signature(function, n_out: int) -> str:
    n_in = len(inspect.signature(function).parameters)
    result = f"UniTuple(f8, {n_out})" if n_out > 1 else "UniTuple(f8, 1)"
    return f"{result}({', '.join(['f8'] * n_in)})"


def compile_ahead_of_time(output_dir) -> None:
    """Build ``_laws_aot`` in ``output_dir``."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from numba.pycc import CC
        cc = CC(AOT_MODULE)
        cc.output_dir = str(output_dir)
        for module, name, n_out in FUNCTIONS:
            function = getattr(module, name)
            cc.export(name, signature(function, n_out))(function)
        cc.compile()


def laws():
    """(bs1_law, bs2_law, bs2_law_branch): compiled if ``_laws_aot`` is importable, else the Python ones."""
    try:
        import _laws_aot as compiled  # top level: found on a controller FMU's resources path
    except ImportError:
        return bs1_law.bs1_law, bs2_law.bs2_law, bs2_law.bs2_law_branch
    return compiled.bs1_law, compiled.bs2_law, compiled.bs2_law_branch
