"""A reference from a file: a machine's duty cycle as the Reference's table (``cosim run --reference FILE``).

The file is a CSV of time [s] and position [m], optionally velocity [m/s], one row per point, with or
without a header line.  The Reference FMU interpolates it (``shape = table``, its ``table_times`` and
``table_values`` parameters, so that the same trajectory runs in any FMI tool) with the quintic spline
through the points: y_r and its first four derivatives (all BS2 and BS2OF read) continuous at every point,
the fifth piecewise linear; at rest at the first and the last point (y_r' = y_r'' = 0: a cycle starts and
ends standing); held at its first position before the first time and at its last after the last (there,
y_r''' and y_r'''' may step).  The tests compare it with scipy's ``make_interp_spline(t, y, k=5)`` with
those end conditions.

Refused, each in one line naming the row (the file's line number): a row that is not two or three numbers,
a time that is not larger than the one before, a number that is not finite, a position beyond [-1, 1] m,
a gap between two rows of more than :data:`MAX_GAP` s, fewer than 2 or more than :data:`MAX_POINTS` rows, a
column whose numbers do not fit the Reference's String parameter (:data:`MAX_TEXT` characters); and
with ``check_feasible`` a required velocity (the spline's, or the file's own column) beyond what the valve
delivers at full stroke with no load, C_d w x_v_max sqrt(p_s / rho) / A, naming the row nearest its peak.
"""
from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus.reference import MAX_TABLE, SHAPE
from hydroservo.sources import core_constant

#: The longest gap between two rows [s]: a longer one is more likely a missing stretch than a hold (a hold is two
#: rows at the same position, any distance apart up to it).
MAX_GAP = 10.0
MAX_POINTS = MAX_TABLE
#: The longest String parameter the core holds (HS_STRING_CAPACITY less its terminating zero): each of the table's
#: two lists, its numbers written exactly (Python's repr) and separated by spaces, must fit.
MAX_TEXT = core_constant("HS_STRING_CAPACITY") - 1
#: The steps the peaks of a reference are looked for on.
PEAK_STEPS = 20_000


#: What the feasibility check reads of a plant: its valve and cylinder (C_d w x_v_max sqrt(p_s/rho) / A).
VALVE = ("C_d", "w", "x_v_max", "p_s", "rho", "A")


class DutyCycleError(ValueError):
    """A reference file that cannot be a reference, with the row that says why."""


@dataclass(frozen=True)
class DutyCycle:
    """A reference file, read and checked.

    Parameters
    ----------
    path : pathlib.Path
    times, positions : numpy.ndarray
    velocities : numpy.ndarray or None
        The file's own velocity column, if it has one (the feasibility check reads it).
    lines : tuple of int
        Each point's line in the file.
    sha256 : str
    """

    path: Path
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None
    lines: tuple
    sha256: str

    @property
    def name(self) -> str:
        """The reference's name in labels and file names: the file's stem.

        Returns
        -------
        str
        """
        return self.path.stem

    def parameters(self) -> dict:
        """The Reference's parameters of this table.

        Returns
        -------
        dict
        """
        return {"shape": SHAPE.value("table"), "table_times": " ".join(repr(float(t)) for t in self.times),
                "table_values": " ".join(repr(float(y)) for y in self.positions)}

    def peaks(self) -> tuple[float, float, float]:
        """(the largest |velocity|, the largest |acceleration|, the time of the first) of the reference, as the
        Reference model computes it (the in-process core: the one spline there is), on 20,000 steps across the
        table.

        Returns
        -------
        tuple of float
        """
        from hydroservo.core import simulate
        start, span = float(self.times[0]), float(self.times[-1] - self.times[0])
        step = max(round(span / PEAK_STEPS * 1e9), 1) / 1e9
        times, out = simulate("Reference", step, int(math.ceil(span / step)), parameters=self.parameters(),
                              start_time=start)
        velocity, acceleration = np.abs(out[:, 1]), np.abs(out[:, 2])
        return float(velocity.max()), float(acceleration.max()), float(times[int(np.argmax(velocity))])

    def describe(self) -> dict:
        """What the sidecar and the reports record of it.

        Returns
        -------
        dict
        """
        velocity, acceleration, _ = self.peaks()
        return {"file": str(self.path), "sha256": self.sha256, "points": len(self.times),
                "length": float(self.times[-1] - self.times[0]), "peak_velocity": velocity,
                "peak_acceleration": acceleration,
                "spline": "quintic, at rest at both ends (y_r' = y_r'' = 0), held beyond"}

    def check_feasible(self, plant: dict) -> None:
        """Refuse a cycle whose required velocity exceeds what the valve delivers at full stroke with no load.

        Parameters
        ----------
        plant : dict
            The Plant's parameters by name (C_d, w, x_v_max, p_s, rho, A).
        """
        limit = plant["C_d"] * plant["w"] * plant["x_v_max"] * math.sqrt(plant["p_s"] / plant["rho"]) / plant["A"]
        velocity, _, at = self.peaks()
        where, required = at, velocity
        if self.velocities is not None and float(np.max(np.abs(self.velocities))) > velocity:
            k = int(np.argmax(np.abs(self.velocities)))
            where, required = float(self.times[k]), float(abs(self.velocities[k]))
        if required > limit:
            k = int(np.argmin(np.abs(self.times - where)))
            raise DutyCycleError(f"--reference {self.path}: line {self.lines[k]} (t = {self.times[k]:g} s): the "
                                 f"cycle asks for {1e3 * required:.4g} mm/s, more than the "
                                 f"{1e3 * limit:.4g} mm/s the valve delivers at full stroke with no load "
                                 f"(C_d w x_v_max sqrt(p_s/rho) / A)")


def read(path: Path) -> DutyCycle:
    """The duty cycle in ``path``, checked.

    Returns
    -------
    DutyCycle

    Raises
    ------
    DutyCycleError
        The file is missing or cannot be a reference; the message names the line.
    """
    path = Path(path)
    where = f"--reference {path}"
    if not path.is_file():
        raise DutyCycleError(f"{where}: no such file (a reference is sine, step or a CSV of time and position)")
    data = path.read_bytes()
    rows, lines = [], []
    with open(path, newline="") as f:
        for number, row in enumerate(csv.reader(f), start=1):
            cells = [c.strip() for c in row]
            if not cells or all(c == "" for c in cells) or cells[0].startswith("#"):
                continue
            try:
                values = [float(c) for c in cells]
            except ValueError:
                if not rows and number == 1:  # a header
                    continue
                raise DutyCycleError(f"{where}: line {number}: {','.join(cells)[:60]!r} is not numbers "
                                     "(time [s], position [m], optionally velocity [m/s])") from None
            if len(values) not in (2, 3):
                raise DutyCycleError(f"{where}: line {number}: {len(values)} columns; a row is time [s], position "
                                     "[m] and optionally velocity [m/s]")
            if rows and len(values) != len(rows[0]):
                raise DutyCycleError(f"{where}: line {number}: {len(values)} columns after rows of {len(rows[0])}")
            for value, what in zip(values, ("time", "position", "velocity")):
                if not math.isfinite(value):
                    raise DutyCycleError(f"{where}: line {number}: the {what} {value} is not a finite number")
            if abs(values[1]) > 1.0:
                raise DutyCycleError(f"{where}: line {number}: the position {values[1]:g} m lies outside [-1, 1] m")
            if rows:
                gap = values[0] - rows[-1][0]
                if not gap >= 1e-6:
                    raise DutyCycleError(f"{where}: line {number}: the time {values[0]:g} s does not follow "
                                         f"{rows[-1][0]:g} s (the times must increase, by 1e-6 s at least)")
                if gap > MAX_GAP:
                    raise DutyCycleError(f"{where}: line {number}: a gap of {gap:g} s after {rows[-1][0]:g} s, more "
                                         f"than {MAX_GAP:g} s (a hold is two rows at one position)")
            rows.append(values)
            lines.append(number)
    if len(rows) < 2:
        raise DutyCycleError(f"{where}: {len(rows)} rows; a reference needs at least two (time, position) rows")
    if len(rows) > MAX_POINTS:
        raise DutyCycleError(f"{where}: line {lines[MAX_POINTS]}: more than {MAX_POINTS} rows (the Reference's table "
                             "holds at most that many)")
    table = np.array(rows, dtype=float)
    cycle = DutyCycle(path, table[:, 0], table[:, 1], table[:, 2] if table.shape[1] == 3 else None, tuple(lines),
                      hashlib.sha256(data).hexdigest())
    for name, text in cycle.parameters().items():
        if isinstance(text, str) and len(text) > MAX_TEXT:
            raise DutyCycleError(f"{where}: its {'times' if name == 'table_times' else 'positions'} take {len(text)} "
                                 f"characters as the Reference's {name}, more than the {MAX_TEXT} a String "
                                 "parameter holds: give fewer rows, or fewer digits")
    return cycle
