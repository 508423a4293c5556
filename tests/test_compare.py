"""cosim compare: the table and the verdicts on the paper's claims (the files of a whole comparison: test_registry)."""
import math

import pytest

from hydrostudies import compare
from hydrostudies.scenarios import REFERENCES


def synthetic_results(scale):
    """Results of the twelve runs with criteria scale[controller] (reduced supply: twice the error)."""
    out = []
    for c in ("pi", "bs1", "bs2"):
        for ref in REFERENCES:
            for reduced in (False, True):
                k = scale[c] * (2.0 if reduced else 1.0)
                windows = {w: {"APA": 3 * k, "MPA": k, "WPA": k, "SAT": 0.1 if c == "bs1" else 0.0}
                           for w in compare.WINDOWS}
                out.append({"job": f"{c}_{ref}_{reduced}", "controller": c, "reference": ref, "reduced": reduced,
                            "error": None, "windows": windows})
    return out


def test_table_computes_ri_and_ci_relative_to_the_pi():
    t = compare.table(synthetic_results({"pi": 2e-3, "bs1": 2e-3, "bs2": 5e-4}))
    assert t["bs2"]["sine"]["entire"]["RI"] == pytest.approx(1.0)
    assert t["pi"]["step"]["steady"]["CI"] == pytest.approx(1.0)
    assert t["bs2"]["step"]["steady"]["CI"] == pytest.approx((0.25 * 3 + 1.0) / 4)


def test_the_paper_s_claims_hold_on_results_shaped_like_the_paper_s():
    verdicts = compare.claims(compare.table(synthetic_results({"pi": 2.1e-3, "bs1": 2e-3, "bs2": 5e-4})))
    assert all(v["reproduced"] for v in verdicts), verdicts


def test_the_claims_fail_where_the_numbers_say_otherwise():
    verdicts = compare.claims(compare.table(synthetic_results({"pi": 1e-3, "bs1": 2e-3, "bs2": 5e-4})))
    by_claim = {v["claim"]: v["reproduced"] for v in verdicts}
    assert by_claim["BS2 is better than BS1 and PI on APA"]
    assert not by_claim["BS1 is better than PI on APA"]
    assert not by_claim["BS1 and PI are alike on MPA (ratio within 1/1.5 and 1.5)"]


def test_a_failed_run_leaves_nan_not_a_crash():
    results = synthetic_results({"pi": 2e-3, "bs1": 2e-3, "bs2": 5e-4})
    results[0] = dict(results[0], error="Plant at t = 1 s: boom")
    t = compare.table(results)
    assert math.isnan(t["pi"]["sine"]["entire"]["MPA"]) and math.isnan(t["bs1"]["sine"]["entire"]["CI"])


def test_a_small_paired_study_runs_in_process_and_the_default_one_on_a_cluster():
    """The comparison's paired study starts a local cluster only where its parallel runs save more than the
    cluster's start: the default 64 plants of 4 controllers on 2 cores do, 2 plants do not, one worker never."""
    from hydrostudies.compare import PLANTS, in_process
    assert not in_process(PLANTS * 4 * 2, 2)
    assert in_process(2 * 4 * 2, 2) and in_process(PLANTS * 4 * 2, 1)
    assert not in_process(16 * 4 * 2, 8)  # more workers: a smaller study pays
