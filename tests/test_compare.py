"""cosim compare: the table, the verdicts on the paper's claims, and the files of a whole comparison."""
import json
import math
import subprocess
import sys

import pytest

from hydroservo.controllers import CONTROLLERS
from hydrostudies import compare
from hydrostudies.criteria import CRITERIA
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


def test_cosim_compare_writes_the_report_and_its_parts(fmu_dir, tmp_path):
    out = tmp_path / "compare"
    result = subprocess.run([sys.executable, "-m", "hydrostudies", "compare", "--out", str(out), "--jobs", "2",
                             "--fmu-dir", str(fmu_dir)], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "report" in result.stdout and str(out / "report.md") in result.stdout
    values = json.loads((out / "metrics.json").read_text())["values"]
    assert set(values) == set(CONTROLLERS)
    for c in values:
        for ref in ("sine", "step"):
            for w in ("entire", "steady"):
                assert set(values[c][ref][w]) == set(CRITERIA)
                assert all(math.isfinite(x) for x in values[c][ref][w].values())
    csv_rows = (out / "metrics.csv").read_text().splitlines()
    runs = [c for c in CRITERIA.values() if c.kind == "run"]
    # every criterion per controller, reference and window; the run criteria again with the sensor models
    assert len(csv_rows) == 1 + len(CONTROLLERS) * 2 * 2 * (len(CRITERIA) + len(runs))
    assert any(",entire_sensors,MPA," in row for row in csv_rows)
    for name in ("apa.png", "mpa.png", "wpa.png", "metrics.md", "report.md"):
        assert (out / name).stat().st_size > 0
    for c in CONTROLLERS:
        for ref in ("sine", "step"):
            for kind in ("tracking", "error", "input"):
                assert (out / "figures" / f"{c}_{ref}_{kind}.png").exists()
            assert (out / "runs" / f"{c}_{ref}_reduced_supply.csv").exists()
    report = (out / "report.md").read_text()
    assert "reproduced" in report and "![APA](apa.png)" in report
    # the report's numbers are those of the recordings
    assert values["bs2"]["sine"]["entire"]["MPA"] < values["pi"]["sine"]["entire"]["MPA"]
