"""The recipe for a new controller, end to end: one folder in fmus/controller/, and nothing else touched.

A copy of the tree (committed in a git repository of its own) gets the folder of tests/new_controller/pd (a PD
controller: its ``__init__.py`` and ``pd.c``, with a unit of its own, A.s/m, composed of known ones).  In the
copy, the build builds its FMUs and only those, it runs on all three engines to the same bit, takes its place in
``cosim compare``, and the tests that read the tree (documentation, generated files, layers, cross-check, FMUs)
pass; git status then shows the folder and nothing else.  Deleting the folder removes its FMUs and packages at the
next build.  The comparison it runs is the suite's one comparison: it also checks the report's parts, and that
the built-in controllers' tables and trajectories are those shipped in tests/reference/compare (python
tests/reference/update.py rewrites them, when a change of behaviour is meant).
"""
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fmus import build as fmu_build
from fmus.controller import CONTROLLERS
from hydrostudies.criteria import CRITERIA

# one worker takes the module, so that the recipe (a module fixture: a build, runs and a comparison) runs once
pytestmark = pytest.mark.xdist_group("registry")

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "reference" / "compare"
FOLDER = ROOT / "tests" / "new_controller" / "pd"
#: the tests that read the tree, run in the copy with the new folder in it
TREE_TESTS = ["tests/test_readme.py", "tests/test_codegen.py", "tests/test_layers.py", "tests/test_cross_check.py",
              "tests/test_fmus.py", "-k", "not reproduced_by_its_generator and not only_regenerates and not wine"]


def git(*args, cwd) -> str:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True).stdout


def tree_copy(dest: Path, build: Path) -> Path:
    """The tree as it is (committed or not, without what git ignores), its compiled parts and its build, in a git
    repository of its own with everything committed."""
    files = git("ls-files", "-co", "--exclude-standard", "-z", cwd=ROOT).split("\0")
    for name in filter(None, files):
        if (ROOT / name).is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)
    for compiled in [*ROOT.glob("hydroservo/_core*"), *ROOT.glob("cosim/_stepper*")]:
        shutil.copy2(compiled, dest / compiled.relative_to(ROOT))
    shutil.copytree(build, dest / "build", ignore=shutil.ignore_patterns(".lock", "other-plant", "sanitized*"))
    git("init", "-q", cwd=dest)
    git("add", "-A", cwd=dest)
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "tree", cwd=dest)
    return dest


@pytest.fixture(scope="module")
def recipe(built, tmp_path_factory):
    """Everything the recipe does, in a copy of the tree with the PD folder dropped into fmus/controller/."""
    tmp = tmp_path_factory.mktemp("recipe")
    tree = tree_copy(tmp / "tree", built["python"].parent)
    env = {**os.environ, "PYTHONPATH": str(tree)}  # the copy's modules, not those of the installed checkout

    def python(*args, timeout=900):
        return subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, text=True,
                              timeout=timeout)

    stamp = json.loads((tree / "build" / fmu_build.STAMP).read_text())
    mtimes = {f.name: f.stat().st_mtime_ns for f in (tree / "build" / "fmus-native").glob("*.fmu")}
    shutil.copytree(FOLDER, tree / "fmus" / "controller" / "pd", ignore=shutil.ignore_patterns("__pycache__"))
    out = {"stamp": stamp, "mtimes": mtimes, "tmp": tmp, "tree": tree, "runs": {}}
    out["build"] = python("build_fmus.py", "--out", "build")
    out["after"] = json.loads((tree / "build" / fmu_build.STAMP).read_text())
    folders = {kind: tree / "build" / name for kind, name in fmu_build.SETS.items()}
    out["folders"] = folders
    for engine, fmu_dir in (("python", folders["python"]), ("native", folders["native"]), ("core", None)):
        argv = ["run", "--controller", "pd", "--reference", "step", "--t-end", "3", "--out", str(tmp / engine)]
        argv += ["--engine", "core"] if fmu_dir is None else ["--fmu-dir", str(fmu_dir)]
        out["runs"][engine] = python("-m", "hydrostudies", *argv).returncode
    # without its figures (half its time): tests/test_duty_cycle.py's comparison checks them; in this process (its
    # 30 runs take less than two workers' start)
    compared = python("-m", "hydrostudies", "compare", "--out", str(tmp / "compare"), "--jobs", "1", "--fmu-dir",
                      str(folders["native"]), "--plants", "0", "--no-figures")
    out["compare"] = compared.returncode
    out["compare_stderr"] = compared.stderr
    out["controllers"] = [*CONTROLLERS, "pd"]
    out["tests"] = python("-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0", *TREE_TESTS)
    out["status"] = git("status", "--porcelain", "--untracked-files=normal", cwd=tree)
    shutil.rmtree(tree / "fmus" / "controller" / "pd")
    out["removed"] = python("build_fmus.py", "--out", "build")
    out["left"] = sorted(str(p.relative_to(tree / "build")) for p in (tree / "build").rglob("*PD*"))
    return out


def test_a_new_controller_builds_its_own_fmus_and_nothing_else(recipe):
    assert recipe["build"].returncode == 0, recipe["build"].stderr[-2000:]
    folders = recipe["folders"]
    assert {f.name: f.stat().st_mtime_ns for f in folders["native"].glob("*.fmu") if f.name != "PD.fmu"} == \
        recipe["mtimes"]
    assert set(recipe["after"]) == set(recipe["stamp"]) | {"native/PD", "python/PD", "fmi3/PD", "clocked/PD"}
    assert {k: v for k, v in recipe["after"].items() if not k.endswith("/PD")} == recipe["stamp"]


def test_the_folder_is_the_whole_change_and_the_tree_s_tests_pass_with_it(recipe):
    tests = recipe["tests"]
    assert tests.returncode == 0, tests.stdout[-3000:]
    assert " passed" in tests.stdout and "PD-native" not in tests.stdout  # nothing of PD failed or was skipped
    assert recipe["status"] == "?? fmus/controller/pd/\n", recipe["status"]


def test_deleting_the_folder_removes_its_fmus_and_packages_at_the_next_build(recipe):
    assert recipe["removed"].returncode == 0, recipe["removed"].stderr[-2000:]
    assert "removed" in recipe["removed"].stdout
    assert recipe["left"] == []
    stamp = json.loads((recipe["tree"] / "build" / fmu_build.STAMP).read_text())
    assert stamp == recipe["stamp"]


def test_a_new_controller_runs_on_all_three_engines_to_the_same_bit(recipe):
    assert recipe["runs"] == {"python": 0, "native": 0, "core": 0}
    csv = {engine: (recipe["tmp"] / engine / "pd_step.csv").read_bytes() for engine in recipe["runs"]}
    assert csv["python"] == csv["native"] == csv["core"]
    sidecar = json.loads((recipe["tmp"] / "core" / "pd_step.json").read_text())
    assert sidecar["complete"] and sidecar["summary"]["rms_error"] < 0.05


def test_a_new_controller_takes_its_place_in_the_comparison(recipe):
    assert recipe["compare"] == 0, recipe["compare_stderr"][-2000:]
    out = recipe["tmp"] / "compare"
    values = json.loads((out / "metrics.json").read_text())["values"]
    assert set(values) == set(recipe["controllers"]) and "pd" in values
    assert 0 < values["pd"]["step"]["entire"]["MPA"] < values["pi"]["step"]["entire"]["MPA"] * 20
    report = (out / "report.md").read_text()
    assert "PD on the measured velocity" in report and "| PD |" in report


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
    for name in ("metrics.md", "report.md"):
        assert (out / name).stat().st_size > 0
    for c in values:
        for ref in ("sine", "step"):
            assert (out / "runs" / f"{c}_{ref}_reduced_supply.csv").exists()
    report = (out / "report.md").read_text()
    # --no-figures: none drawn, none shown (tests/test_duty_cycle.py checks a comparison's figures)
    assert "reproduced" in report and "![" not in report and not list(out.rglob("*.png"))
    assert values["bs2"]["sine"]["entire"]["MPA"] < values["pi"]["sine"]["entire"]["MPA"]


def test_the_built_in_controllers_compare_as_shipped_to_the_bit(recipe):
    out = recipe["tmp"] / "compare"
    shipped = (REFERENCE / "metrics.csv").read_text().splitlines()
    built_in = {row.split(",")[0] for row in shipped[1:]}  # the controllers the references were stored for
    ours = (out / "metrics.csv").read_text().splitlines()
    assert built_in <= set(recipe["controllers"])
    assert [ours[0]] + [row for row in ours[1:] if row.split(",")[0] in built_in] == shipped
    differ = []
    for line in (REFERENCE / "runs.sha256").read_text().splitlines():
        digest, name = line.split()
        if hashlib.sha256((out / "runs" / name).read_bytes()).hexdigest() != digest:
            differ.append(name)
    assert not differ, f"these runs differ from tests/reference/compare: {differ}"
