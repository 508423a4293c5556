"""The Plant's measurement outputs: the physical values, or what modelled sensors report."""
import math

import numpy as np
import pytest

from fmus.plant import MEASURED_SIGNALS, PLANT, SENSORS
from fmus.plant.equations import Plant

MODELLED = SENSORS.value("modelled")


def _run(values, steps=2000, h=1e-3, current=lambda t: 2e-3 * math.sin(2 * math.pi * t)):
    p = Plant(values)
    rows = []
    for k in range(steps):
        p.step(h, current(k * h))
        rows.append(p.out)
    return {name: np.array([r[name] for r in rows]) for name in rows[0]}


def test_ideal_sensors_report_the_physical_values():
    out = _run({}, steps=300)
    for name in MEASURED_SIGNALS:
        assert np.array_equal(out[f"{name}_m"], out[name]), name


def test_the_position_is_quantised_and_the_pressures_are_noisy_with_the_declared_rms():
    out = _run({"sensors": MODELLED, "tau_sensor": 0.0, "y_resolution": 1e-6, "p_noise": 5e3})
    q = out["y_m"] / 1e-6
    assert np.allclose(q, np.round(q), rtol=0, atol=1e-6) and np.abs(out["y_m"] - out["y"]).max() <= 0.5e-6 * (1 + 1e-9)
    for chamber in ("p_A", "p_B"):
        noise = out[f"{chamber}_m"] - out[chamber]
        assert abs(noise.std() / 5e3 - 1) < 0.05 and abs(noise.mean()) < 5e3 * 4 / math.sqrt(len(noise))
    assert np.array_equal(out["p_L_m"], out["p_A_m"] - out["p_B_m"])
    a, b = (out[f"{c}_m"] - out[c] for c in ("p_A", "p_B"))
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.1 and abs(np.corrcoef(a[1:], a[:-1])[0, 1]) < 0.1  # white, independent


def test_the_same_seed_gives_the_same_noise_and_another_seed_other_noise():
    one, again = (_run({"sensors": MODELLED, "noise_seed": 7}, steps=200) for _ in range(2))
    other = _run({"sensors": MODELLED, "noise_seed": 8}, steps=200)
    assert np.array_equal(one["p_A_m"], again["p_A_m"])
    assert not np.array_equal(one["p_A_m"], other["p_A_m"])
    assert np.array_equal(one["y"], other["y"])  # the sensors do not touch the physics


@pytest.mark.parametrize("tau", [2e-3, 1e-2])
def test_the_lag_is_a_first_order_filter(tau):
    """A 5 Hz motion seen through the lag: its gain 1/sqrt(1 + (w tau)^2) and its phase -atan(w tau)."""
    f = 5.0
    out = _run({"sensors": MODELLED, "tau_sensor": tau, "y_resolution": 0.0, "p_noise": 0.0}, steps=4000,
               h=2.5e-4, current=lambda t: 2e-3 * math.sin(2 * math.pi * f * t))
    t = np.arange(1, 4001) * 2.5e-4
    keep = t > 0.4
    w = 2 * math.pi * f
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())])
    physical = np.linalg.lstsq(basis, out["v"][keep], rcond=None)[0]
    measured = np.linalg.lstsq(basis, out["v_m"][keep], rcond=None)[0]
    gain = math.hypot(*measured[:2]) / math.hypot(*physical[:2])
    phase = math.atan2(measured[1], measured[0]) - math.atan2(physical[1], physical[0])
    assert gain == pytest.approx(1 / math.sqrt(1 + (w * tau) ** 2), rel=2e-3)
    assert phase == pytest.approx(-math.atan(w * tau), abs=2e-3)


def test_every_measured_signal_has_its_output():
    names = {v.name for v in PLANT.of("output")}
    assert {f"{n}_m" for n in MEASURED_SIGNALS} <= names
