"""The Reference: the position reference y_r with its first five derivatives, declared once.

Its C file (``reference.c``) evaluates a sine, a smooth point-to-point profile, or the quintic spline
through a table of times and positions (a duty cycle: ``cosim run --reference FILE``) exactly.
"""
from __future__ import annotations

import math
from pathlib import Path

from hydroservo.spec import Enumeration, ModelSpec, enumeration, real, string

HERE = Path(__file__).resolve().parent

SHAPE = Enumeration("ReferenceShape", "shape of the position reference",
                    (("sine", "offset + amplitude sin(2 pi frequency t + phase)"),
                     ("point_to_point", "levels joined by smooth transitions"),
                     ("table", "the quintic spline through table_times and table_values, at rest at both ends")))

#: Longest list of point-to-point levels the Reference takes (the core keeps them in a fixed array).
MAX_LEVELS = 256
#: Most points of a table reference (a duty cycle): its spline is solved once, at initialisation.
MAX_TABLE = 256

REFERENCE = ModelSpec(
    name="Reference",
    description="Position reference y_r with derivatives y_r_d1 ... y_r_d5 (sine, smooth point-to-point, or a "
                "table's quintic spline)",
    variables=(
        enumeration("shape", "reference shape", SHAPE, "sine"),
        real("amplitude", "parameter", "m", "sine amplitude", 0.05, -1.0, 1.0),
        real("frequency", "parameter", "Hz", "sine frequency", 0.5, 1e-3, 1e3),
        real("offset", "parameter", "m", "sine offset (mean position)", 0.0, -1.0, 1.0),
        real("phase", "parameter", "rad", "sine phase at t = 0", 0.0, -1e3, 1e3),
        string("levels", f"point-to-point position levels [m], separated by spaces or commas, each within "
                         f"[-1, 1] m, at most {MAX_LEVELS}", "0 0.05 0 -0.05 0 0.05 0 -0.05 0 0.05 0"),
        string("times", "point-to-point switching times [s], increasing, one fewer than the levels",
               "1 3 5 7 9 11 13 15 17 19"),
        real("transition", "parameter", "s", "duration of each point-to-point transition", 0.5, 1e-3, 1e3),
        string("table_times", f"table reference: its times [s], increasing (by 1e-6 s at least), at most "
                              f"{MAX_TABLE}, separated by spaces or commas", "0 1"),
        string("table_values", "table reference: the position [m] at each of table_times, each within [-1, 1] m; "
                               "y_r is their quintic spline (y_r to its fourth derivative continuous, at rest at "
                               "both ends), held before the first time and after the last", "0 0"),
        real("y_r", "output", "m", "reference position", None, -2.0, 2.0),
        *(real(f"y_r_d{k}", "output", unit, f"time derivative {k} of the reference", None, -math.inf,
               math.inf)
          for k, unit in zip(range(1, 6), ("m/s", "m/s2", "m/s3", "m/s4", "m/s5"))),
    ),
    sources=(HERE / "reference.c",),
    stop_time=20.0,
)
