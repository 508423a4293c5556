"""Builds per model and by content: what a model's FMUs are made from decides, not where the checkout lives.

The same sources give byte-identical FMUs (both sets) wherever they are built, and a build compiles an object
shared between models once; a change in one
controller's C file changes that controller's digests only; a checkout moved elsewhere has the same
digests, so nothing is rebuilt.
"""
import json
import shutil
import subprocess
import sys
import zipfile
from dataclasses import replace
from pathlib import Path

import fmus
from fmus import build as fmu_build
from fmus.controller import CONTROLLERS

ROOT = Path(__file__).resolve().parents[1]
DIGESTS = ("import json, fmus; from fmus import build as b; "
           "print(json.dumps({f'{k}/{s.name}': b.BUILDERS[k][1](s) for k in b.BUILDERS for s in fmus.specs() "
           "if b.BUILDERS[k][2] is None or b.BUILDERS[k][2](s)}))")


def digests_at(root: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", DIGESTS], cwd=root, capture_output=True, text=True, check=True,
                         env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(root), "HOME": str(Path.home())})
    return json.loads(out.stdout)


def test_the_same_sources_give_byte_identical_fmus_wherever_they_are_built(built, tmp_path):
    """PI built alone in a folder of its own gives the bytes of the session's build of every model in build/."""
    spec = CONTROLLERS["pi"].spec
    elsewhere = fmu_build.build(tmp_path / "deep" / "elsewhere", models=[spec], log=None)
    session = {kind: built["python"].parent / name for kind, name in fmu_build.SETS.items()}
    for kind in ("python", "native", "fmi3", "clocked"):
        a, b = session[kind] / "PI.fmu", elsewhere[kind] / "PI.fmu"
        assert a.read_bytes() == b.read_bytes(), kind
        with zipfile.ZipFile(a) as zf:
            assert {i.date_time for i in zf.infolist()} == {fmu_build.ZIP_TIME}
            assert [i.filename for i in zf.infolist()] == sorted(i.filename for i in zf.infolist())


def test_a_build_takes_each_shared_object_from_its_store_and_the_library_is_the_same(tmp_path):
    """The objects a build shares between models and sets (the component layer, the glue) are named by what makes
    them: a library linked from the store is the library compiled in one call, to the byte; an object is
    compiled once; a change in a header a file includes renames its object, a header it does not include
    does not."""
    from hydroservo import sources
    spec = CONTROLLERS["pi"].spec
    c_files = sources.write_sources(tmp_path / "src", sources.model_sources([spec]))
    linux = sources.PLATFORMS["linux64"]
    one_call = sources.compile_library(tmp_path / "src", c_files, tmp_path / "one" / "libpi.so", linux)
    store = tmp_path / "objects"
    stored = sources.compile_library(tmp_path / "src", c_files, tmp_path / "two" / "libpi.so", linux, objects=store)
    assert stored.read_bytes() == one_call.read_bytes()
    made = {p.name: p.stat().st_ino for p in store.iterdir()}  # a compiled object is a new file (os.replace)
    assert sorted(p.suffix for p in store.iterdir()) == [".o"] * len(c_files)  # nothing half-written left
    again = sources.compile_library(tmp_path / "src", c_files, tmp_path / "three" / "libpi.so", linux, objects=store)
    assert again.read_bytes() == one_call.read_bytes()
    assert {p.name: p.stat().st_ino for p in store.iterdir()} == made  # every object taken, none compiled
    head = [linux.compiler, "-O2"]
    key = sources.object_key(tmp_path / "src", "component.c", head)
    assert sources.object_key(tmp_path / "src", "component.c", head + ["-DX"]) != key
    (tmp_path / "src" / "pi_vars.h").write_text((tmp_path / "src" / "pi_vars.h").read_text() + "\n")
    assert sources.object_key(tmp_path / "src", "component.c", head) == key  # not one of component.c's headers
    (tmp_path / "src" / "hs_component.h").write_text((tmp_path / "src" / "hs_component.h").read_text() + "\n")
    assert sources.object_key(tmp_path / "src", "component.c", head) != key


def test_a_pythonfmu_bundle_is_named_by_its_contents(tmp_path):
    spec = CONTROLLERS["pi"].spec
    other = replace(spec, variables=tuple(v.with_start(0.2) if v.name == "K_p" else v for v in spec.variables))
    names = {fmu_build.python_bundle(s)[2] for s in (spec, other)}
    assert len(names) == 2 and all(n.startswith("hydroservo_pi_") for n in names)
    assert fmu_build.python_bundle(spec)[2] == fmu_build.python_bundle(spec)[2]


def test_a_moved_checkout_has_the_same_digests_and_one_changed_c_file_changes_its_model_s_only(tmp_path):
    here = digests_at(ROOT)
    moved = tmp_path / "moved" / "checkout"
    for part in ("hydroservo", "fmus"):
        shutil.copytree(ROOT / part, moved / part, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    assert digests_at(moved) == here
    pi_c = moved / "fmus" / "controller" / "pi" / "pi.c"
    pi_c.write_text(pi_c.read_text() + "\n/* a change */\n")
    changed = digests_at(moved)
    assert {k for k in here if changed[k] != here[k]} == {"native/PI", "python/PI", "fmi3/PI", "clocked/PI"}
    assert len(here) == (len(fmu_build.SETS) - 1) * len(fmus.specs()) + len([s for s in fmus.specs() if fmu_build.sampled(s)])


def test_an_fmu_takes_the_library_s_objects_of_the_files_that_export_nothing(tmp_path):
    """An FMU's binary (-DHS_FMU) and a library of the core (-DHS_LIBRARY) of the same sources share the objects
    of every file that defines nothing a library exports: of PI's, all but the component layer, which the FMU
    compiles with its own flag; the FMU's binary still exports nothing of the core.  The store keeps what
    builds used last, up to its size."""
    from hydroservo import sources
    spec = CONTROLLERS["pi"].spec
    c_files = sources.write_sources(tmp_path / "src", sources.model_sources([spec]))
    linux = sources.PLATFORMS["linux64"]
    store = tmp_path / "objects"
    sources.compile_library(tmp_path / "src", c_files, tmp_path / "lib" / "libpi.so", linux, sources.LIBRARY, store)
    library = {p.name for p in store.iterdir()}
    assert len(library) == len(c_files)
    exporting = [p.name for p in store.iterdir() if sources.defines_exported(p.read_bytes())]
    assert len(exporting) == 1  # the component layer (hs_*): models.c exports its digests in the in-process core only
    fmu = sources.compile_library(tmp_path / "src", c_files, tmp_path / "fmu" / "pi.so", linux, sources.FMU, store)
    assert len({p.name for p in store.iterdir()} - library) == len(exporting)  # it compiled anew, no other
    dynamic = subprocess.run(["nm", "-D", "--defined-only", str(fmu)], capture_output=True, text=True, check=True)
    assert not [line for line in dynamic.stdout.splitlines() if " hs_" in line]
    sizes = sorted((p.stat().st_mtime_ns, p.stat().st_size, p.name) for p in store.iterdir())
    sources.prune_objects(store, sum(size for _, size, _ in sizes[1:]))  # room for all but the one used longest ago
    assert sorted(p.name for p in store.iterdir()) == sorted(name for _, _, name in sizes[1:])

