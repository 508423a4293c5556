"""When a run has failed, as a control engineer means it: the failure kinds, their thresholds and the detector.

A run fails when it crashes (an adaptive or control law that diverged: the controller says so, or one of its
outputs, an estimate or the command, leaves its physical range; the end of the stroke; any other FMU error; a
foreign FMU's binary that crashed or hung in its sandbox, :mod:`hydrostudies.isolation`),
and also when it runs to its end but

* loses tracking: its APA over the entire run is above ``apa`` (default 5 mm, a tenth of the +-50 mm reference);
* oscillates: a sustained oscillation (a limit cycle), where :func:`oscillation` is above ``oscillation``
  (default 0.5 mm/s RMS);
* saturates: the spool sits at its limit for more than ``saturation`` of the run (default 5 %).

:data:`KINDS` is the registry of the kinds, in the order a run is judged: a run's ``status`` is the first that
it trips (``ok`` if none), and the figure that tripped it is kept beside it.  The thresholds are a spec's
``[failure]`` table (:class:`Criteria`), the same in the robustness study and the tuning's constraints.

The oscillation detector (:func:`oscillation`) looks at the piston's velocity error v - y_r' after a
zero-phase high-pass filter at ``highpass`` Hz (second-order Butterworth, forwards and backwards: a gain of
1 / (1 + (highpass / f)^4) at f, 0.91 at 9 Hz), which drops a slow creep and the reference's own motion:

* in the holds of the reference (y_r' exactly zero): its RMS over the last ``hold_window`` seconds of every
  hold, ending 1 / ``highpass`` s before the hold ends, where a limit cycle of friction hunting is all that
  moves;
* for a periodic reference without holds (a sine of period T): over the steady state (t >= ``steady_start``,
  whole periods), the RMS of what does not repeat from one period to the next (the filtered error less its
  average at the same phase of every period, scaled by sqrt(n / (n - 1)) for n periods).  What the reference
  itself causes, the glitches of friction at each reversal among it, repeats every period and is not an
  oscillation; a limit cycle, or chatter, at a frequency of its own does not repeat, and is.
"""
from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, fields

import numpy as np


class CriteriaError(ValueError):
    """A ``[failure]`` table that cannot be used: the message names the key."""


@dataclass(frozen=True)
class Criteria:
    """The thresholds of the performance failures and the detector's settings (SI units)."""

    apa: float = 5e-3              # m: tracking lost above it (APA of the entire run)
    oscillation: float = 5e-4      # m/s: a limit cycle above it (RMS of the detector)
    saturation: float = 0.05       # 1: saturated above it (SAT of the entire run)
    highpass: float = 5.0          # Hz: the detector's high-pass
    hold_window: float = 1.0       # s: the end of each hold the detector looks at
    steady_start: float = 10.0     # s: the detector's window without holds (a sine)

    @classmethod
    def from_dict(cls, table, source: str = "[failure]") -> "Criteria":
        """Check and read a ``[failure]`` table: known keys, positive numbers (no booleans).

        Returns
        -------
        Criteria

        Raises
        ------
        CriteriaError
            Naming the key.
        """
        if not isinstance(table, dict):
            raise CriteriaError(f"{source}: give a table of {', '.join(f.name for f in fields(cls))}")
        known = {f.name for f in fields(cls)}
        out = {}
        for key, value in table.items():
            if key not in known:
                raise CriteriaError(f"{source}: unknown key {key!r} (keys: {', '.join(sorted(known))})")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise CriteriaError(f"{source}: {key} = {value!r} must be a positive number")
            out[key] = float(value)
        return cls(**out)

    def as_dict(self) -> dict:
        """The thresholds as plain data.

        Returns
        -------
        dict
        """
        return asdict(self)


@dataclass(frozen=True)
class Kind:
    """One kind of failure: its name (a row's status), what it is, the figure that trips it and its unit."""

    name: str
    title: str
    figure: str = ""
    unit: str = ""
    crash: bool = False           # the run did not reach its end: it has no criteria

    def tripped(self, figures: dict, criteria: Criteria) -> bool:
        """Whether a run that reached its end trips this kind.

        Returns
        -------
        bool
        """
        threshold = {"tracking_lost": criteria.apa, "limit_cycle": criteria.oscillation,
                     "saturated": criteria.saturation}.get(self.name)
        value = figures.get(self.figure, math.nan)
        return threshold is not None and math.isfinite(value) and value > threshold


#: The failure kinds, in the order a run is judged (the crashes first, by their message).
KINDS = {k.name: k for k in (
    Kind("diverged", "an adaptive or control law diverged", crash=True),
    Kind("end_of_stroke", "the piston reached the end of its stroke", crash=True),
    Kind("fmu_error", "an FMU refused a call or failed", crash=True),
    Kind("fmu_crashed", "a foreign FMU's binary crashed (a signal ended the sandbox that ran it)", crash=True),
    Kind("fmu_hung", "a foreign FMU did not return within the run's time limit", crash=True),
    Kind("tracking_lost", "tracking lost: APA of the entire run above its threshold", "APA", "m"),
    Kind("limit_cycle", "a sustained oscillation (limit cycle) in the holds or the steady state", "oscillation",
         "m/s"),
    Kind("saturated", "the spool at its limit for more than its share of the run", "SAT", "1"),
)}
STATUSES = ("ok", *KINDS)


def crash_kind(message: str, controller: str = "") -> str:
    """The kind of a run that ended with an error, from its message.

    Parameters
    ----------
    message : str
        The error, ``"<FMU> at t = ...: ..."`` as the master gives it.
    controller : str
        The controller's FMU name: one of its outputs (an estimate, the command) that left its physical range or
        is not finite during the run is its law diverging.

    Returns
    -------
    str
    """
    text = message.lower()
    if "diverged" in text:
        return "diverged"
    if controller and message.startswith(f"{controller} at t = ") and (
            "left its physical range" in text or "is not a finite number" in text):
        return "diverged"
    if "end of the stroke" in text:
        return "end_of_stroke"
    return "fmu_error"


def judge(figures: dict, criteria: Criteria) -> tuple[str, float]:
    """The status of a run that reached its end, and the figure that tripped it (NaN if ok).

    Parameters
    ----------
    figures : dict
        ``APA``, ``SAT`` (entire run) and ``oscillation``.

    Returns
    -------
    tuple
    """
    for kind in KINDS.values():
        if not kind.crash and kind.tripped(figures, criteria):
            return kind.name, float(figures[kind.figure])
    return "ok", math.nan


def holds(t: np.ndarray, v_r: np.ndarray, criteria: Criteria) -> np.ndarray:
    """The detector's window in the holds of the reference (y_r' exactly zero): the last ``hold_window`` s of
    every hold that lasts long enough, ending 1 / ``highpass`` s before the hold does (the zero-phase filter
    spreads what follows, the next transition or the record's end, that far back).

    Returns
    -------
    numpy.ndarray
        A boolean mask over the samples (all False for a reference without holds).
    """
    t, v_r = np.asarray(t, dtype=float), np.asarray(v_r, dtype=float)
    margin = 1.0 / criteria.highpass
    mask = np.zeros(len(t), dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], (v_r == 0.0).astype(np.int8), [0]))))
    for start, stop in zip(edges[::2], edges[1::2]):
        end = t[stop - 1] - margin
        if end - t[start] >= criteria.hold_window:
            mask[start:stop] |= (t[start:stop] > end - criteria.hold_window) & (t[start:stop] <= end)
    return mask


@functools.lru_cache(maxsize=16)
def _highpass(cutoff: float, rate: float) -> np.ndarray:
    from scipy.signal import butter
    return butter(2, cutoff, btype="highpass", fs=rate, output="sos")


def oscillation(t, v, v_r, criteria: Criteria, period: float | None = None) -> float:
    """The detector (see the module): RMS [m/s] of the high-passed velocity error in the holds, or, without holds,
    of its part that does not repeat with the reference's ``period`` in the steady state.

    Returns
    -------
    float
        NaN where the run has no window (no holds, and no two whole periods in the steady state).
    """
    from scipy.signal import sosfiltfilt
    t, v, v_r = (np.asarray(a, dtype=float) for a in (t, v, v_r))
    if len(t) < 20:
        return math.nan
    dt = float(np.median(np.diff(t)))
    sos = _highpass(min(criteria.highpass, 0.45 / dt), 1.0 / dt)
    filtered = sosfiltfilt(sos, v - v_r)
    in_holds = holds(t, v_r, criteria)
    if in_holds.any():
        return float(np.sqrt(np.mean(filtered[in_holds] ** 2)))
    if period is None or not period > 0:
        return math.nan
    per = int(round(period / dt))
    # the filter runs backwards too: in the record's last 1/highpass s it misses what would come after
    steady = filtered[(t >= criteria.steady_start) & (t <= t[-1] - 1.0 / criteria.highpass)]
    n = len(steady) // per if per > 0 else 0
    if n < 2:
        return math.nan
    cycles = steady[:n * per].reshape(n, per)
    residual = cycles - cycles.mean(axis=0)
    return float(np.sqrt(np.mean(residual ** 2) * n / (n - 1)))


class TrackingMonitor:
    """A sink of the master that ends a run once its tracking is lost: |y_r - y| above ``apa`` at any sample
    (the run's APA can then only be above it).  For searches, where a failed run counts only as failed.

    ``worst`` is the largest |y_r - y| seen, ``at`` the time it first went beyond ``apa``.
    """

    max_chunk = 500  # rows at least every 0.5 s at 1 ms: a lost run ends within half a second

    def __init__(self, apa: float):
        self.apa, self.worst, self.at = apa, 0.0, math.nan

    #: what it reads of the rows (the master reads nothing else for it)
    reads = ("y_r", "y")

    def open(self, signals, meta) -> None:
        """Find the reference's and the position's columns."""
        names = [s.name for s in signals]
        self._columns = names.index("y_r"), names.index("y")

    def write(self, times, rows) -> bool:
        """Take rows; True (end the run) once tracking is lost.

        Returns
        -------
        bool
        """
        rows = np.asarray(rows)
        if len(rows) == 0:
            return False
        error = np.abs(rows[:, self._columns[0]] - rows[:, self._columns[1]])
        self.worst = max(self.worst, float(error.max()))
        if self.worst > self.apa:
            if math.isnan(self.at):
                self.at = float(np.asarray(times)[np.argmax(error > self.apa)])
            return True
        return False

    def close(self, meta, error) -> None:
        """Nothing to release."""
