"""Comparison criteria of Bonchis et al. (2002) on recorded signals (docs/criteria.md).

Every function takes the sample times ``t`` and the signal over them and a
window start ``t_s``; the window is t_s <= t <= t[-1].  Integrals are by the
trapezoidal rule over the samples, so the values do not depend on the
sampling (beyond its accuracy) and hold for non-uniform time grids.
"""
from __future__ import annotations

import numpy as np

#: Criteria with their units, for tables.
UNITS = {"APA": "m", "MPA": "m", "WPA": "m", "SAT": "1", "RI": "1", "CI": "1"}


def _window(t, x, t_s):
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or t.shape != x.shape:
        raise ValueError("time and signal must be 1-d arrays of the same length")
    if not np.all(np.diff(t) > 0):
        raise ValueError("time must increase strictly")
    if not t[0] <= t_s < t[-1]:
        raise ValueError(f"window start t_s = {t_s} s lies outside the record [{t[0]}, {t[-1]}] s")
    inside = t >= t_s
    # the window begins exactly at t_s: interpolate the first point where t_s falls between samples
    if t_s not in t:
        k = np.searchsorted(t, t_s)
        x_s = x[k - 1] + (x[k] - x[k - 1]) * (t_s - t[k - 1]) / (t[k] - t[k - 1])
        return np.concatenate(([t_s], t[inside])), np.concatenate(([x_s], x[inside]))
    return t[inside], x[inside]


def apa(t, e, t_s: float = 0.0) -> float:
    """Absolute positioning accuracy: max |e| over the window."""
    _, w = _window(t, e, t_s)
    return float(np.max(np.abs(w)))


def mpa(t, e, t_s: float = 0.0) -> float:
    """Mean positioning accuracy: (1/(T - t_s)) integral |e| dt."""
    tw, w = _window(t, e, t_s)
    return float(np.trapezoid(np.abs(w), tw) / (tw[-1] - tw[0]))


def wpa(t, e, t_s: float = 0.0) -> float:
    """Weighted positioning accuracy: integral (t - t_s)|e| dt / integral (t - t_s) dt."""
    tw, w = _window(t, e, t_s)
    weight = tw - t_s
    return float(np.trapezoid(weight * np.abs(w), tw) / np.trapezoid(weight, tw))


def sat(t, x_v, x_max: float, t_s: float = 0.0, rtol: float = 1e-6) -> float:
    """Saturation index: the fraction of the window with the spool at its limit |x_v| >= x_max (1 - rtol)."""
    if not x_max > 0:
        raise ValueError(f"spool limit x_max = {x_max} m must be > 0")
    tw, w = _window(t, x_v, t_s)
    at_limit = (np.abs(w) >= x_max * (1.0 - rtol)).astype(float)
    # each sample interval counts as saturated by the mean of its ends
    return float(np.trapezoid(at_limit, tw) / (tw[-1] - tw[0]))


def ri(mpa_nominal: float, mpa_reduced: float) -> float:
    """Robustness index: relative change of MPA when the supply pressure is halved."""
    if not mpa_nominal > 0:
        raise ValueError(f"nominal MPA {mpa_nominal} must be > 0 to relate a change to it")
    return float((mpa_reduced - mpa_nominal) / mpa_nominal)


def ci(values: dict, reference: dict) -> float:
    """Composite index: the mean of APA, MPA, WPA and 1 + RI, each divided by its value for ``reference``.

    1 for the reference controller (the PI); below 1 is better.  SAT is left
    out because the reference may never saturate.
    """
    ratios = [values[k] / reference[k] for k in ("APA", "MPA", "WPA")]
    ratios.append((1.0 + values["RI"]) / (1.0 + reference["RI"]))
    return float(np.mean(ratios))
