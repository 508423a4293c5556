"""The layers stay visible: what each part of the tree may import, and what an FMU bundles."""
import ast
import re
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("fmus.plant", "fmus.reference", "fmus.controller")
#: part of the tree -> (its files, the modules it must not import: the project's layers above it and the FMI tools)
LAYERS = {
    "the shared core (layer 1)": (["hydroservo"], ("fmus", "cosim", "hydrostudies", "build_fmus", "fmpy", "pythonfmu")),
    "the models (layer 1)": ([m.replace(".", "/") for m in MODELS],
                             ("fmus.build", "fmus.model_description", "fmus.python", "fmus.native", "fmus.generate",
                              "cosim", "hydrostudies", "build_fmus", "fmpy", "pythonfmu")),
    "the FMU glue and builds (layer 2)": (["fmus"], ("cosim", "hydrostudies", "build_fmus")),
    "the generic master (beside the models, under the studies)": (["cosim"], ("hydroservo", "fmus", "hydrostudies", "build_fmus")),
    "the build's orchestrator": (["build_fmus.py"], ("hydrostudies", "cosim")),
}


def module_of(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path) -> set[str]:
    """Every module ``path`` imports (relative imports resolved), at any depth of the file."""
    package = module_of(path) if path.name == "__init__.py" else module_of(path).rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[:len(package.split(".")) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            names.add(module)
            names |= {f"{module}.{a.name}" for a in node.names}
    return names


def files_of(places) -> list[Path]:
    out = []
    for place in places:
        path = ROOT / place
        out += [path] if path.is_file() else sorted(path.rglob("*.py"))
    return out


@pytest.mark.parametrize("layer", LAYERS)
def test_a_part_imports_nothing_of_the_layers_above_it(layer):
    places, forbidden = LAYERS[layer]
    models = files_of([m.replace(".", "/") for m in MODELS])
    for path in files_of(places):
        if layer.startswith("the FMU glue") and path in models:
            continue  # the models have their own, stricter row
        wrong = {m for m in imported(path) for f in forbidden if m == f or m.startswith(f + ".")}
        assert not wrong, f"{path.relative_to(ROOT)} imports {sorted(wrong)}"


def test_a_model_folder_holds_the_models_own_files_and_the_core_none():
    # each model's C file lies in its folder; the shared core holds the component layer, the laws' interface, the
    # integrator and the lanes' vectors only (the integrator as a header, compiled by the Plant for its own states)
    core = ROOT / "hydroservo" / "csrc"
    assert sorted(p.name for p in core.rglob("*.c")) == ["component.c"]
    assert sorted(p.name for p in core.rglob("*.h")) == ["hs_component.h", "hs_lanes.h", "hs_law.h", "hs_rodas.h"]
    import fmus
    for spec in fmus.specs():
        assert spec.sources[0].parent.parent.name in ("fmus", "controller"), spec.sources[0]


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
    bindings = {"core": ROOT / "hydroservo" / "core.py", "plant": ROOT / "fmus" / "plant" / "binding.py"}
    declared = set()
    for path in bindings.values():
        declared |= set(re.findall(r'"(hs_\w+)": \(', path.read_text()))
    for path in (*bindings.values(), ROOT / "fmus" / "python" / "slave.py"):
        called = set(re.findall(r"dll\.(hs_\w+)\(", path.read_text()))
        assert called <= declared, f"{path.name} calls undeclared {sorted(called - declared)}"
    # the Plant's functions are called through the table they are declared with
    assert set(re.findall(r'functions\([^)]*\)\["(\w+)"\]', bindings["plant"].read_text())) == \
        {name[len("hs_plant_"):] for name in re.findall(r'"(hs_plant_\w+)": \(', bindings["plant"].read_text())}
