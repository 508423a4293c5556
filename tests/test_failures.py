"""Failures as a control engineer means them, a loss of control: each kind triggered by a constructed plant, the
oscillation detector on a battery of signals of known content, and the limits' table."""
import math

import numpy as np
import pytest

from fmus.controller import CONTROLLERS
from hydrostudies import failures
from hydrostudies.robustness import Spec, Study, draw, run_one
from hydrostudies.scenarios import Scenario


def _run(controller, reference, t_end, plant=None, reference_parameters=None):
    study = Study(Spec.read(None), 1, 0, t_end=t_end)
    task = study.tasks(draw(study.spec, 1, 0))[0]
    return run_one(task, 0, {"Plant": plant or {}, "Reference": reference_parameters or {}},
                   {"name": controller, "fmu": CONTROLLERS[controller].fmu}, reference)


@pytest.mark.parametrize("controller, reference, t_end, plant, reference_parameters, status", [
    # a quarter of the supply: BS2's estimate theta_hat1 runs off past 1e30 within 0.4 s
    ("bs2", "sine", 1.0, {"p_s": 2.5e6}, {}, "diverged"),
    # a cylinder of 10 cm3: the first stroke empties a chamber
    ("bs1", "sine", 1.0, {"V_t": 1e-5}, {}, "end_of_stroke"),
    # a sine of 10 m amplitude: the Reference refuses it
    ("pi", "sine", 1.0, {}, {"amplitude": 10.0}, "fmu_error"),
    # a valve of a tenth of the gain: PI cannot follow the first 50 mm move, 30 mm behind
    ("pi", "step", 3.0, {"K_v": 0.1}, {}, "runaway"),
    # the nominal plant: BS2 hunts at 11 Hz, 0.33 mm peak to peak, in the holds
    ("bs2", "step", 20.0, {}, {}, "limit_cycle"),
    # a spool limit of 0.38 mm: BS2OF still tracks within 4.1 mm with the spool at its limit 20 % of the time
    ("bs2of", "sine", 3.0, {"x_v_max": 3.8e-4}, {}, "saturated"),
])
def test_every_failure_kind_is_triggered_by_a_constructed_plant(controller, reference, t_end, plant,
                                                                reference_parameters, status):
    row = _run(controller, reference, t_end, plant, reference_parameters)
    assert row["status"] == status, row
    kind = failures.KINDS[status]
    if kind.crash:
        assert row["message"] and math.isnan(row["figure"]) and "entire_APA" not in row
    else:
        criteria = failures.Criteria()
        threshold = {"runaway": criteria.divergence, "limit_cycle": criteria.oscillation,
                     "saturated": criteria.saturation}[status]
        figure = {"APA": row["entire_APA"], "oscillation": row["oscillation"], "SAT": row["entire_SAT"]}[kind.figure]
        assert row["figure"] == figure > threshold
    if status == "limit_cycle":
        assert 9.0 < row["oscillation_frequency"] < 12.0 and 0.25e-3 < row["oscillation"] < 0.45e-3
        assert row["message"].startswith("limit cycle: ") and "Hz" in row["message"]


def test_accuracy_is_no_failure():
    """PI lags the point-to-point transitions by 7.8 mm on the nominal plant: a spec may ask for less, but it
    has not lost control."""
    row = _run("pi", "step", 3.0)
    assert row["status"] == "ok" and row["entire_APA"] > 5e-3 and math.isnan(row["figure"])
    row = _run("bs2of", "step", 3.0)
    assert row["status"] == "ok" and row["oscillation"] == 0.0  # still in its holds


# -- the detector's battery -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def nominal():
    """(time, position error, reference velocity) of the nominal loops, controller -> reference -> tuple."""
    out = {}
    for c in ("pi", "bs1", "bs2", "bs2of"):
        for ref in ("sine", "step"):
            rec = Scenario(c, ref, engine="core").run(record=("y_r", "y_r_d1", "y"))
            out.setdefault(c, {})[ref] = (rec.time, rec["y_r"] - rec["y"], rec["y_r_d1"])
    return out


def _detect(loop, extra=None):
    t, e, v_r = loop
    return failures.oscillation(t, e + (extra(t) if extra else 0.0), v_r, failures.Criteria(),
                                2.0 if np.any(v_r < 0) and not np.any(v_r == 0.0) else None)


def _glitches(t):
    """A ringing burst at each reversal of the 0.5 Hz sine (t = 0.5 + k s): 0.3 mm at 25 Hz, decaying in 20 ms."""
    out = np.zeros_like(t)
    for r in np.arange(0.5, t[-1], 1.0):
        m = (t >= r) & (t < r + 0.1)
        out[m] = 0.3e-3 * np.exp(-(t[m] - r) / 0.02) * np.sin(2 * np.pi * 25 * (t[m] - r))
    return out


@pytest.mark.parametrize("case, reference, extra, amplitude, frequency", [
    # found: 9 Hz, 0.2 mm peak to peak, the 18th harmonic of the 0.5 Hz sine
    ("locked to a harmonic", "sine", lambda t: 0.1e-3 * np.sin(2 * np.pi * 9.0 * t), 0.2e-3, 9.0),
    # found: hunting of 0.5 mm peak to peak in the holds, at 1 and 2 Hz, whatever its phase
    ("1 Hz hunting", "step", lambda t: 0.25e-3 * np.sin(2 * np.pi * 1.0 * t), 0.5e-3, 1.0),
    ("1 Hz hunting, another phase", "step", lambda t: 0.25e-3 * np.sin(2 * np.pi * 1.0 * t + 1.3), 0.5e-3, 1.0),
    ("2 Hz hunting", "step", lambda t: 0.25e-3 * np.sin(2 * np.pi * 2.0 * t), 0.5e-3, 2.0),
    # not a failure: 30 Hz of 4 um, below the 10 um floor
    ("4 um at 30 Hz in the holds", "step", lambda t: 2e-6 * np.sin(2 * np.pi * 30.0 * t), 0.0, None),
    ("4 um at 30 Hz on the sine", "sine", lambda t: 2e-6 * np.sin(2 * np.pi * 30.0 * t), 0.0, None),
    # not sustained: a 6 mm burst in the first hold only, then still
    ("a burst in the first hold", "step", lambda t: np.where((t > 1.6) & (t < 3.0),
                                                             3e-3 * np.sin(2 * np.pi * 5.0 * t), 0.0), 0.0, None),
    # not an oscillation: the friction's glitch at each reversal of the sine
    ("a glitch at each reversal", "sine", _glitches, 0.0, None),
])
def test_the_detector_passes_its_battery_of_known_signals(nominal, case, reference, extra, amplitude, frequency):
    found = _detect(nominal["bs2of"][reference], extra)
    if frequency is None:
        assert found.amplitude == 0.0 and math.isnan(found.frequency), found
    else:
        assert found.amplitude == pytest.approx(amplitude, rel=0.1) and found.frequency == pytest.approx(
            frequency, rel=0.05), found


def test_the_detector_finds_bs2s_hunting_and_nothing_in_bs1_and_bs2of(nominal):
    found = _detect(nominal["bs2"]["step"])
    assert 9.0 <= found.frequency <= 11.5 and 0.25e-3 < found.amplitude < 0.45e-3 and found.where == "holds"
    assert "Hz" in found.describe() and "mm peak to peak" in found.describe()
    for c in ("bs1", "bs2of"):
        for ref in ("sine", "step"):
            assert _detect(nominal[c][ref]).amplitude == 0.0, (c, ref)


def test_the_detector_needs_a_window():
    t = np.arange(0.0, 5.0, 1e-3)
    sine = 0.05 * np.pi * np.cos(np.pi * t)
    assert math.isnan(failures.oscillation(t, 0 * t, sine, failures.Criteria(), 2.0).amplitude)  # no steady state
    x = np.sin(2 * np.pi * np.arange(400) / 200)  # peaks at 50 and 250, troughs at 150 and 350
    assert failures.turning_points(x, 0.5).tolist() == [0, 50, 150, 250, 350]


def test_the_first_kind_tripped_is_the_status():
    criteria = failures.Criteria()
    assert failures.judge({"APA": 0.03, "SAT": 0.5, "oscillation": 1e-3}, criteria) == ("runaway", 0.03)
    assert failures.judge({"APA": 6e-3, "SAT": 0.5, "oscillation": 1e-3}, criteria) == ("limit_cycle", 1e-3)
    assert failures.judge({"APA": 1e-3, "SAT": 0.5, "oscillation": math.nan}, criteria) == ("saturated", 0.5)
    status, figure = failures.judge({"APA": 8e-3, "SAT": 0.0, "oscillation": 5e-6}, criteria)
    assert status == "ok" and math.isnan(figure)
    assert failures.crash_kind("BS1 at t = 2 s: output u = 1e40 A left its physical range", "BS1") == "diverged"
    assert failures.crash_kind("Plant at t = 2 s: output y = 1 m left its physical range", "BS1") == "fmu_error"


@pytest.mark.parametrize("table, culprit", [
    ({"divergence": True}, "divergence = True must be a positive number"),
    ({"divergence": "5 mm"}, "divergence = '5 mm'"),
    ({"oscillation": -1.0}, "oscillation = -1.0"),
    ({"sustained": 2.0}, "sustained = 2.0 is a share"),
    ({"apa": 5e-3}, "unknown key 'apa'"),  # accuracy is a spec, not a failure
    ([1, 2], "give a table"),
])
def test_a_bad_failure_table_is_refused_naming_the_key(table, culprit):
    with pytest.raises(failures.CriteriaError, match=culprit):
        failures.Criteria.from_dict(table)
    assert failures.Criteria.from_dict({"divergence": 1e-2}).divergence == 1e-2
