"""Reference generators: each output is the exact derivative of the one before."""
import math

import numpy as np
import pytest

from hydroservo.parameters import ParameterError
from hydroservo.reference import DEFAULT_POINT_TO_POINT, DEFAULT_SINE, PointToPoint, Sine, parse_list

GENERATORS = {
    "sine": Sine(**DEFAULT_SINE),
    "sine_offset_phase": Sine(0.03, 2.0, 0.01, 0.7),
    "point_to_point": PointToPoint(**DEFAULT_POINT_TO_POINT),
    "point_to_point_short": PointToPoint([0.0, 0.01, -0.02], [0.2, 0.5], 0.1),
}


@pytest.mark.parametrize("name", GENERATORS)
def test_each_derivative_matches_finite_differences_of_the_one_below(name):
    ref = GENERATORS[name]
    h = 2e-6
    end = 0.8 if "short" in name else 4.0
    # the grid keeps t +- h off the joints of the transitions, where y^(6) jumps
    times = np.arange(3e-4, end, 1e-3)
    values = np.array([ref(t) for t in times])
    scale = np.abs(values).max(axis=0)
    assert np.all(scale[1:] > 0)
    for t, here in zip(times, values):
        ahead, behind = ref(t + h), ref(t - h)
        for k in range(1, 6):
            numeric = (ahead[k - 1] - behind[k - 1]) / (2 * h)
            assert abs(numeric - here[k]) <= 1e-6 * scale[k], (name, t, k)


def test_point_to_point_reaches_each_level_smoothly():
    ref = PointToPoint([0.0, 0.05, -0.02], [1.0, 3.0], 0.5)
    assert ref(0.99)[0] == 0.0 and ref(2.9)[0] == pytest.approx(0.05) and ref(10.0)[0] == pytest.approx(-0.02)
    for t in (1.0, 1.5, 3.0, 3.5):  # transition ends: every derivative vanishes
        assert all(abs(d) < 1e-9 for d in ref(t)[1:])
    assert ref(1.25)[0] == pytest.approx(0.025)


def test_sine_values():
    y = Sine(0.05, 0.5)(0.5)
    assert y[0] == pytest.approx(0.05) and y[1] == pytest.approx(0.0, abs=1e-15)
    assert y[2] == pytest.approx(-0.05 * math.pi ** 2)


@pytest.mark.parametrize("make, culprit", [
    (lambda: Sine(0.01, 0.0), "frequency"),
    (lambda: Sine(math.nan, 1.0), "amplitude"),
    (lambda: PointToPoint([0, 1], [1, 2], 0.5), "times"),
    (lambda: PointToPoint([0, 1, 2], [1, 1.2], 0.5), "times"),
    (lambda: PointToPoint([0, 1], [1], 0.0), "transition"),
    (lambda: parse_list("levels", "0 a 1"), "levels"),
])
def test_bad_reference_parameters_are_named(make, culprit):
    with pytest.raises(ParameterError) as err:
        make()
    assert err.value.name == culprit
