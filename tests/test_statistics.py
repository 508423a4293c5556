"""The statistics of the studies: intervals that cover, quantiles that count failures, Sobol indices that are right."""
import math

import numpy as np
import pytest

from hydrostudies import statistics


@pytest.mark.parametrize("runs, p", [(20, 0.02), (50, 0.1), (200, 0.3), (1000, 0.005)])
def test_failure_rate_intervals_cover_a_known_rate(runs, p):
    """Simulated studies of a Bernoulli with known p: Clopper-Pearson covers it at least 95 % of the time (it is
    exact, so conservative), Wilson close to 95 %."""
    failures = np.random.default_rng(runs).binomial(runs, p, size=2000)
    cover = {"clopper_pearson": 0, "wilson": 0}
    for f in failures:
        for name in cover:
            low, high = getattr(statistics, name)(int(f), runs)
            cover[name] += low <= p <= high
    assert cover["clopper_pearson"] / len(failures) >= 0.95 - 0.01  # 0.01: the simulation's own error
    assert 0.90 <= cover["wilson"] / len(failures) <= 0.99


def test_no_failure_in_many_runs_still_has_an_upper_bound():
    low, high = statistics.clopper_pearson(0, 1000)
    assert low == 0.0 and high == pytest.approx(1 - 0.025 ** (1 / 1000), rel=1e-9)  # about 3.7e-3, not 0
    assert statistics.wilson(0, 1000)[1] > 0.0 and statistics.clopper_pearson(1000, 1000) == (
        pytest.approx(0.025 ** (1 / 1000), rel=1e-9), 1.0)
    assert all(math.isnan(x) for x in statistics.clopper_pearson(0, 0))


def test_failures_rank_worst_in_every_quantile():
    x = statistics.censored([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0],
                            [False] * 8 + [True] * 2)
    assert statistics.censored_quantile(x, 0.5) == 5.0  # a value a run had
    assert statistics.censored_quantile(x, 0.8) == 8.0 and statistics.censored_quantile(x, 0.95) == math.inf
    ok_only = np.percentile([1, 2, 3, 4, 5, 6, 7, 8], 95)  # what leaving the failures out would show
    assert ok_only < 8.0


def test_the_bootstrap_interval_of_a_median_covers_it():
    rng = np.random.default_rng(3)
    cover = 0
    for k in range(300):
        x = rng.lognormal(0.0, 1.0, size=80)  # the median of lognormal(0, 1) is 1
        low, high = statistics.bootstrap_quantile(x, 0.5, resamples=400, seed=k)
        cover += low <= 1.0 <= high
    assert 0.90 <= cover / 300 <= 0.99
    with_failures = statistics.censored(np.arange(10.0), [False] * 7 + [True] * 3)
    assert statistics.bootstrap_quantiles(with_failures, (0.95,))[0][1] == math.inf


def test_a_rank_correlation_is_refused_on_few_runs_and_has_an_interval_that_covers():
    assert math.isnan(statistics.spearman([1, 2, 3], [3, 2, 1])["rho"])  # 3 samples: not -1.0
    rng = np.random.default_rng(5)
    cover = 0
    true = 6 / math.pi * math.asin(0.6 / 2)  # Spearman's rho of a bivariate normal of correlation 0.6
    for _ in range(400):
        x = rng.standard_normal(60)
        y = 0.6 * x + math.sqrt(1 - 0.36) * rng.standard_normal(60)
        s = statistics.spearman(x, y)
        cover += s["low"] <= true <= s["high"]
    assert 0.90 <= cover / 400 <= 0.99
    failed = statistics.spearman(np.arange(20.0), statistics.censored(np.arange(20.0), [False] * 15 + [True] * 5))
    assert failed["rho"] > 0.99  # failures rank above every run (tied among themselves)


def test_failure_rates_along_a_factor_find_where_it_fails():
    x = np.linspace(0.8, 1.2, 500)
    failed = x > 1.1
    bins = statistics.binned_rates(x, failed, 4)
    assert [b["rate"] for b in bins] == [0.0, 0.0, 0.0, 1.0] and sum(b["runs"] for b in bins) == 500
    assert bins[0]["ci"][1] < 0.04 and bins[3]["ci"][0] > 0.96


def test_sobol_indices_of_the_ishigami_function():
    """Ishigami (a = 7, b = 0.1) on [-pi, pi]^3: S1 = 0.3139, 0.4424, 0; ST = 0.5576, 0.4424, 0.2437."""
    names = ["x1", "x2", "x3"]
    u = statistics.sobol_design(names, 2048, seed=1)
    assert u.shape == (statistics.design_size(names, 2048), 3) == (2048 * 5, 3)
    x = -math.pi + 2 * math.pi * u
    y = np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])
    s = statistics.sobol_indices(names, y)
    for name, s1, st in zip(names, (0.3139, 0.4424, 0.0), (0.5576, 0.4424, 0.2437)):
        assert abs(s[name]["S1"] - s1) < 0.04 and abs(s[name]["ST"] - st) < 0.04, (name, s[name])
        assert s[name]["S1_conf"] < 0.06
    with pytest.raises(ValueError, match="power of 2"):
        statistics.sobol_design(names, 100, seed=1)
