"""The verdict: paired comparisons plant by plant, who is best and how sure, spec curves at every level (cosim
compare's first screen: tests/test_contenders.py, beside a foreign controller)."""
import pytest

from hydrostudies import verdict


def _rows(values: dict, status=None):
    """Rows of samples.csv: controller -> reference -> list of MPA (the same for APA), one per plant."""
    out = []
    for c, refs in values.items():
        for ref, xs in refs.items():
            for k, x in enumerate(xs):
                failed = status and status.get((c, ref, k))
                out.append({"sample": str(k), "controller": c, "reference": ref, "status": failed or "ok",
                            "entire_MPA": "" if failed else repr(x), "settled_APA": "" if failed else repr(10 * x),
                            "entire_APA": "" if failed else repr(12 * x)})
    return out


def test_pairs_count_plant_by_plant_and_a_failure_loses_to_any_run_that_kept_control():
    a = [1.0, 2.0, 3.0, 4.0]
    b = [2.0, 1.0, 6.0, 8.0]
    rows = _rows({"a": {"sine": a}, "b": {"sine": b}}, {("b", "sine", 1): "limit_cycle"})
    table = verdict.by_plant(rows)
    p = verdict.paired(table, "a", "b", "sine", "entire_MPA")
    assert p["plants"] == 4 and p["wins"] == 4.0 and p["share"] == 1.0  # b's failure on plant 1 loses
    assert p["ratio"] == pytest.approx(0.5) and p["ratio_plants"] == 3
    assert 0.4 < p["ci"][0] < 1.0 == p["ci"][1]
    q = verdict.paired(table, "b", "a", "sine", "entire_MPA")
    assert q["wins"] == 0.0 and q["share"] == 0.0
    rows = _rows({"a": {"sine": a}, "b": {"sine": b}}, {("a", "sine", 0): "diverged", ("b", "sine", 0): "runaway"})
    # plant 0 a tie (both failed: half), plant 1 lost (2 > 1), plants 2 and 3 won
    assert verdict.paired(verdict.by_plant(rows), "a", "b", "sine", "entire_MPA")["wins"] == 2.5
    assert verdict.paired(verdict.by_plant(rows), "a", "b", "sine", "entire_MPA")["both_failed"] == 1


def test_best_needs_every_pair_and_says_how_sure():
    plants = 40
    rows = _rows({"x": {"sine": [1.0] * plants}, "y": {"sine": [2.0] * plants},
                  "z": {"sine": [0.5 if k < 22 else 1.5 for k in range(plants)]}})
    v = verdict.verdict(rows, ["x", "y", "z"], ["sine"])
    b = v["best"][("sine", "entire_MPA")]
    # z beats x on 22 of 40 plants: best, but not sure (its interval reaches one half)
    assert b["best"] == "z" and b["against"] == "x" and b["worst_share"] == pytest.approx(22 / 40) and not b["sure"]
    rows = _rows({"x": {"sine": [1.0] * plants}, "z": {"sine": [0.5] * plants}})
    b = verdict.verdict(rows, ["x", "z"], ["sine"])["best"][("sine", "entire_MPA")]
    assert b["best"] == "z" and b["sure"]
    rows = _rows({"x": {"sine": [1.0, 3.0] * 20}, "z": {"sine": [2.0, 2.0] * 20}})
    assert verdict.verdict(rows, ["x", "z"], ["sine"])["best"][("sine", "entire_MPA")]["best"] is None


def test_spec_curves_count_the_plants_that_meet_each_level_and_the_rankings_change_where_the_curves_cross():
    rows = _rows({"fast": {"step": [0.3e-3, 0.3e-3, 0.3e-3, 4e-3]}, "steady": {"step": [0.8e-3] * 4}},
                 {("fast", "step", 3): "limit_cycle"})
    v = verdict.verdict(rows, ["fast", "steady"], ["step"], spec_levels={"entire_MPA": 0.6e-3})
    assert v["levels"]["entire_MPA"] == [0.1e-3, 0.5e-3, 0.6e-3, 1e-3]  # the study's own level added
    shares = {c: [p["share"] for p in v["spec"][("step", "entire_MPA")][c]] for c in ("fast", "steady")}
    assert shares == {"fast": [0.0, 0.75, 0.75, 0.75], "steady": [0.0, 0.0, 0.0, 1.0]}  # the failure meets none
    assert v["rankings"][("step", "entire_MPA")][0] == (("fast", "steady"),)  # a tie
    assert v["rankings"][("step", "entire_MPA")][3] == (("steady",), ("fast",))
    changes = v["changes"][("step", "entire_MPA")]
    assert [round(1e3 * x, 1) for x in changes] == [0.3, 0.8]  # fast ahead from 0.3 mm, steady from 0.8 mm
    assert v["failures"][("fast", "step")] == {"limit_cycle": 1}


def test_the_report_says_why_the_papers_composite_index_ranks_bs1_first():
    from hydrostudies.compare import ci_sentence

    def cell(apa, mpa, wpa, ri, ci):
        return {"entire": {"APA": apa, "MPA": mpa, "WPA": wpa, "RI": ri, "CI": ci}}
    t = {"pi": {r: cell(5e-3, 2.6e-3, 2.5e-3, 0.5, 1.0) for r in ("sine", "step")},
         "bs1": {r: cell(2e-3, 0.24e-3, 0.2e-3, 1.9, 0.64) for r in ("sine", "step")},
         "bs2of": {r: cell(1.4e-3, 0.015e-3, 0.01e-3, 8.1, 1.42) for r in ("sine", "step")}}
    text = ci_sentence(t, {"pi": "PI", "bs1": "BS1", "bs2of": "BS2OF"})
    assert "ranks BS1 first (0.64 on the sine against BS2OF's 1.42)" in text
    assert "BS2OF's MPA of 0.015 mm grows by a factor 9.1 at half supply (RI 8.1" in text
    assert text.endswith("The verdict above does not use CI.")
