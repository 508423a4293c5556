"""The recipe for a new controller, end to end: a registry entry and a C file, and nothing else touched.

A P controller defined here (its folder outside the tree) builds its own FMUs and only those, runs on all
three engines to the same bit, and takes its place in ``cosim compare``.  The comparison it runs is the
suite's one comparison: it also checks the report's parts, and that the built-in controllers' tables and
trajectories are those shipped in tests/reference/compare (python tests/reference/update.py rewrites them,
when a change of behaviour is meant).
"""
import hashlib
import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest

from fmus import build as fmu_build
from fmus.controller import CONTROLLERS, Controller, register, unregister
from fmus.controller.blocks import command_output, current_limit, measurement_inputs, reference_inputs, \
    sample_period
from hydroservo.spec import ModelSpec, real
from hydrostudies import cli
from hydrostudies.criteria import CRITERIA

# one worker takes the module, so that the recipe (a module fixture: a build, runs and a comparison) runs once
pytestmark = pytest.mark.xdist_group("registry")

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "reference" / "compare"

P_LAW = r'''/* A proportional position controller: i_v = sat(K_p (y_r - y)). */
#include "hs_component.h"
#include "p_vars.h"

static int initialize(hs_instance *c)
{
    hs_real(c)[HS_P_i_v] = 0.0;
    return HS_OK;
}

static int sample(hs_instance *c)
{
    double *r = hs_real(c);
    const double u = r[HS_P_K_p] * (r[HS_P_y_r] - r[HS_P_y_m]);
    r[HS_P_i_v] = u > r[HS_P_i_max] ? r[HS_P_i_max] : (u < -r[HS_P_i_max] ? -r[HS_P_i_max] : u);
    return HS_OK;
}

const hs_model hs_model_p = {"P", HS_P_N_VARIABLES, hs_p_variables, HS_P_N_REAL, HS_P_N_INTEGER, HS_P_N_STRING, 0,
                             initialize, hs_sampled_step, sample};
'''


def p_controller(folder: Path) -> Controller:
    """The recipe: a C file in the controller's folder and one registry entry."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "p.c").write_text(P_LAW)
    spec = ModelSpec(name="P", description="proportional position controller i_v = K_p (y_r - y), sampled",
                     variables=(sample_period(), real("K_p", "parameter", "A/m", "proportional gain", 0.1, 0.0, 1e3),
                                current_limit(), *measurement_inputs(("y",)), *reference_inputs(1),
                                command_output()),
                     sources=(folder / "p.c",))
    return Controller("p", spec, "P", "a proportional controller, for the registry's test")


def git_status() -> str:
    return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT, capture_output=True,
                          text=True).stdout


@pytest.fixture(scope="module")
def recipe(built, tmp_path_factory):
    """Everything the recipe does, with the P controller registered for that time only."""
    tmp = tmp_path_factory.mktemp("recipe")
    before = git_status()
    shutil.copytree(built["python"].parent, tmp / "build", ignore=shutil.ignore_patterns(".lock"))
    stamp = json.loads((tmp / "build" / fmu_build.STAMP).read_text())
    mtimes = {f.name: f.stat().st_mtime_ns for f in (tmp / "build" / "fmus-native").glob("*.fmu")}
    entry = register(p_controller(tmp / "p"))
    try:
        folders = fmu_build.build(tmp / "build", log=None)
        out = {"stamp": stamp, "mtimes": mtimes, "folders": folders, "tmp": tmp, "runs": {}}
        out["after"] = json.loads((tmp / "build" / fmu_build.STAMP).read_text())
        for engine, fmu_dir in (("python", folders["python"]), ("native", folders["native"]), ("core", None)):
            argv = ["run", "--controller", "p", "--reference", "step", "--t-end", "3", "--out", str(tmp / engine)]
            argv += ["--engine", "core"] if fmu_dir is None else ["--fmu-dir", str(fmu_dir)]
            out["runs"][engine] = cli.main(argv)
        out["compare"] = cli.main(["compare", "--out", str(tmp / "compare"), "--jobs", "2", "--fmu-dir",
                                   str(folders["native"]), "--plants", "0"])
        out["controllers"] = list(CONTROLLERS)
    finally:
        unregister(entry.name)
    out["touched"] = git_status() != before
    return out


def test_a_new_controller_builds_its_own_fmus_and_nothing_else(recipe):
    folders = recipe["folders"]
    assert {f.name: f.stat().st_mtime_ns for f in folders["native"].glob("*.fmu") if f.name != "P.fmu"} == \
        recipe["mtimes"]
    assert set(recipe["after"]) == set(recipe["stamp"]) | {"native/P", "python/P", "fmi3/P", "clocked/P"}
    assert {k: v for k, v in recipe["after"].items() if not k.endswith("/P")} == recipe["stamp"]
    for kind in ("python", "native"):
        assert (folders[kind] / "P.fmu").exists()
    assert not recipe["touched"], "the recipe wrote into the tree"


def test_a_new_controller_runs_on_all_three_engines_to_the_same_bit(recipe):
    assert recipe["runs"] == {"python": 0, "native": 0, "core": 0}
    csv = {engine: (recipe["tmp"] / engine / "p_step.csv").read_bytes() for engine in recipe["runs"]}
    assert csv["python"] == csv["native"] == csv["core"]
    sidecar = json.loads((recipe["tmp"] / "core" / "p_step.json").read_text())
    assert sidecar["complete"] and sidecar["summary"]["rms_error"] < 0.05


def test_a_new_controller_takes_its_place_in_the_comparison(recipe):
    assert recipe["compare"] == 0
    out = recipe["tmp"] / "compare"
    values = json.loads((out / "metrics.json").read_text())["values"]
    assert set(values) == set(recipe["controllers"]) and "p" in values
    assert 0 < values["p"]["step"]["entire"]["MPA"] < values["pi"]["step"]["entire"]["MPA"] * 20
    report = (out / "report.md").read_text()
    assert "a proportional controller, for the registry's test" in report and "### P, point-to-point" in report


def test_the_comparison_writes_the_report_and_its_parts(recipe):
    out = recipe["tmp"] / "compare"
    values = json.loads((out / "metrics.json").read_text())["values"]
    for c in values:
        for ref in ("sine", "step"):
            for w in ("entire", "steady"):
                assert set(values[c][ref][w]) == set(CRITERIA)
                assert all(math.isfinite(x) for x in values[c][ref][w].values())
    csv_rows = (out / "metrics.csv").read_text().splitlines()
    runs = [c for c in CRITERIA.values() if c.kind == "run"]
    # every criterion per controller, reference and window; the run criteria again with the sensor models
    assert len(csv_rows) == 1 + len(values) * 2 * 2 * (len(CRITERIA) + len(runs))
    assert any(",entire_sensors,MPA," in row for row in csv_rows)
    for name in ("apa.png", "mpa.png", "wpa.png", "metrics.md", "report.md"):
        assert (out / name).stat().st_size > 0
    for c in values:
        for ref in ("sine", "step"):
            for kind in ("tracking", "error", "input"):
                assert (out / "figures" / f"{c}_{ref}_{kind}.png").exists()
            assert (out / "runs" / f"{c}_{ref}_reduced_supply.csv").exists()
    report = (out / "report.md").read_text()
    assert "reproduced" in report and "![APA](apa.png)" in report
    assert values["bs2"]["sine"]["entire"]["MPA"] < values["pi"]["sine"]["entire"]["MPA"]


def test_the_built_in_controllers_compare_as_shipped_to_the_bit(recipe):
    out = recipe["tmp"] / "compare"
    shipped = (REFERENCE / "metrics.csv").read_text().splitlines()
    ours = [row for row in (out / "metrics.csv").read_text().splitlines() if not row.startswith("p,")]
    assert ours == shipped
    differ = []
    for line in (REFERENCE / "runs.sha256").read_text().splitlines():
        digest, name = line.split()
        if hashlib.sha256((out / "runs" / name).read_bytes()).hexdigest() != digest:
            differ.append(name)
    assert not differ, f"these runs differ from tests/reference/compare: {differ}"
