"""Each criterion on signals whose answer is known in closed form."""
import math

import numpy as np
import pytest

from hydrostudies import criteria as metrics


def test_apa_is_the_largest_error_in_the_window():
    t = np.linspace(0.0, 20.0, 20001)
    e = np.where(t < 10.0, 0.5, 0.1) * np.sin(2 * np.pi * t)
    assert metrics.apa(t, e) == pytest.approx(0.5, rel=1e-6)
    assert metrics.apa(t, e, 10.0) == pytest.approx(0.1, rel=1e-6)


def test_mpa_of_a_sine_is_two_over_pi_times_its_amplitude():
    t = np.linspace(0.0, 20.0, 20001)
    assert metrics.mpa(t, 3.0 * np.sin(2 * np.pi * t)) == pytest.approx(6.0 / math.pi, rel=1e-5)


def test_mpa_is_time_averaged_whatever_the_sampling():
    dense = np.linspace(0.0, 20.0, 20001)
    rng = np.random.default_rng(1)
    sparse = np.sort(np.concatenate(([0.0, 20.0], rng.uniform(0.0, 20.0, 3000))))
    for t in (dense, sparse):
        assert metrics.mpa(t, t) == pytest.approx(10.0, rel=1e-9)  # mean of |t| over [0, 20]
        assert metrics.mpa(t, t, 10.0) == pytest.approx(15.0, rel=1e-9)


def test_wpa_weights_late_errors():
    t = np.linspace(0.0, 20.0, 200001)
    # |e| = 1 on the window's second half only: integral (t - ts) dt over it / over all = 3/4
    e = np.where(t >= 15.0, 1.0, 0.0)
    assert metrics.wpa(t, e, 10.0) == pytest.approx(0.75, rel=1e-3)
    # a constant error is its own weighted mean
    assert metrics.wpa(t, np.full_like(t, 2.5)) == pytest.approx(2.5, rel=1e-12)


def test_sat_is_the_fraction_of_time_at_the_limit():
    t = np.linspace(0.0, 20.0, 20001)
    x = np.clip(0.01 * np.sin(2 * np.pi * t / 20.0), -5e-3, 5e-3)  # at the limit where |sin| >= 1/2
    assert metrics.sat(t, x, 5e-3) == pytest.approx(2.0 / 3.0, rel=1e-3)
    assert metrics.sat(t, 0.5 * x, 5e-3) == 0.0


def test_ri_and_ci():
    assert metrics.ri(2.0, 3.0) == pytest.approx(0.5)
    pi = {"APA": 2.0, "MPA": 1.0, "WPA": 1.0, "RI": 0.5}
    assert metrics.ci(pi, pi) == pytest.approx(1.0)
    half = {"APA": 1.0, "MPA": 0.5, "WPA": 0.5, "RI": -0.25}
    assert metrics.ci(half, pi) == pytest.approx(0.5)


def test_bad_windows_are_refused():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="window"):
        metrics.mpa(t, t, 2.0)
    with pytest.raises(ValueError, match="increase"):
        metrics.mpa(t[::-1], t)
    with pytest.raises(ValueError, match="nominal MPA"):
        metrics.ri(0.0, 1.0)


def test_every_criterion_is_registered_once_with_its_unit_and_kind():
    assert list(metrics.CRITERIA) == ["APA", "MPA", "WPA", "SAT", "RI", "CI"]
    for c in metrics.CRITERIA.values():
        assert c.kind in ("run", "robustness", "composite") and c.unit and c.definition and c.title
    assert [c.name for c in metrics.CRITERIA.values() if c.figure] == ["APA", "MPA", "WPA"]


def test_run_and_derived_criteria_of_a_window():
    t = np.linspace(0.0, 20.0, 20001)
    run = metrics.Run(t, 0.002 * np.sin(2 * np.pi * t), np.clip(0.01 * np.sin(t), -5e-3, 5e-3), 5e-3)
    values = metrics.run_criteria(run, 0.0)
    assert set(values) == {"APA", "MPA", "WPA", "SAT"}
    assert values["MPA"] == pytest.approx(0.004 / math.pi, rel=1e-5)
    robust = metrics.with_robustness(values, dict(values, MPA=2 * values["MPA"]))
    assert robust["RI"] == pytest.approx(1.0)
    assert metrics.with_composite(robust, robust)["CI"] == pytest.approx(1.0)
    assert math.isnan(metrics.with_composite(metrics.with_robustness(values, None), robust)["CI"])
