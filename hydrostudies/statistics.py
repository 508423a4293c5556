"""Statistics of a study that count its failures and say how sure they are.

* :func:`clopper_pearson` and :func:`wilson`: 95 % intervals of a failure rate (0 of 1000 has an upper bound);
* :func:`censored_quantile` and :func:`bootstrap_quantile`: a quantile of a criterion over every run, the
  failed ones ranked worst (+inf), and its percentile-bootstrap interval;
* :func:`spearman`: the rank correlation with its Fisher-z interval, refused (NaN) below :data:`MIN_SAMPLES`;
* :func:`binned_rates`: a failure rate in bins of a factor, each with its interval;
* :func:`sobol_design` and :func:`sobol_indices`: SALib's Saltelli design and Sobol indices (first order and
  total) with their confidence intervals.

Every random draw is seeded: the same study gives the same figures.
"""
from __future__ import annotations

import functools
import math

import numpy as np

#: The interval's coverage.
LEVEL = 0.95
#: Rank correlations and their intervals need at least this many runs.
MIN_SAMPLES = 10
#: Bootstrap resamples.
RESAMPLES = 1000


# scipy.stats' quantile functions take some 100 microseconds a call, and a study's spec curves ask for thousands
# of intervals of a few distinct counts: each is computed once a process
@functools.lru_cache(maxsize=4096)
def clopper_pearson(failures: int, runs: int, level: float = LEVEL) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a binomial rate: conservative, never shorter than ``level``.

    Returns
    -------
    tuple of float
        (low, high); (nan, nan) for no runs.
    """
    from scipy.stats import beta
    if runs <= 0:
        return math.nan, math.nan
    alpha = 1.0 - level
    low = 0.0 if failures == 0 else float(beta.ppf(alpha / 2, failures, runs - failures + 1))
    high = 1.0 if failures == runs else float(beta.ppf(1 - alpha / 2, failures + 1, runs - failures))
    return low, high


def wilson(failures: int, runs: int, level: float = LEVEL) -> tuple[float, float]:
    """The Wilson score interval of a binomial rate.

    Returns
    -------
    tuple of float
    """
    if runs <= 0:
        return math.nan, math.nan
    z = _normal_quantile(0.5 + level / 2)
    p = failures / runs
    centre = (p + z * z / (2 * runs)) / (1 + z * z / runs)
    half = z / (1 + z * z / runs) * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs))
    return max(0.0, centre - half), min(1.0, centre + half)


@functools.lru_cache(maxsize=64)
def _normal_quantile(q: float) -> float:
    from scipy.stats import norm
    return float(norm.ppf(q))


def censored(values, failed) -> np.ndarray:
    """The values with every failed run at +inf: ranked worst by every quantile and rank.

    Returns
    -------
    numpy.ndarray
    """
    x = np.array(values, dtype=float)
    x[np.asarray(failed, dtype=bool)] = math.inf
    return x


def censored_quantile(x: np.ndarray, q: float) -> float:
    """The q-quantile (0..1) of ``x`` where +inf marks a failure: inf if the quantile falls among the failures.

    The empirical quantile by the lower order statistic (numpy's ``inverted_cdf``), so that a quantile is a
    value some run had, or a failure.

    Returns
    -------
    float
    """
    x = np.asarray(x, dtype=float)
    if len(x) == 0:
        return math.nan
    return float(np.quantile(x, q, method="inverted_cdf"))


def bootstrap_quantile(x: np.ndarray, q: float, level: float = LEVEL, resamples: int = RESAMPLES,
                       seed: int = 0) -> tuple[float, float]:
    """A percentile-bootstrap interval of :func:`censored_quantile` (failures counted, at +inf).

    Returns
    -------
    tuple of float
        (low, high); inf where the quantile falls among the failures.
    """
    return bootstrap_quantiles(x, (q,), level, resamples, seed)[0]


def bootstrap_quantiles(x: np.ndarray, qs, level: float = LEVEL, resamples: int = RESAMPLES,
                        seed: int = 0) -> list[tuple[float, float]]:
    """:func:`bootstrap_quantile` of several quantiles from the same resamples (each resample sorted once).

    Returns
    -------
    list of tuple
        One (low, high) per quantile; (nan, nan) with fewer than 2 values.
    """
    x = np.asarray(x, dtype=float)
    if len(x) < 2:
        return [(math.nan, math.nan) for _ in qs]
    rng = np.random.default_rng(seed)
    resampled = np.sort(x[rng.integers(0, len(x), size=(resamples, len(x)))], axis=1)
    alpha = 1.0 - level
    out = []
    for q in qs:
        # the inverted-cdf quantile of a sorted sample of n: its ceil(q n)-th value
        estimates = resampled[:, min(max(math.ceil(q * len(x) - 1e-9) - 1, 0), len(x) - 1)]
        low, high = np.quantile(estimates, [alpha / 2, 1 - alpha / 2], method="inverted_cdf")
        out.append((float(low), float(high)))
    return out


def spearman(x, y, level: float = LEVEL, minimum: int = MIN_SAMPLES) -> dict:
    """Spearman's rank correlation of x and y (ties by their mean rank, +inf a rank above all), with the
    Fisher-z interval (standard error 1.06 / sqrt(n - 3), Fieller, Hartley and Pearson 1957).

    Returns
    -------
    dict
        ``rho``, ``low``, ``high``, ``n``; NaN (refused) with fewer than ``minimum`` runs or a constant.
    """
    from scipy.stats import norm, rankdata
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = ~(np.isnan(x) | np.isnan(y))
    x, y = x[keep], y[keep]
    n = len(x)
    out = {"rho": math.nan, "low": math.nan, "high": math.nan, "n": n}
    if n < minimum:
        return out
    rx, ry = rankdata(x), rankdata(y)
    if np.ptp(rx) == 0 or np.ptp(ry) == 0:
        return out
    rho = float(np.corrcoef(rx, ry)[0, 1])
    z, se = math.atanh(max(-0.999999, min(0.999999, rho))), 1.06 / math.sqrt(n - 3)
    half = float(norm.ppf(0.5 + level / 2)) * se
    out.update(rho=rho, low=math.tanh(z - half), high=math.tanh(z + half))
    return out


def binned_rates(factor, failed, bins: int = 5) -> list[dict]:
    """The failure rate in ``bins`` bins of equal count along a factor, each with its Clopper-Pearson interval.

    Returns
    -------
    list of dict
        ``low`` and ``high`` edges of the bin, ``runs``, ``failures``, ``rate``, ``ci``.
    """
    factor, failed = np.asarray(factor, dtype=float), np.asarray(failed, dtype=bool)
    if len(factor) == 0:
        return []
    edges = np.unique(np.quantile(factor, np.linspace(0, 1, bins + 1)))
    out = []
    for k in range(len(edges) - 1):
        inside = (factor >= edges[k]) & ((factor < edges[k + 1]) if k < len(edges) - 2 else (factor <= edges[k + 1]))
        n, f = int(inside.sum()), int(failed[inside].sum())
        out.append({"low": float(edges[k]), "high": float(edges[k + 1]), "runs": n, "failures": f,
                    "rate": f / n if n else math.nan, "ci": clopper_pearson(f, n)})
    return out


def sobol_problem(names) -> dict:
    """SALib's problem of ``names``, each on [0, 1] (a study maps the unit values through its factors' quantiles).

    Returns
    -------
    dict
    """
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def sobol_design(names, base: int, seed: int) -> np.ndarray:
    """Saltelli's design for Sobol indices (first order and total) of ``names``: ``base`` x (D + 2) points in the
    unit cube (SALib's Sobol sequence, scrambled with ``seed``; no second-order indices, which would double it).

    Returns
    -------
    numpy.ndarray
    """
    check_sobol_base(base)
    from SALib.sample import sobol  # a second to import (with pandas): after the check, so that an error is quick
    return sobol.sample(sobol_problem(names), base, calc_second_order=False, scramble=True, seed=seed)


def check_sobol_base(base: int) -> None:
    """A ValueError unless ``base`` is a base size of :func:`sobol_design`: a power of 2, at least 2."""
    if base < 2 or base & (base - 1):
        raise ValueError(f"the Sobol design's base size {base} must be a power of 2 (at least 2)")


def design_size(names, base: int) -> int:
    """How many points :func:`sobol_design` makes.

    Returns
    -------
    int
    """
    return base * (len(names) + 2)


def sobol_indices(names, values, seed: int = 0) -> dict:
    """First-order and total Sobol indices of ``values`` (over the points of :func:`sobol_design`, in order), with
    SALib's bootstrap confidence half-widths.

    Returns
    -------
    dict
        name -> ``{"S1", "S1_conf", "ST", "ST_conf"}``.
    """
    import warnings

    from SALib.analyze import sobol
    y = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(y)) or np.ptp(y) == 0:
        return {n: {"S1": math.nan, "S1_conf": math.nan, "ST": math.nan, "ST_conf": math.nan} for n in names}
    with warnings.catch_warnings():  # SALib warns of a constant subset of the runs; the intervals show it
        warnings.simplefilter("ignore")
        result = sobol.analyze(sobol_problem(names), y, calc_second_order=False, seed=seed, print_to_console=False)
    return {n: {"S1": float(result["S1"][j]), "S1_conf": float(result["S1_conf"][j]), "ST": float(result["ST"][j]),
                "ST_conf": float(result["ST_conf"][j])} for j, n in enumerate(names)}
