"""Build the project's FMUs, both sets, from the compiled core, and validate them.

    python build_fmus.py [--force] [--out DIR]

For every model (the Plant, the Reference and every controller of the
registry, :mod:`hydroservo.controllers`) it writes

* ``DIR/fmus-native/<Model>.fmu``: a native FMI 2.0 co-simulation FMU: the core's
  sources for this one model with the FMI glue (``fmus/native/fmi2.c``) in
  ``sources/``, listed in ``<SourceFiles>``, compiled for linux64 (the system
  C compiler) and win64 (mingw-w64, where installed).  No Python anywhere;
* ``DIR/fmus/<Model>.fmu``: the pythonfmu FMU: pythonfmu's Python glue
  (``fmus/python/slave.py``) over the same core library, compiled for both
  platforms and bundled under a package name unique to the build
  (``hydroservo_<model>_<digest>``), so that FMUs of any kind and of different
  builds can share one Python process.  Its binary is the status shim
  (``fmus/python/status_shim.c``) in front of pythonfmu's export library, so
  that bad input is answered with fmi2Error;
* ``DIR/ssp/`` and ``DIR/ssp-native/``: one SSP 1.0 package per controller
  (``HydraulicServo_<controller>.ssp``: the three FMUs of the loop, their
  connections by name, the default scenario's parameters and the sample
  period as step size), validated against the SSP schema FMPy ships;
* ``DIR/cross-check/``: the native FMUs with reference results in the layout of
  the FMI cross-check (``fmus/2.0/cs/linux64/hydroservo/<version>/<Model>/``:
  the FMU, ``<Model>_in.csv`` where it has inputs, ``<Model>_ref.csv`` as FMPy
  simulates it from them, ``<Model>_ref.opt``, a ReadMe), which
  ``python -m fmpy.cross_check.validate_vendor_repo DIR/cross-check`` accepts.

Both sets have the same variables (one generator, ``fmus/model_description.py``).
Every FMU must pass ``fmpy.validation.validate_fmu`` with zero problems, or the
build fails.  Each model's FMUs are rebuilt only when the digest of what they are
made from differs from the one stored with the last build (``DIR/.source-digest``),
so a controller added to the registry builds its own FMUs and nothing else.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
import tempfile
import zipfile
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

from fmus import compile as native  # noqa: E402
from fmus import model_description as md  # noqa: E402

FMUS_DIR = ROOT / "fmus"
DEFAULT_OUT = ROOT / "build"
SHIM = FMUS_DIR / "python" / "status_shim.c"
GLUE = FMUS_DIR / "python" / "slave.py"
BINDING = ROOT / "hydroservo" / "core.py"
INNER = {"linux64": "pythonfmu-export.so", "win64": "pythonfmu-export.dll"}


def version() -> str:
    """The project's version (the FMUs' version attribute).

    Returns
    -------
    str
    """
    try:
        return metadata.version("hydroservo")
    except metadata.PackageNotFoundError:
        return "0.0.0"


def specs():
    """The models to build: the plant, the reference and every registered controller.

    Returns
    -------
    list of hydroservo.spec.ModelSpec
    """
    from hydroservo import codegen
    return codegen.core_specs()


def source_digest(models) -> str:
    """Digest of everything the FMUs of ``models`` are built from.

    Returns
    -------
    str
    """
    import pythonfmu
    h = hashlib.sha256(f"{pythonfmu.__version__}\n{native.compiler_versions()}\n{version()}".encode())
    files = sorted((ROOT / "hydroservo").rglob("*.py")) + sorted((ROOT / "hydroservo" / "csrc").rglob("*.[ch]"))
    files += sorted(FMUS_DIR.rglob("*.py")) + sorted(FMUS_DIR.rglob("*.c")) + [Path(__file__)]
    for spec in models:  # controllers registered from outside the tree
        files += [Path(s) for s in spec.sources if Path(s).is_absolute()]
    for f in files:
        if "__pycache__" in f.parts:
            continue
        h.update(str(f).encode())
        h.update(f.read_bytes())
    h.update(repr([(s.name, s.variables) for s in models]).encode())
    return h.hexdigest()


def platforms() -> list:
    """The platforms this machine can compile for (linux64 always; win64 with mingw-w64).

    Returns
    -------
    list of fmus.compile.Platform
    """
    return [p for p in native.PLATFORMS.values() if p.available()]


def build_native(spec, out: Path, work: Path) -> Path:
    """The native FMU of ``spec`` in ``out``.

    Returns
    -------
    pathlib.Path
    """
    files = native.model_sources(spec)
    files["fmi2.c"] = native.NATIVE_GLUE
    for header in native.fmi_headers():
        files[header.name] = header
    names = sorted(files)
    c_files = sorted(n for n in names if n.endswith(".c")) + ["fmu.c"]
    root = md.model_description(spec, version(), f"hydroservo {version()} (native core)", False,
                                source_files=c_files)
    files["fmu.c"] = native.fmu_source(spec, root.get("guid"))
    sources = work / "native" / spec.name / "sources"
    native.write_sources(sources, files)
    binaries = {p.name: native.compile_library(sources, c_files, work / "native" / spec.name / "binaries" / p.name /
                                               f"{spec.name}{p.suffix}", p) for p in platforms()}
    fmu = out / f"{spec.name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", md.to_bytes(root))
        for platform, path in binaries.items():
            zf.write(path, f"binaries/{platform}/{path.name}")
        for name in sorted(files):
            zf.write(sources / name, f"sources/{name}")
    return fmu


def build_python(spec, out: Path, work: Path) -> Path:
    """The pythonfmu FMU of ``spec`` in ``out``.

    Returns
    -------
    pathlib.Path
    """
    from pythonfmu.builder import FmuBuilder
    files = native.model_sources(spec)
    c_files = sorted(n for n in files if n.endswith(".c")) + ["fmu.c"]
    root = md.model_description(spec, version(), f"hydroservo {version()} (pythonfmu {_pythonfmu()} over the core)",
                                True)
    guid = root.get("guid")
    # the bundle's name: unique to this model and build, so that no two different bundles share a name in a process
    digest = hashlib.sha256(md.to_bytes(root) + GLUE.read_bytes() + BINDING.read_bytes()
                            + "".join(str(v) for v in files.values()).encode()).hexdigest()[:10]
    package = f"hydroservo_{spec.name.lower()}_{digest}"
    stage = work / "python" / spec.name
    bundle = stage / package
    files["fmu.c"] = native.fmu_source(spec, guid)
    sources = work / "python-sources" / spec.name
    native.write_sources(sources, files)
    for p in platforms():
        library = "hscore.dll" if p.name == "win64" else "libhscore.so"
        native.compile_library(sources, c_files, bundle / p.name / library, p)
    (bundle / "__init__.py").write_text(f'"""The code the {spec.name} FMU runs (build {digest})."""\n')
    shutil.copyfile(GLUE, bundle / "slave.py")
    shutil.copyfile(BINDING, bundle / "core.py")
    (bundle / "modelDescription.xml").write_bytes(md.to_bytes(root))
    script = stage / f"{spec.name}_{digest}.py"
    script.write_text(f'"""pythonfmu FMU {spec.name}: the core\'s {spec.name} model (build {digest})."""\n'
                      "import ctypes\n\n"
                      f"from {package}.slave import CoreSlave\n\n"
                      "# pythonfmu 0.7's findClass releases this module's dictionary once per fmi2Instantiate (a\n"
                      "# borrowed reference from PyModule_GetDict); it runs this file each time, and this gives it back\n"
                      "ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))\n\n\n"
                      f"class {spec.name}(CoreSlave):\n"
                      f'    """{spec.description}"""\n\n'
                      f'    model = "{spec.name}"\n')
    fmu = out / f"{spec.name}.fmu"
    sys.path.insert(0, str(stage))
    try:
        FmuBuilder.build_FMU(script, dest=fmu, project_files=[bundle], needsExecutionTool=True,
                             canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    finally:
        sys.path.remove(str(stage))
    shims = {p.name: native.compile_library(SHIM.parent, [SHIM.name], work / "shim" / p.name / f"shim{p.suffix}",
                                            _shim_platform(p)) for p in platforms()}
    _patch(fmu, spec.name, shims)
    return fmu


def _pythonfmu() -> str:
    import pythonfmu
    return pythonfmu.__version__


def _shim_platform(p):
    """The shim's compile: FMI headers from FMPy, dlopen's library on Linux."""
    from dataclasses import replace
    headers = native.fmi_headers()[0].parent
    extra = ("-ldl",) if p.name == "linux64" else ()
    return replace(p, flags=p.flags + (f"-I{headers}", f'-DINNER_NAME="{INNER[p.name]}"'),
                   libraries=p.libraries + extra)


def _patch(fmu: Path, model_identifier: str, shims: dict) -> None:
    """Put the status shim in front of pythonfmu's library on each platform."""
    tmp = fmu.with_suffix(".tmp")
    ours = {f"binaries/{platform}/{model_identifier}{'.dll' if platform == 'win64' else '.so'}": platform
            for platform in shims}
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            platform = ours.get(item.filename)
            if platform is not None:
                dst.writestr(f"binaries/{platform}/{INNER[platform]}", data)
                dst.write(shims[platform], item.filename)
            else:
                dst.writestr(item, data)
    tmp.replace(fmu)


def validate(fmu: Path) -> None:
    """Raise SystemExit if fmpy's validation finds any problem in ``fmu``."""
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(fmu))
    if problems:
        raise SystemExit(f"{fmu} fails validation:\n  " + "\n  ".join(problems))


def build(out: Path = DEFAULT_OUT, force: bool = False, models=None, quiet: bool = False) -> dict:
    """Build both FMU sets and the SSP packages into ``out``.

    Parameters
    ----------
    models : list of ModelSpec, optional
        The models to build (all by default).

    Returns
    -------
    dict
        ``{"python": folder, "native": folder, "ssp": folder, "ssp-native": folder}``.
    """
    out = Path(out)
    models = models or specs()
    folders = {"python": out / "fmus", "native": out / "fmus-native", "ssp": out / "ssp",
               "ssp-native": out / "ssp-native", "cross-check": out / "cross-check"}
    # one digest per model: a model whose sources did not change keeps its FMUs
    stamp = out / ".source-digest"
    try:
        built = json.loads(stamp.read_text()) if stamp.exists() and not force else {}
    except ValueError:
        built = {}
    digests = {s.name: source_digest([s]) for s in models}
    stale = [s for s in models if built.get(s.name) != digests[s.name] or not all(
        (folders[kind] / f"{s.name}.fmu").exists() for kind in ("python", "native"))]
    if not stale and built.get("*") == sorted(digests.items()):
        if not quiet:
            print(f"FMUs in {out} are up to date")
        return folders
    for folder in folders.values():
        folder.mkdir(parents=True, exist_ok=True)
    stamp.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        with ThreadPoolExecutor(max_workers=4) as pool:
            native_fmus = list(pool.map(lambda s: build_native(s, folders["native"], work), stale))
        python_fmus = [build_python(s, folders["python"], work) for s in stale]  # pythonfmu's builder imports
        for fmu in native_fmus + python_fmus:
            validate(fmu)
            if not quiet:
                print(f"built {fmu.relative_to(ROOT) if fmu.is_relative_to(ROOT) else fmu}: valid")
    write_ssps(folders["ssp"], folders["python"], models, quiet)
    write_ssps(folders["ssp-native"], folders["native"], models, quiet)
    write_cross_check(folders["cross-check"], folders["native"], models, quiet)
    stamp.write_text(json.dumps({**{k: v for k, v in built.items() if k != "*"}, **digests,
                                 "*": sorted(digests.items())}, indent=1))
    return folders


def write_ssps(ssp_dir: Path, fmu_dir: Path, models, quiet: bool = False) -> list[Path]:
    """One SSP package per controller built with the Reference and the Plant: the default (sine) scenario at the
    default sample period.

    Returns
    -------
    list of pathlib.Path
    """
    from fmpy.ssp.ssd import read_ssd
    from hydrostudies.scenarios import Scenario
    from hydroservo.controllers import CONTROLLERS
    written = []
    built = {spec.name for spec in models}
    for controller in CONTROLLERS.values():
        if not {controller.fmu, "Reference", "Plant"} <= built:
            continue
        path = Scenario(controller.name, "sine", fmu_dir=fmu_dir).write_ssp(ssp_dir / f"HydraulicServo_{controller.fmu}.ssp")
        read_ssd(str(path), validate=True)  # against the SSP schema fmpy ships
        if not quiet:
            print(f"built {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: valid")
        written.append(path)
    return written


#: The cross-check's reference runs: stop time and output interval; the Reference's 20 s at 10 ms keep
#: its CSV under the cross-check's 1 MB.
CROSS_CHECK_RUNS = {"Plant": (2.4, 1e-3), "Reference": (20.0, 1e-2)}
CONTROLLER_RUN = (2.0, 1e-3)


def cross_check_folder(root: Path, model: str) -> Path:
    """Where the cross-check tree under ``root`` keeps ``model``.

    Returns
    -------
    pathlib.Path
    """
    return root / "fmus" / "2.0" / "cs" / "linux64" / "hydroservo" / version() / model


def cross_check_inputs(model: str, fmu_dir: Path):
    """The inputs of a model's reference run: the README's staircase of valve currents for the Plant; a
    controller's measurements and references from its own closed loop (the step scenario, with the FMUs of
    ``fmu_dir``).

    Returns
    -------
    numpy.ndarray or None
        Rows of time and inputs, with named columns; None for a model without inputs.
    """
    import numpy as np
    from hydroservo.controllers import CONTROLLERS
    from hydrostudies.scenarios import Scenario
    if model == "Plant":
        return np.genfromtxt(ROOT / "examples" / "plant_input.csv", delimiter=",", names=True)
    controller = next((c for c in CONTROLLERS.values() if c.fmu == model), None)
    if controller is None:
        return None
    inputs = [v.name for v in controller.spec.of("input")]
    loop = Scenario(controller.name, "step", t_end=CONTROLLER_RUN[0], fmu_dir=fmu_dir).run(record=inputs)
    table = np.zeros(len(loop.time), dtype=[("time", float)] + [(n, float) for n in inputs])
    table["time"] = loop.time
    for j, n in enumerate(inputs):
        table[n] = loop.data[:, j]
    return table


def write_cross_check(root: Path, fmu_dir: Path, models, quiet: bool = False) -> None:
    """The cross-check tree of the native FMUs, validated with FMPy's vendor-repository check."""
    from fmpy import simulate_fmu
    from fmpy.cross_check.validate_vendor_repo import validate_repo
    from fmpy.util import write_csv
    shutil.rmtree(root, ignore_errors=True)
    for spec in models:
        folder = cross_check_folder(root, spec.name)
        folder.mkdir(parents=True)
        fmu = folder / f"{spec.name}.fmu"
        shutil.copyfile(fmu_dir / f"{spec.name}.fmu", fmu)
        stop, interval = CROSS_CHECK_RUNS.get(spec.name, CONTROLLER_RUN)
        inputs = cross_check_inputs(spec.name, fmu_dir)
        if inputs is not None:
            write_csv(str(folder / f"{spec.name}_in.csv"), inputs)
        (folder / f"{spec.name}_ref.opt").write_text(
            f"StartTime, 0.0\nStopTime, {stop!r}\nStepSize, {interval!r}\nRelTol, 1e-06\n")
        outputs = [v.name for v in spec.of("output")]
        result = simulate_fmu(str(fmu), stop_time=stop, step_size=interval, output_interval=interval,
                              input=inputs, output=outputs)
        write_csv(str(folder / f"{spec.name}_ref.csv"), result)
        (folder / "ReadMe.md").write_text(
            f"# {spec.name}\n\n{spec.description}.\n\nNative FMI 2.0 co-simulation FMU of hydroservo {version()} "
            f"(C, linux64 and win64 binaries, sources). `{spec.name}_ref.csv` is FMPy's simulation of the FMU "
            f"from {'`' + spec.name + '_in.csv`' if inputs is not None else 'its defaults'} with the options of "
            f"`{spec.name}_ref.opt` (communication step = output interval = StepSize); every output is "
            "recorded.\n")
    fmus, _, problems = validate_repo(str(root))
    if problems or fmus != len(models):
        raise SystemExit(f"{root} fails FMPy's cross-check validation:\n  " + "\n  ".join(problems))
    if not quiet:
        print(f"built {root.relative_to(ROOT) if root.is_relative_to(ROOT) else root}: {fmus} FMUs, valid")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--force", action="store_true", help="rebuild even if the sources did not change")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (default build/)")
    args = parser.parse_args(argv)
    try:
        build(args.out, force=args.force)
    except (RuntimeError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
