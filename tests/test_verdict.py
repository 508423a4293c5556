"""The verdict: paired comparisons plant by plant, who is best and how sure, spec curves at every level, and
cosim compare's first screen."""
import json
import math

import pytest

from hydrostudies import cli, verdict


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


def test_compare_opens_its_report_with_the_paired_verdict(capsys, tmp_path):
    status = cli.main(["compare", "--controller", "pi", "--controller", "bs2of", "--engine", "core", "--jobs", "1",
                       "--plants", "3", "--out", str(tmp_path)])
    assert status == 0, capsys.readouterr().err
    report = (tmp_path / "report.md").read_text()
    first_screen = report[:report.index("## On the nominal plant")]
    assert "## The verdict" in first_screen and "Every controller on the same 3 plants" in first_screen
    assert "**sinusoidal, MPA: BS2OF is best**" in first_screen and "### Spec curves" in first_screen
    assert "Failures (losses of control) by kind" in first_screen
    assert "the paper’s criterion" in report and "The verdict above does not use CI." in report
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["plants"] == 3 and summary["verdict"]["best"]["sine/entire_MPA"]["best"] == "bs2of"
    assert (tmp_path / "study" / "samples.csv").is_file() and (tmp_path / "study" / "figures" / "spec_curves.png").is_file()
    assert not math.isnan(summary["verdict"]["pairs"]["step/settled_APA/bs2of/pi"]["ratio"])
