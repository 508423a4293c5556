"""The README's commands and tables agree with the project."""
import ast
import re
from pathlib import Path

from fmus.controller import CONTROLLERS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```sh\n(.+?)\n```", README)
    test_command = next(c for c in commands if "pytest" in c)
    ci = (ROOT / ".ci" / "run").read_text()
    assert test_command in ci.splitlines()


def test_the_variable_tables_match_the_fmus(fmu_dir, native_dir):
    from hydrostudies import docs
    listed = docs.listed()
    # the published models, at least: the Plant, the Reference and every controller of the stored comparison
    published = {row.split(",")[0] for row in (ROOT / "tests/reference/compare/metrics.csv").read_text().splitlines()[1:]}
    fmus = {c.name: c.fmu for c in CONTROLLERS.values()}
    assert {"Plant", "Reference", *(fmus[name] for name in published)} <= set(listed)
    assert docs.written() == docs.section(fmu_dir, listed), "run python -m hydrostudies.docs"
    assert docs.written() == docs.section(native_dir, listed)


def test_the_fmpy_command_of_the_docs_simulates_the_plant_alone(fmu_dir, tmp_path):
    import shlex
    import subprocess
    import sys

    import numpy as np
    tools = (ROOT / "docs" / "tools.md").read_text()
    command = next(c for c in re.findall(r"```sh\n(.+?)\n```", tools) if "fmpy simulate" in c)
    args = shlex.split(command)
    assert args[0].endswith("bin/fmpy")
    fmpy = Path(sys.executable).parent / "fmpy"  # the same script, in the environment running the tests
    out = tmp_path / "plant.csv"
    args = [str(fmpy)] + [str(out) if a == "plant.csv" else str(ROOT / a) if a.startswith(("build/", "examples/"))
                          else a for a in args[1:]]
    subprocess.run(args, check=True, cwd=tmp_path, capture_output=True, timeout=300)
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data["time"][-1] == 2.4 and len(data) > 2000
    # the staircase of currents moves the piston both ways and the spool follows
    assert data["y"].max() > 1e-3 and data["y"].min() < -1e-3
    assert np.all(np.abs(data["x_v"]) <= 5e-3 * (1 + 1e-9))


def test_the_readme_is_a_page_a_newcomer_reads_first():
    lines = README.splitlines()
    assert len(lines) <= 200
    commands = re.findall(r"```sh\n(.+?)\n```", README)
    assert sum(c.startswith("tools/system-packages.sh") for c in commands) == 2  # the two commands
    for doc in re.findall(r"docs/\w+\.md", README):
        assert (ROOT / doc).is_file(), doc
    # a controller is introduced by its own folder: its package's docstring says what it is
    for controller in CONTROLLERS.values():
        doc = ast.get_docstring(ast.parse((controller.folder / "__init__.py").read_text()))
        assert doc and len(doc.split()) >= 5, f"{controller.folder}/__init__.py says nothing of its controller"
