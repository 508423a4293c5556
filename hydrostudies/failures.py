"""When a run has failed, as a control engineer means it: the loop lost control.  The kinds, their limits and
the oscillation detector.

A run **fails** when control is lost:

* it crashes: an adaptive or control law that diverged (the controller says so, or one of its outputs, an
  estimate or the command, leaves its physical range), the end of the stroke, any other FMU error, a foreign
  FMU's binary that crashed or hung in its sandbox (:mod:`hydrostudies.isolation`);
* it runs away: the position error beyond ``divergence`` (default 25 mm, half the references' amplitude) at
  any time, where no controller in control ever is (the worst tracking of the default studies is some 8 mm);
* it oscillates: a sustained oscillation (a limit cycle, or chatter) of at least ``oscillation`` peak to peak
  (default 10 µm: ten steps of the position sensor's 1 µm resolution, 0.02 % of the ±50 mm reference), found
  by :func:`oscillation`;
* it saturates: the spool at its limit for more than ``saturation`` of the run (default 5 %).

Accuracy is not a failure: a run that tracks within 8 mm where a spec asks for 5 has not lost control; how
many plants meet a spec is a *spec curve* (:mod:`hydrostudies.verdict`), reported at every level.

:data:`KINDS` is the registry of the kinds, in the order a run is judged: a run's ``status`` is the first that
it trips (``ok`` if none), and the figure that tripped it is kept beside it.  The limits are a spec's
``[failure]`` table (:class:`Criteria`), the same in the robustness study, the comparison and the tuning.

The oscillation detector looks at the position error e = y_r - y and counts its *swings*: moves between
turning points of at least ``oscillation`` (a hysteresis, so that nothing below the floor counts):

* in the holds of the reference (y_r' exactly zero), each hold from ``settle`` s after it starts: a hold
  oscillates where it has at least two swings (a whole cycle) and its last swing is at least half its first
  (not a decaying settle, nor a single overshoot); the run oscillates where at least ``sustained`` of its
  holds do, the last hold among them (a burst in the first hold only, then still, is not sustained);
* without holds (a sine): the error after a zero-phase high-pass at ``highpass`` Hz (the reference's own
  frequency and its first harmonics out), over the steady state (t >= ``steady_start``), half-period by
  half-period between the reference's reversals: a half-period oscillates where its last 40 % still holds a
  whole cycle of swings, at least a third of the median swing of its first 40 %.  The friction's glitch at
  each reversal rings and decays (BS1's at 5.5 Hz falls from 0.4 to 0.04 mm in half a period), so it fails
  that test; a limit cycle passes it whatever its frequency, a harmonic of the reference's included.  The run
  oscillates where at least ``sustained`` of its half-periods do (windows of ``window`` s where the
  reference does not reverse).

It reports the amplitude (the median swing, m peak to peak) and the frequency (Hz) of what it found.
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
    """The limits of a loss of control and the detector's settings (SI units)."""

    divergence: float = 25e-3      # m: the position error beyond it, at any time, is a runaway
    oscillation: float = 10e-6     # m peak to peak: the floor of a limit cycle (and the detector's hysteresis)
    saturation: float = 0.05       # 1: saturated above it (SAT of the entire run)
    highpass: float = 5.0          # Hz: the detector's high-pass on a reference without holds
    settle: float = 0.2            # s: the start of each hold the detector leaves to the transition's settling
    sustained: float = 0.5         # 1: the share of the holds (or windows) that must oscillate
    window: float = 0.25           # s: the windows of the detector on a reference without holds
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
            if key == "sustained" and value > 1:
                raise CriteriaError(f"{source}: sustained = {value!r} is a share, within (0, 1]")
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

    def limit(self, criteria: Criteria) -> float | None:
        """The limit its figure must pass (None for a crash, which has no figure).

        Returns
        -------
        float or None
        """
        return {"runaway": criteria.divergence, "limit_cycle": criteria.oscillation,
                "saturated": criteria.saturation}.get(self.name)

    def tripped(self, figures: dict, criteria: Criteria) -> bool:
        """Whether a run that reached its end trips this kind.

        Returns
        -------
        bool
        """
        threshold = self.limit(criteria)
        value = figures.get(self.figure, math.nan)
        return threshold is not None and math.isfinite(value) and value > threshold


#: The failure kinds, in the order a run is judged (the crashes first, by their message).
KINDS = {k.name: k for k in (
    Kind("diverged", "an adaptive or control law diverged", crash=True),
    Kind("end_of_stroke", "the piston reached the end of its stroke", crash=True),
    Kind("fmu_error", "an FMU refused a call or failed", crash=True),
    Kind("fmu_crashed", "a foreign FMU's binary crashed (a signal ended the sandbox that ran it)", crash=True),
    Kind("fmu_hung", "a foreign FMU did not return within the run's time limit", crash=True),
    Kind("runaway", "the position ran away from the reference: |y_r - y| beyond the divergence limit", "APA", "m"),
    Kind("limit_cycle", "a sustained oscillation (a limit cycle, or chatter) in the holds or the steady state",
         "oscillation", "m"),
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
        ``APA``, ``SAT`` (entire run) and ``oscillation`` (the detector's amplitude, m peak to peak).

    Returns
    -------
    tuple
    """
    for kind in KINDS.values():
        if not kind.crash and kind.tripped(figures, criteria):
            return kind.name, float(figures[kind.figure])
    return "ok", math.nan


@dataclass(frozen=True)
class Oscillation:
    """What the detector found: a sustained oscillation's ``amplitude`` (m peak to peak, the median swing) and
    ``frequency`` (Hz); 0 and NaN where nothing is sustained; NaN and NaN where the run has no window."""

    amplitude: float
    frequency: float
    where: str = ""  # "holds" or "steady state"

    def describe(self) -> str:
        """``9.8 Hz, 0.35 mm peak to peak in the holds``.

        Returns
        -------
        str
        """
        return f"{self.frequency:.3g} Hz, {1e3 * self.amplitude:.3g} mm peak to peak in the {self.where}"


def turning_points(x, hysteresis: float) -> np.ndarray:
    """The turning points of ``x``: each a local extremum that the signal then leaves by at least ``hysteresis``
    (so that wiggles below it do not count).  The first point returned may be where ``x`` starts.

    Returns
    -------
    numpy.ndarray
        Their indices into ``x``, in order.
    """
    x = np.asarray(x, dtype=float)
    if len(x) < 3:
        return np.zeros(0, dtype=int)
    slope = np.sign(np.diff(x))
    moving = np.flatnonzero(slope)
    if len(moving) == 0:
        return np.zeros(0, dtype=int)
    turns = moving[1:][slope[moving[1:]] != slope[moving[:-1]]]
    candidates = np.concatenate(([0], turns, [len(x) - 1]))  # every local extremum, and both ends
    v = x[candidates]
    out, direction, low, high, extreme = [], 0, 0, 0, 0
    for k in range(1, len(v)):
        if direction == 0:  # until the first move of the hysteresis: which way it goes
            low = k if v[k] < v[low] else low
            high = k if v[k] > v[high] else high
            if v[high] - v[low] >= hysteresis:
                out.append(candidates[min(low, high)])
                direction, extreme = (1, high) if high > low else (-1, low)
        elif direction > 0:
            if v[k] >= v[extreme]:
                extreme = k
            elif v[extreme] - v[k] >= hysteresis:
                out.append(candidates[extreme])
                direction, extreme = -1, k
        else:
            if v[k] <= v[extreme]:
                extreme = k
            elif v[k] - v[extreme] >= hysteresis:
                out.append(candidates[extreme])
                direction, extreme = 1, k
    return np.array(out, dtype=int)


def hold_windows(t: np.ndarray, v_r: np.ndarray, criteria: Criteria) -> list[tuple[int, int]]:
    """The detector's windows in the holds of the reference (y_r' exactly zero): each hold from ``settle`` s
    after it starts to its end, where it lasts at least a second more.

    Returns
    -------
    list of (start, stop)
        Index ranges into ``t``.
    """
    t, v_r = np.asarray(t, dtype=float), np.asarray(v_r, dtype=float)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], (v_r == 0.0).astype(np.int8), [0]))))
    out = []
    for start, stop in zip(edges[::2], edges[1::2]):
        first = int(np.searchsorted(t, t[start] + criteria.settle))
        if first < stop and t[stop - 1] - t[first] >= 1.0:
            out.append((first, stop))
    return out


def _swings(e: np.ndarray, criteria: Criteria) -> tuple[np.ndarray, np.ndarray]:
    """The turning points of a window of ``e`` (its start dropped) and its swings, the first of them the partial
    one from the window's start to its first turning point."""
    points = turning_points(e, criteria.oscillation)
    points = points[points > 0]
    if len(points) == 0:
        return points, np.zeros(0)
    return points, np.abs(np.diff(e[np.concatenate(([0], points))]))


def _hold_oscillation(e: np.ndarray, t: np.ndarray, criteria: Criteria):
    """(amplitude, frequency) of one hold's oscillation, or None where it has none: fewer than two turning points
    (a whole swing between them), or a last swing below half the largest before it (the window's partial first
    swing included: a settle that decays is large first)."""
    points, swings = _swings(e, criteria)
    if len(points) < 2 or swings[-1] < 0.5 * swings[:-1].max():
        return None
    return float(np.median(swings[1:])), float((len(points) - 1) / (2.0 * (t[points[-1]] - t[points[0]])))


def _late_oscillation(f: np.ndarray, t: np.ndarray, criteria: Criteria):
    """(amplitude, frequency) of what still oscillates in the late part of a half-period of a sine (between two
    reversals), or None: fewer than a whole cycle there, or less than a third of what the early part holds (the
    friction's glitch at the reversal, ringing and decaying)."""
    n = len(f)
    early, late = f[:int(0.4 * n)], f[int(0.6 * n):]
    points, swings = _swings(late, criteria)
    if len(points) < 3:
        return None
    amplitude = float(np.median(swings[1:]))
    _, before = _swings(early, criteria)
    if before.size and amplitude < float(np.median(before)) / 3.0:
        return None
    times = t[int(0.6 * n):]
    return amplitude, float((len(points) - 1) / (2.0 * (times[points[-1]] - times[points[0]])))


@functools.lru_cache(maxsize=16)
def _highpass(cutoff: float, rate: float) -> np.ndarray:
    from scipy.signal import butter
    return butter(2, cutoff, btype="highpass", fs=rate, output="sos")


def oscillation(t, e, v_r, criteria: Criteria, period: float | None = None) -> Oscillation:
    """The detector (see the module) on the position error ``e`` = y_r - y, given the reference's velocity
    ``v_r`` (its holds) and, for a reference without holds, its ``period`` (None: the steady state anyway).

    Returns
    -------
    Oscillation
    """
    t, e, v_r = (np.asarray(a, dtype=float) for a in (t, e, v_r))
    if len(t) < 20:
        return Oscillation(math.nan, math.nan)
    windows = hold_windows(t, v_r, criteria)
    if windows:
        found = [_hold_oscillation(e[a:b], t[a:b], criteria) for a, b in windows]
        oscillating = [f for f in found if f is not None]
        if found[-1] is None or len(oscillating) < criteria.sustained * len(found):
            return Oscillation(0.0, math.nan, "holds")
        return Oscillation(float(np.median([f[0] for f in oscillating])),
                           float(np.median([f[1] for f in oscillating])), "holds")
    from scipy.signal import sosfiltfilt
    dt = float(np.median(np.diff(t)))
    steady = (t >= criteria.steady_start) & (t <= t[-1] - 1.0 / criteria.highpass)
    if not steady.any() or t[steady][-1] - t[steady][0] < 2.0:
        return Oscillation(math.nan, math.nan)
    filtered = sosfiltfilt(_highpass(min(criteria.highpass, 0.45 / dt), 1.0 / dt), e)[steady]
    times, velocity = t[steady], v_r[steady]
    # the half-periods between the reference's reversals, where its velocity changes sign
    reversals = np.flatnonzero(np.diff(np.signbit(velocity).astype(np.int8)))
    if len(reversals) >= 3:
        spans = list(zip(reversals[:-1], reversals[1:]))
    else:  # no reversals to speak of: windows of ``window`` s
        size = max(int(round(criteria.window / dt)), 3)
        spans = [(a, a + size) for a in range(0, len(times) - size + 1, size)]
    found = [_late_oscillation(filtered[a:b], times[a:b], criteria) for a, b in spans]
    oscillating = [x for x in found if x is not None]
    if not oscillating or len(oscillating) < criteria.sustained * len(found):
        return Oscillation(0.0, math.nan, "steady state")
    frequency = float(np.median([x[1] for x in oscillating]))
    # the zero-phase high-pass's gain at that frequency, 1 / (1 + (f_c / f)^4), taken back out of the amplitude
    gain = 1.0 / (1.0 + (min(criteria.highpass, 0.45 / dt) / frequency) ** 4)
    return Oscillation(float(np.median([x[0] for x in oscillating])) / gain, frequency, "steady state")


class TrackingMonitor:
    """A sink of the master that ends a run once it has run away: |y_r - y| beyond ``limit`` (the divergence
    limit) at any sample, a failure whatever follows.  For searches, where a failed run counts only as failed.

    ``worst`` is the largest |y_r - y| seen, ``at`` the time it first went beyond ``limit``.
    """

    max_chunk = 500  # rows at least every 0.5 s at 1 ms: a lost run ends within half a second

    def __init__(self, limit: float):
        self.limit, self.worst, self.at = limit, 0.0, math.nan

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
        if self.worst > self.limit:
            if math.isnan(self.at):
                self.at = float(np.asarray(times)[np.argmax(error > self.limit)])
            return True
        return False

    def close(self, meta, error) -> None:
        """Nothing to release."""
