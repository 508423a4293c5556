"""Failures as a control engineer means them: each kind triggered by a constructed plant, the detector of
limit cycles on signals of known content, and the thresholds' table."""
import math

import numpy as np
import pytest

from fmus.controller import CONTROLLERS
from hydrostudies import failures
from hydrostudies.robustness import Spec, Study, draw, run_one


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
    # the nominal plant: PI lags the point-to-point transitions by 7.6 mm
    ("pi", "step", 3.0, {}, {}, "tracking_lost"),
    # the nominal plant: BS2 hunts at 9 Hz, 0.3 mm peak to peak, in the holds
    ("bs2", "step", 3.0, {}, {}, "limit_cycle"),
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
        threshold = {"tracking_lost": criteria.apa, "limit_cycle": criteria.oscillation,
                     "saturated": criteria.saturation}[status]
        figure = {"APA": row["entire_APA"], "oscillation": row["oscillation"], "SAT": row["entire_SAT"]}[kind.figure]
        assert row["figure"] == figure > threshold


def test_a_plant_that_tracks_well_is_ok():
    row = _run("bs2of", "step", 3.0)
    assert row["status"] == "ok" and math.isnan(row["figure"]) and row["entire_APA"] < 5e-3
    assert row["oscillation"] < 1e-5  # still in its holds


T = np.arange(0.0, 20.0, 1e-3)


def _holds():
    """A point-to-point velocity reference: moves for 0.2 s every 2 s, holds in between."""
    v_r = np.where((T % 2.0) < 0.2, 0.25 * np.sin(np.pi * (T % 2.0) / 0.2), 0.0)
    v_r[T < 1.0] = 0.0
    return v_r


def test_the_detector_finds_a_limit_cycle_in_the_holds_and_nothing_in_a_quiet_servo():
    v_r, criteria = _holds(), failures.Criteria()
    mask = failures.holds(T, v_r, criteria)
    assert mask.any() and np.all(v_r[mask] == 0.0)
    assert failures.oscillation(T, v_r, v_r, criteria) == 0.0
    hunting = v_r + 1e-3 * np.sin(2 * np.pi * 9.0 * T)  # 1 mm/s at 9 Hz everywhere
    gain = 1.0 / (1.0 + (criteria.highpass / 9.0) ** 4)  # the high-pass, forwards and backwards, at 9 Hz
    assert failures.oscillation(T, hunting, v_r, criteria) == pytest.approx(gain * 1e-3 / math.sqrt(2), rel=0.02)
    creep = v_r + 1e-4 * T / 20.0  # a slow drift is not an oscillation
    assert failures.oscillation(T, creep, v_r, criteria) < 1e-6
    overshoot = v_r + np.where((T % 2.0) < 0.6, 2e-3 * np.exp(-20 * (T % 2.0)) * np.sin(60 * T), 0.0)
    assert failures.oscillation(T, overshoot, v_r, criteria) < 1e-5  # the transient decays before the window


def test_the_detector_of_a_sine_counts_what_does_not_repeat_with_the_reference():
    criteria, period = failures.Criteria(), 2.0
    v_r = 0.05 * np.pi * np.cos(np.pi * T)
    glitch = np.where(np.arange(len(T)) % 1000 < 20, 5e-3, 0.0)  # at each reversal: it repeats every period
    assert failures.oscillation(T, v_r + glitch, v_r, criteria, period) < 1e-9
    chatter = 1e-3 * np.sin(2 * np.pi * 13.3 * T)  # a limit cycle of its own frequency
    gain = 1.0 / (1.0 + (criteria.highpass / 13.3) ** 4)
    # within 15 %: over 4 periods a sine's average at each phase does not vanish exactly
    assert failures.oscillation(T, v_r + glitch + chatter, v_r, criteria, period) == pytest.approx(
        gain * 1e-3 / math.sqrt(2), rel=0.15)
    assert math.isnan(failures.oscillation(T, v_r, v_r, criteria))  # no holds and no period: no window


def test_the_first_kind_tripped_is_the_status():
    criteria = failures.Criteria()
    assert failures.judge({"APA": 6e-3, "SAT": 0.5, "oscillation": 1e-3}, criteria) == ("tracking_lost", 6e-3)
    assert failures.judge({"APA": 1e-3, "SAT": 0.5, "oscillation": 1e-3}, criteria) == ("limit_cycle", 1e-3)
    assert failures.judge({"APA": 1e-3, "SAT": 0.5, "oscillation": math.nan}, criteria) == ("saturated", 0.5)
    status, figure = failures.judge({"APA": 1e-3, "SAT": 0.0, "oscillation": 1e-4}, criteria)
    assert status == "ok" and math.isnan(figure)
    assert failures.crash_kind("BS1 at t = 2 s: output u = 1e40 A left its physical range", "BS1") == "diverged"
    assert failures.crash_kind("Plant at t = 2 s: output y = 1 m left its physical range", "BS1") == "fmu_error"


@pytest.mark.parametrize("table, culprit", [
    ({"apa": True}, "apa = True must be a positive number"),
    ({"apa": "5 mm"}, "apa = '5 mm'"),
    ({"apa": -1.0}, "apa = -1.0"),
    ({"limit": 1.0}, "unknown key 'limit'"),
    ([1, 2], "give a table"),
])
def test_a_bad_failure_table_is_refused_naming_the_key(table, culprit):
    with pytest.raises(failures.CriteriaError, match=culprit):
        failures.Criteria.from_dict(table)
    assert failures.Criteria.from_dict({"apa": 1e-2}).apa == 1e-2
