"""The master's compiled library (``cosim/stepper.c`` and ``cosim/format.c``, built by ``pip install``).

Plain C loaded with ctypes, with no libpython in it: the stepping loop :func:`run_function` (and
:func:`run_lanes_function`, several loops at once) and the CSV formatter :func:`format_rows`.
"""
from __future__ import annotations

import ctypes
import functools
import importlib.machinery
from pathlib import Path

import numpy as np

#: Bytes a formatted number can take ("-1.2345678901234567e-308"), with its separator.
NUMBER_BYTES = 25
#: Room the formatter may write beyond the last number (it copies digits 17 bytes at a time).
SLACK = 17


class Failure(ctypes.Structure):
    """Where a run of the stepper stopped: the step, the participant and its call, the status."""
    _fields_ = [("step", ctypes.c_int64), ("participant", ctypes.c_int64), ("call", ctypes.c_int64),
                ("status", ctypes.c_int64)]


@functools.cache
def library() -> ctypes.CDLL:
    """The compiled library, loaded once, its functions declared.

    Returns
    -------
    ctypes.CDLL
    """
    here = Path(__file__).resolve().parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = here / f"_stepper{suffix}"
        if path.exists():
            dll = ctypes.CDLL(str(path))
            break
    else:
        raise FileNotFoundError(f"the compiled stepper is missing from {here} (install the package: pip install -e .)")
    i64, p = ctypes.c_int64, ctypes.c_void_p
    dll.cs_run.restype = i64
    dll.cs_run.argtypes = [p, i64, i64, i64, i64, i64, i64, p, i64, p, ctypes.POINTER(Failure), ctypes.POINTER(i64)]
    dll.cs_run_lanes.restype = i64
    dll.cs_run_lanes.argtypes = [p, i64, p, p, i64, i64, i64, i64, i64, i64, p, i64, i64, p, p, p, p]
    dll.cs_format_rows.restype = i64
    dll.cs_format_rows.argtypes = [p, p, i64, i64, p]
    dll.cs_format_double.restype = ctypes.c_int
    dll.cs_format_double.argtypes = [ctypes.c_double, ctypes.c_void_p]
    return dll


def run_function():
    """The stepping loop ``cs_run``.

    Returns
    -------
    ctypes function
    """
    return library().cs_run


def run_lanes_function():
    """The stepping loop of several loops at once, ``cs_run_lanes``.

    Returns
    -------
    ctypes function
    """
    return library().cs_run_lanes


def format_rows(times, rows) -> memoryview:
    """Rows of a CSV, ``time,value,...`` per line, each number as Python's ``repr`` writes it.

    Parameters
    ----------
    times : array_like, shape (n,)
    rows : array_like, shape (n, m)

    Returns
    -------
    memoryview
        The text, in bytes (for a binary file's ``write``).
    """
    times = np.ascontiguousarray(times, dtype=float)
    rows = np.ascontiguousarray(rows, dtype=float)
    n = len(times)
    if n == 0:
        return memoryview(b"")
    if rows.shape[0] != n:
        raise ValueError(f"{n} times for {rows.shape[0]} rows")
    out = np.empty(n * (rows.shape[1] + 1) * NUMBER_BYTES + n + SLACK, dtype=np.uint8)  # not zeroed: written first
    size = library().cs_format_rows(times.ctypes.data, rows.ctypes.data, n, rows.shape[1], out.ctypes.data)
    return memoryview(out)[:size]


def format_number(x: float) -> str:
    """One number as :func:`format_rows` writes it (for the tests against ``repr``).

    Returns
    -------
    str
    """
    out = ctypes.create_string_buffer(NUMBER_BYTES + SLACK)
    size = library().cs_format_double(float(x), out)
    return out.raw[:size].decode()
