"""The sampled PI law and its anti-windup, in the core."""
import pytest

from hydroservo.core import CoreError, Instance


def pi(**parameters):
    c = Instance("PI", parameters=parameters)
    c.start()
    return c


def sample(c, y_r, y, k):
    c.set("y_r", y_r)
    c.set("y_m", y)
    c.do_step(k * c.get("T_s"), c.get("T_s"))
    return c.get("i_v"), c.get("e_int")


def test_pi_law_and_integration():
    c = pi(K_p=2.0, K_i=10.0, T_s=1e-3, i_max=1.0)
    u, integral = sample(c, 0.1, 0.0, 0)
    assert u == pytest.approx(0.2)  # integral starts at zero
    assert integral == pytest.approx(1e-4)
    assert sample(c, 0.1, 0.0, 1)[0] == pytest.approx(0.2 + 10.0 * 1e-4)


def test_anti_windup_freezes_the_integral_while_saturated():
    c = pi(K_p=1.0, K_i=100.0, T_s=1e-3, i_max=0.01)
    for k in range(100):
        assert sample(c, 1.0, 0.0, k) == (0.01, 0.0)  # saturated from the first sample on: nothing wound up
    u, integral = sample(c, 0.0, 0.001, 100)  # an error back out of saturation is integrated at once
    assert u == pytest.approx(-0.001)
    assert integral == pytest.approx(-1e-6)


@pytest.mark.parametrize("parameters, culprit", [({"K_p": -1.0}, "K_p"), ({"K_i": float("nan")}, "K_i"),
                                                  ({"T_s": 0.0}, "T_s"), ({"i_max": -1.0}, "i_max")])
def test_bad_gains_are_named(parameters, culprit):
    with pytest.raises(CoreError, match=f"parameter {culprit} ="):
        pi(**parameters)
