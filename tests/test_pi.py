"""The sampled PI law and its anti-windup."""
import pytest

from hydroservo.parameters import ParameterError
from hydroservo.pi import PIController


def test_pi_law_and_integration():
    pi = PIController(2.0, 10.0, 1e-3, 1.0)
    assert pi.sample(0.1, 0.0) == pytest.approx(0.2)  # integral starts at zero
    assert pi.integral == pytest.approx(1e-4)
    assert pi.sample(0.1, 0.0) == pytest.approx(0.2 + 10.0 * 1e-4)


def test_anti_windup_freezes_the_integral_while_saturated():
    pi = PIController(1.0, 100.0, 1e-3, 0.01)
    for _ in range(100):
        assert pi.sample(1.0, 0.0) == 0.01
    assert pi.integral == 0.0  # saturated from the first sample on: nothing wound up
    u = pi.sample(0.0, 0.001)  # an error back out of saturation is integrated at once
    assert u == pytest.approx(-0.001)
    assert pi.integral == pytest.approx(-1e-6)


@pytest.mark.parametrize("args, culprit", [((-1, 0, 1e-3, 1), "K_p"), ((1, float("nan"), 1e-3, 1), "K_i"),
                                           ((1, 1, 0.0, 1), "T_s"), ((1, 1, 1e-3, -1), "i_max")])
def test_bad_gains_are_named(args, culprit):
    with pytest.raises(ParameterError) as err:
        PIController(*args)
    assert err.value.name == culprit
