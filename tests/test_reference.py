"""The Reference model: each output is the exact derivative of the one before."""
import math

import numpy as np
import pytest

from hydroservo.core import CoreError, Instance

SINE = {"shape": 0}
P2P = {"shape": 1}
GENERATORS = {
    "sine": SINE,
    "sine_offset_phase": {"shape": 0, "amplitude": 0.03, "frequency": 2.0, "offset": 0.01, "phase": 0.7},
    "point_to_point": P2P,
    "point_to_point_short": {"shape": 1, "levels": "0 0.01 -0.02", "times": "0.2 0.5", "transition": 0.1},
}


def at(parameters, t):
    """y_r ... y_r_d5 at time t (the outputs of an instance started at t)."""
    r = Instance("Reference", parameters=parameters)
    r.start(t)
    out = r.output_values()
    r.free_instance()
    return out


@pytest.mark.parametrize("name", GENERATORS)
def test_each_derivative_matches_finite_differences_of_the_one_below(name):
    parameters = GENERATORS[name]
    h = 2e-6
    end = 0.8 if "short" in name else 4.0
    # the grid keeps t +- h off the joints of the transitions, where y^(6) jumps
    times = np.arange(3e-4, end, 1e-3)
    values = np.array([at(parameters, t) for t in times])
    scale = np.abs(values).max(axis=0)
    assert np.all(scale[1:] > 0)
    for t, here in zip(times, values):
        ahead, behind = at(parameters, t + h), at(parameters, t - h)
        for k in range(1, 6):
            numeric = (ahead[k - 1] - behind[k - 1]) / (2 * h)
            assert abs(numeric - here[k]) <= 1e-6 * scale[k], (name, t, k)


def test_stepping_gives_the_signal_at_the_end_of_each_step():
    r = Instance("Reference", parameters=P2P)
    r.start(0.0)
    for k in range(3000):
        r.do_step(k * 1e-3, 1e-3)
    assert np.array_equal(r.output_values(), at(P2P, 3.0))


def test_point_to_point_reaches_each_level_smoothly():
    ref = {"shape": 1, "levels": "0 0.05 -0.02", "times": "1 3", "transition": 0.5}
    assert at(ref, 0.99)[0] == 0.0 and at(ref, 2.9)[0] == pytest.approx(0.05)
    assert at(ref, 10.0)[0] == pytest.approx(-0.02)
    for t in (1.0, 1.5, 3.0, 3.5):  # transition ends: every derivative vanishes
        assert all(abs(d) < 1e-9 for d in at(ref, t)[1:])
    assert at(ref, 1.25)[0] == pytest.approx(0.025)


def test_sine_values():
    y = at(SINE, 0.5)
    assert y[0] == pytest.approx(0.05) and y[1] == pytest.approx(0.0, abs=1e-15)
    assert y[2] == pytest.approx(-0.05 * math.pi ** 2)


@pytest.mark.parametrize("parameters, culprit", [
    ({"frequency": 0.0}, "frequency"),
    ({"frequency": 1e100}, "frequency"),
    ({"amplitude": math.nan}, "amplitude"),
    ({"amplitude": 1e300}, "amplitude"),
    ({"shape": 1, "levels": "0 1", "times": "1 2"}, "times"),
    ({"shape": 1, "levels": "0 0.1 0.2", "times": "1 1.2"}, "times"),
    ({"shape": 1, "transition": 0.0}, "transition"),
    ({"shape": 1, "transition": 1e-200}, "transition"),
    ({"shape": 1, "levels": "0 a 0.1", "times": "1 2"}, "levels"),
    ({"shape": 1, "levels": "1e308 -1e308 1e308", "times": "1 2"}, "levels"),
    # a malformed list is refused even while the sine is chosen
    ({"shape": 0, "levels": "0 0.05 x"}, "levels"),
    ({"shape": 0, "times": "1 nan"}, "times"),
])
def test_bad_reference_parameters_are_named(parameters, culprit):
    with pytest.raises(CoreError) as err:
        at(parameters, 0.0)
    assert f"parameter {culprit}" in str(err.value)
