"""The comparison criteria of Bonchis et al. (2002), each declared once (docs/criteria.md).

:data:`CRITERIA` is the registry: every table, CSV, figure and report of the
studies iterates over it, so a new criterion is one :class:`Criterion` here.
Three kinds:

* ``"run"``: a function of one run's recorded signals over a window
  t_s <= t <= T (APA, MPA, WPA, SAT);
* ``"robustness"``: relates a criterion of the nominal run to the same run
  with the supply pressure halved (RI);
* ``"composite"``: relates a controller's criteria to the reference
  controller's, the PI (CI).

Integrals are by the trapezoidal rule over the samples, so the values do not
depend on the sampling (beyond its accuracy) and hold for non-uniform grids.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

#: The windows of the criteria: the entire run, and the steady state from 10 s (Bonchis et al.).
WINDOWS = {"entire": 0.0, "steady": 10.0}


def _check_record(t, signals) -> tuple:
    """``t`` and each of ``signals`` as float arrays, refused unless 1-d, of one length, ``t`` strictly
    increasing."""
    t = np.asarray(t, dtype=float)
    signals = [np.asarray(x, dtype=float) for x in signals]
    if t.ndim != 1 or any(x.shape != t.shape for x in signals):
        raise ValueError("time and signal must be 1-d arrays of the same length")
    if not np.all(np.diff(t) > 0):
        raise ValueError("time must increase strictly")
    return t, signals


def _cut(t, signals, t_s) -> tuple:
    """The window t_s <= t of a checked record: its times and each signal's values there."""
    if not t[0] <= t_s < t[-1]:
        raise ValueError(f"window start t_s = {t_s} s lies outside the record [{t[0]}, {t[-1]}] s")
    inside = t >= t_s
    # the window begins exactly at t_s: interpolate the first point where t_s falls between samples
    if t_s not in t:
        k = np.searchsorted(t, t_s)
        return (np.concatenate(([t_s], t[inside])),
                *(np.concatenate(([x[k - 1] + (x[k] - x[k - 1]) * (t_s - t[k - 1]) / (t[k] - t[k - 1])], x[inside]))
                  for x in signals))
    return (t[inside], *(x[inside] for x in signals))


def _window(t, x, t_s):
    t, (x,) = _check_record(t, [x])
    return _cut(t, [x], t_s)


def _apa(w) -> float:
    return float(np.max(np.abs(w)))


def _mpa(tw, w) -> float:
    return float(np.trapezoid(np.abs(w), tw) / (tw[-1] - tw[0]))


def _wpa(tw, w, t_s) -> float:
    weight = tw - t_s
    return float(np.trapezoid(weight * np.abs(w), tw) / np.trapezoid(weight, tw))


def _sat(tw, w, x_max, rtol) -> float:
    at_limit = (np.abs(w) >= x_max * (1.0 - rtol)).astype(float)
    # each sample interval counts as saturated by the mean of its ends
    return float(np.trapezoid(at_limit, tw) / (tw[-1] - tw[0]))


def _has_limit(x_max: float) -> bool:
    """False where the spool limit is NaN (a plant that gives none: no SAT); refused where it is not positive."""
    if math.isnan(x_max):
        return False
    if not x_max > 0:
        raise ValueError(f"spool limit x_max = {x_max} m must be > 0")
    return True


def apa(t, e, t_s: float = 0.0) -> float:
    """Absolute positioning accuracy: max |e| over the window.

    Returns
    -------
    float
    """
    return _apa(_window(t, e, t_s)[1])


def mpa(t, e, t_s: float = 0.0) -> float:
    """Mean positioning accuracy: (1/(T - t_s)) integral |e| dt.

    Returns
    -------
    float
    """
    return _mpa(*_window(t, e, t_s))


def wpa(t, e, t_s: float = 0.0) -> float:
    """Weighted positioning accuracy: integral (t - t_s)|e| dt / integral (t - t_s) dt.

    Returns
    -------
    float
    """
    return _wpa(*_window(t, e, t_s), t_s)


def sat(t, x_v, x_max: float, t_s: float = 0.0, rtol: float = 1e-6) -> float:
    """Saturation index: the fraction of the window with the spool at its limit, |x_v| >= x_max (1 - rtol).

    Returns
    -------
    float
        NaN where the limit is NaN: a plant that gives no spool position or limit (a foreign one) has no SAT.
    """
    return _sat(*_window(t, x_v, t_s), x_max, rtol) if _has_limit(x_max) else math.nan


def ri(mpa_nominal: float, mpa_reduced: float) -> float:
    """Robustness index: relative change of MPA when the supply pressure is halved.

    Returns
    -------
    float
    """
    if not mpa_nominal > 0:
        raise ValueError(f"nominal MPA {mpa_nominal} must be > 0 to relate a change to it")
    return float((mpa_reduced - mpa_nominal) / mpa_nominal)


def ci(values: dict, reference: dict) -> float:
    """Composite index: the mean of APA, MPA, WPA and 1 + RI, each divided by its value for ``reference``.

    1 for the reference controller (the PI); below 1 is better.  SAT is left
    out because the reference may never saturate.

    Returns
    -------
    float
    """
    ratios = [values[k] / reference[k] for k in ("APA", "MPA", "WPA")]
    ratios.append((1.0 + values["RI"]) / (1.0 + reference["RI"]))
    return float(np.mean(ratios))


@dataclass(frozen=True)
class Run:
    """What the run criteria read: the sample times, the tracking error, the spool opening and its limit.

    :meth:`window` cuts the record once per window for every criterion of it (the record checked once).
    """

    t: np.ndarray
    e: np.ndarray
    x_v: np.ndarray
    x_max: float
    _windows: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @functools.cached_property
    def _record(self) -> tuple:
        """The times, error and spool opening as checked arrays (once)."""
        return _check_record(self.t, [self.e, self.x_v])

    def window(self, t_s: float) -> tuple:
        """The window t_s <= t: its times, the error and the spool opening there (as :func:`apa` and the others
        cut it, the same values).

        Returns
        -------
        (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        """
        if t_s not in self._windows:
            self._windows[t_s] = _cut(*self._record, t_s)
        return self._windows[t_s]


@dataclass(frozen=True)
class Criterion:
    """One criterion of the registry.

    Parameters
    ----------
    name : str
        As in the tables (``MPA``).
    title : str
        The words (``mean positioning accuracy``).
    unit : str
        SI unit of the value.
    kind : {"run", "robustness", "composite"}
    compute : callable
        ``run``: ``(Run, t_s) -> value``; ``robustness``: ``(nominal values, reduced values) -> value``;
        ``composite``: ``(values, reference controller's values) -> value``.
    definition : str
        The formula, for the report.
    shown : (str, float)
        The unit of the tables and its factor (mm for lengths).
    figure : bool
        A bar chart like the paper's figures 11 to 13.
    """

    name: str
    title: str
    unit: str
    kind: str
    compute: Callable
    definition: str
    shown: tuple[str, float] = ("", 1.0)
    figure: bool = False

    def show(self, value: float) -> str:
        """The value in the unit of the tables, four significant digits.

        Returns
        -------
        str
        """
        return f"{self.shown[1] * value:.4g}"

    @property
    def heading(self) -> str:
        """The column heading with the unit of the tables.

        Returns
        -------
        str
        """
        return f"{self.name} [{self.shown[0]}]" if self.shown[0] else self.name


def _run_sat(run: Run, t_s: float, rtol: float = 1e-6) -> float:
    """:func:`sat` of a run's window."""
    if not _has_limit(run.x_max):
        return math.nan
    tw, _, x_v = run.window(t_s)
    return _sat(tw, x_v, run.x_max, rtol)


CRITERIA: dict[str, Criterion] = {c.name: c for c in (
    Criterion("APA", "absolute positioning accuracy", "m", "run", lambda r, t_s: _apa(r.window(t_s)[1]),
              "max over the window of |e(t)|", ("mm", 1e3), figure=True),
    Criterion("MPA", "mean positioning accuracy", "m", "run", lambda r, t_s: _mpa(*r.window(t_s)[:2]),
              "(1/(T - t_s)) ∫ |e| dt", ("mm", 1e3), figure=True),
    Criterion("WPA", "weighted positioning accuracy", "m", "run", lambda r, t_s: _wpa(*r.window(t_s)[:2], t_s),
              "∫ (t - t_s) |e| dt / ∫ (t - t_s) dt", ("mm", 1e3), figure=True),
    Criterion("SAT", "saturation index", "1", "run", lambda r, t_s: _run_sat(r, t_s),
              "fraction of the window with |x_v| at the spool limit (within 1e-6 relative)", ("", 1.0)),
    Criterion("RI", "robustness index", "1", "robustness", lambda nominal, reduced: ri(nominal["MPA"], reduced["MPA"]),
              "(MPA with the supply pressure halved - MPA) / MPA", ("", 1.0)),
    Criterion("CI", "composite index", "1", "composite", ci,
              "mean of APA/APA_PI, MPA/MPA_PI, WPA/WPA_PI and (1 + RI)/(1 + RI_PI)", ("", 1.0)),
)}


def of_kind(kind: str) -> list[Criterion]:
    """The criteria of one kind, in registry order.

    Returns
    -------
    list of Criterion
    """
    return [c for c in CRITERIA.values() if c.kind == kind]


def run_criteria(run: Run, t_s: float) -> dict:
    """Every run criterion of one window.

    Returns
    -------
    dict
        Name -> value.
    """
    return {c.name: c.compute(run, t_s) for c in of_kind("run")}


def with_robustness(values: dict, reduced: dict | None) -> dict:
    """``values`` (the run criteria of one controller, reference and window) with the robustness criteria,
    from ``reduced``, the same with the supply pressure halved (NaN without it).

    Returns
    -------
    dict
    """
    out = dict(values)
    for c in of_kind("robustness"):
        try:
            out[c.name] = c.compute(values, reduced) if reduced else float("nan")
        except (ValueError, ZeroDivisionError):
            out[c.name] = float("nan")
    return out


def with_composite(values: dict, reference: dict | None) -> dict:
    """``values`` (run and robustness criteria) with the composite criteria relative to ``reference``.

    Returns
    -------
    dict
    """
    out = dict(values)
    inputs = [k for k in values if CRITERIA[k].kind != "composite"]
    for c in of_kind("composite"):
        finite = reference is not None and all(np.isfinite(d.get(k, np.nan)) for d in (values, reference)
                                               for k in inputs)
        out[c.name] = c.compute(values, reference) if finite else float("nan")
    return out
