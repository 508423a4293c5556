"""The README's commands and tables agree with the project."""
import re
from pathlib import Path

from cosim.describe import tables

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```sh\n(.+?)\n```", README)
    test_command = next(c for c in commands if "pytest" in c)
    ci = (ROOT / ".ci" / "run").read_text()
    assert test_command in ci.splitlines()


def test_readme_variable_tables_match_the_fmus(fmu_dir):
    section = README.split("<!-- fmu-tables:start -->\n")[1].split("<!-- fmu-tables:end -->")[0]
    expected = tables([fmu_dir / f"{n}.fmu" for n in ("Reference", "PI", "BS1", "BS2", "Plant")])
    assert section == expected
