"""The layers stay visible: what each package may import, and what an FMU bundles."""
import ast
import re
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package -> the project's and the FMI packages it must not import
FORBIDDEN = {
    "hydroservo": {"cosim", "hydrostudies", "fmus", "fmpy", "pythonfmu"},   # layer 1: models and laws
    "fmus": {"cosim", "hydrostudies"},                                      # layer 2: FMU wrappers
    "cosim": {"hydroservo", "hydrostudies", "fmus"},                        # layer 3: the generic master
}


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", FORBIDDEN)
def test_a_package_imports_nothing_of_the_layers_above_it(package):
    for path in (ROOT / package).rglob("*.py"):
        wrong = imported(path) & FORBIDDEN[package]
        assert not wrong, f"{path.relative_to(ROOT)} imports {sorted(wrong)}"


def test_a_pythonfmu_fmu_bundles_only_what_it_runs(fmu_dir):
    with zipfile.ZipFile(fmu_dir / "Plant.fmu") as zf:
        names = {re.sub(r"_[0-9a-f]{10}", "_<build>", n) for n in zf.namelist()
                 if n.startswith("resources/") and not n.startswith("resources/pythonfmu/")}
    bundle = "resources/hydroservo_plant_<build>/"
    assert names == {"resources/Plant_<build>.py", "resources/slavemodule.txt", bundle + "__init__.py",
                     bundle + "slave.py", bundle + "core.py", bundle + "modelDescription.xml",
                     bundle + "linux64/libhscore.so", bundle + "win64/hscore.dll"}


def test_every_core_function_called_through_ctypes_is_declared():
    """An undeclared ctypes function takes its arguments as C ints, which truncates pointers."""
    core = (ROOT / "hydroservo" / "core.py").read_text()
    declared = set(re.findall(r'"(hs_\w+)": \(', core)) | set(re.findall(r'for name in \(([^)]*)\)', core)[0]
                                                             .replace('"', "").replace(" ", "").split(","))
    declared |= set(re.findall(r"self\.dll\.(hs_\w+)\.(?:restype|argtypes)", core))
    for path in (ROOT / "hydroservo" / "core.py", ROOT / "fmus" / "python" / "slave.py"):
        called = set(re.findall(r"dll\.(hs_\w+)\(", path.read_text()))
        assert called <= declared, f"{path.name} calls undeclared {sorted(called - declared)}"
