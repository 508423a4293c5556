"""The builds of the four FMU sets, from the models' folders and the core, and their validation.

For every model (:func:`fmus.specs`: the Plant, the Reference, every registered controller):

* ``<out>/fmus-native/<Model>.fmu``: a native FMI 2.0 co-simulation FMU: the files of
  :func:`hydroservo.sources.model_sources` for this one model with the FMI glue
  (``native/fmi2.c``) in ``sources/``, listed in ``<SourceFiles>``, compiled for linux64 (the
  system C compiler) and win64 (mingw-w64, where installed).  No Python anywhere;
* ``<out>/fmus/<Model>.fmu``: the pythonfmu FMU: pythonfmu's Python glue (``python/slave.py``)
  over the same core library, compiled for both platforms and bundled under a package name
  that is a digest of the bundle's bytes (``hydroservo_<model>_<digest>``), so that FMUs of any
  kind and of different builds can share one Python process.  Its binary is the status shim
  (``python/status_shim.c``) in front of pythonfmu's export library, so that bad input is
  answered with fmi2Error.

Every set has the same variables (one generator, :mod:`.model_description`).  Every FMU must
pass ``fmpy.validation.validate_fmu`` with zero problems, or the build fails.

Builds are per model and content-addressed: a model's FMUs are rebuilt when the digest of the
bytes they are made from changes (its sources, the glue, its modelDescription, the compilers
and pythonfmu), under names relative to their folders.  A change in one controller's C file
rebuilds that controller's FMUs only, and a moved checkout rebuilds nothing.  The FMUs are
reproducible: the same sources give byte-identical files (fixed zip times and order).
"""
from __future__ import annotations

import json
import shutil
import os
import tempfile
import threading
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path

from hydroservo import sources
from hydroservo.spec import ModelSpec

from . import documentation
from . import model_description as md

HERE = Path(__file__).resolve().parent
NATIVE_GLUE = HERE / "native" / "fmi2.c"
FMI3_GLUE = HERE / "native" / "fmi3.c"
#: what both glues share: the FMU states
STATE_GLUE = HERE / "native" / "hs_fmu_state.h"
#: the FMI 2 glue's and the status shim's message to the host before there is an instance
LOG_GLUE = HERE / "native" / "hs_fmi2_log.h"
SHIM = HERE / "python" / "status_shim.c"
PYTHON_GLUE = HERE / "python" / "slave.py"
BINDING = sources.HERE / "core.py"
INNER = {"linux64": "pythonfmu-export.so", "win64": "pythonfmu-export.dll"}
_BUILDER = threading.Lock()
#: The folders of a build, by kind of FMU.
SETS = {"python": "fmus", "native": "fmus-native", "fmi3": "fmus-fmi3", "clocked": "fmus-fmi3-clocked"}
#: FMI 3's platform folders (FMI 2's are linux64 and win64)
FMI3_PLATFORMS = {"linux64": "x86_64-linux", "win64": "x86_64-windows"}
#: Every file of a built FMU carries this time: the same sources, the same bytes.
ZIP_TIME = (1980, 1, 1, 0, 0, 0)
STAMP = ".source-digest"
#: The store of compiled objects in a build's folder, and how much of it is kept (a whole build: about 20 MB).
OBJECTS = ".objects"
OBJECTS_KEPT = 200 * 2 ** 20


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


def pythonfmu_version() -> str:
    """The version of pythonfmu, whose export library the pythonfmu FMUs carry.

    Returns
    -------
    str
    """
    import pythonfmu
    return pythonfmu.__version__


def fmi_headers(fmi_version: int = 2) -> list[Path]:
    """The FMI 2.0 or 3.0 headers (those FMPy ships).

    Returns
    -------
    list of pathlib.Path
    """
    import fmpy
    folder = Path(fmpy.__file__).parent / "c-code"
    names = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
             3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}[fmi_version]
    return [folder / name for name in names]


@dataclass(frozen=True)
class Variant:
    """How a set is compiled: the release build, or one with the sanitizers for the tests (linux64 only)."""

    name: str
    flags: tuple[str, ...] = ()
    platforms: tuple[str, ...] | None = None

    def key(self, flags: tuple[str, ...] = ()) -> str:
        """What a digest holds of the variant, after ``flags``: its flags, and its platforms where it is built
        for some only (so that a set built for linux64 alone is never taken for one built for all)."""
        return " ".join(flags + self.flags) + ("" if self.platforms is None else f" [{' '.join(self.platforms)}]")


RELEASE = Variant("release")
#: AddressSanitizer and UndefinedBehaviorSanitizer, every finding fatal (tools/sanitizers.sh)
SANITIZED = Variant("sanitized", ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                                  "-fno-omit-frame-pointer", "-g", "-O1"), ("linux64",))


def _platforms(variant: Variant) -> list[sources.Platform]:
    return [p for p in sources.platforms() if variant.platforms is None or p.name in variant.platforms]


def platform_flags(p: sources.Platform, variant: Variant = RELEASE) -> tuple[str, ...]:
    """The flags every library of ``variant`` for ``p`` is compiled and linked with here (setup.py's core too).

    Returns
    -------
    tuple of str
    """
    # a PE file carries a link time, and an image base hashed from its path, unless told not to: without them
    # the DLL is the same bytes every build.  An ELF library binds its own calls to itself (-Bsymbolic): a
    # library of another build loaded with RTLD_GLOBAL never stands in for one of its functions
    own = ("-Wl,--no-insert-timestamp", "-Wl,--disable-auto-image-base") if p.name == "win64" else ("-Wl,-Bsymbolic",)
    return own + variant.flags


#: A native FMU's binary exports its fmi2 functions only: the core's stay inside it (hs_component.h).
NATIVE_FLAGS = sources.FMU


# -- one FMU of each kind ------------------------------------------------------------------------

def documentation_page(spec: ModelSpec, kind: str) -> bytes:
    """``documentation/index.html`` of the FMU of ``spec`` in the set ``kind``.

    Returns
    -------
    bytes
    """
    plant = next((s for s in spec.sources if s.name == "plant.c"), None)
    work = sources.core_constant("WORK_BUDGET_MAX", plant) if plant is not None else 0
    notes = documentation.notes_of(spec, sources.core_constant("HS_SAMPLE_BUDGET"), work)
    return documentation.index_html(spec, version(), kind, notes).encode()


def native_files(spec: ModelSpec) -> tuple[dict, bytes, list[str]]:
    """What the native FMU of ``spec`` is made of: its sources, its modelDescription, its C files.

    Returns
    -------
    files : dict
        ``sources/`` of the FMU: name -> path or text.
    description : bytes
        Its modelDescription.xml.
    c_files : list of str
    """
    files = sources.model_sources(spec)  # the list of models is written once the GUID is known
    files["fmi2.c"] = NATIVE_GLUE
    files[STATE_GLUE.name] = STATE_GLUE
    files[LOG_GLUE.name] = LOG_GLUE
    for header in fmi_headers():
        files[header.name] = header
    c_files = sorted(n for n in files if n.endswith(".c"))
    root = md.model_description(spec, version(), f"hydroservo {version()} (native core)", False,
                                source_files=c_files, model_exchange=spec.exchange is not None)
    files.update(sources.model_sources(spec, fmu_guid=root.get("guid")))
    return dict(sorted(files.items())), md.to_bytes(root), c_files


def native_digest(spec: ModelSpec, variant: Variant = RELEASE) -> str:
    """The digest of everything the native FMU of ``spec`` is built from.

    Returns
    -------
    str
    """
    files, description, _ = native_files(spec)
    return sources.digest(files, description, documentation_page(spec, "native"), sources.compiler_versions(),
                          variant.key(NATIVE_FLAGS), "native")


def build_native(spec: ModelSpec, out: Path, work: Path, variant: Variant = RELEASE,
                 objects: Path | None = None) -> Path:
    """The native FMU of ``spec`` in ``out`` (``objects``: the build's compiled objects, shared between models and
    sets: :func:`hydroservo.sources.compile_library`).

    Returns
    -------
    pathlib.Path
    """
    files, description, c_files = native_files(spec)
    folder = work / "native" / spec.name
    sources.write_sources(folder / "sources", files)
    binaries = {}
    for p in _platforms(variant):
        binaries[p.name] = sources.compile_library(folder / "sources", c_files,
                                                   folder / "binaries" / p.name / f"{spec.name}{p.suffix}", p,
                                                   NATIVE_FLAGS + platform_flags(p, variant), objects,
                                                   glue=("fmi2.c",))
    entries = {"modelDescription.xml": description, "documentation/index.html": documentation_page(spec, "native")}
    entries.update({f"binaries/{p}/{path.name}": path.read_bytes() for p, path in binaries.items()})
    entries.update({f"sources/{name}": sources.file_bytes(content) for name, content in files.items()})
    return write_zip(out / f"{spec.name}.fmu", entries)


def sampled(spec: ModelSpec) -> bool:
    """Whether ``spec`` is a sampled model (its first parameter the sample period ``T_s``): the controllers.

    Returns
    -------
    bool
    """
    return bool(spec.variables) and spec.variables[0].name == "T_s"


def fmi3_files(spec: ModelSpec, scheduled: bool = False) -> tuple[dict, bytes, list[str]]:
    """What the FMI 3.0 FMU of ``spec`` is made of: the native FMU's sources with the FMI 3 glue, its
    modelDescription (instantiation token: the FMI 2 set's GUID), its C files.

    Returns
    -------
    files : dict
        ``sources/`` of the FMU, ``buildDescription.xml`` among them: name -> path or text.
    description : bytes
    c_files : list of str
    """
    _, native_description, _ = native_files(spec)
    token = md.guid_of(native_description)
    files = sources.model_sources(spec, fmu_guid=token)
    files["fmi3.c"] = FMI3_GLUE
    files[STATE_GLUE.name] = STATE_GLUE
    for header in fmi_headers(3):
        files[header.name] = header
    c_files = sorted(n for n in files if n.endswith(".c"))
    files["buildDescription.xml"] = md.to_bytes(md.build_description(spec.name, c_files, NATIVE_FLAGS[0][2:].split()
                                                                     )).decode()
    root = md.model_description_fmi3(spec, version(), f"hydroservo {version()} (native core, FMI 3.0)", token,
                                     scheduled=scheduled)
    return dict(sorted(files.items())), md.to_bytes(root), c_files


def fmi3_digest(spec: ModelSpec, variant: Variant = RELEASE, scheduled: bool = False) -> str:
    """The digest of everything the FMI 3.0 FMU of ``spec`` is built from.

    Returns
    -------
    str
    """
    files, description, _ = fmi3_files(spec, scheduled)
    kind = "clocked" if scheduled else "fmi3"
    return sources.digest(files, description, documentation_page(spec, kind), sources.compiler_versions(),
                          variant.key(NATIVE_FLAGS), kind)


def build_fmi3(spec: ModelSpec, out: Path, work: Path, variant: Variant = RELEASE, scheduled: bool = False,
               objects: Path | None = None) -> Path:
    """The FMI 3.0 co-simulation FMU of ``spec`` in ``out`` (binaries x86_64-linux and x86_64-windows); with
    ``scheduled``, the Scheduled Execution FMU of a sampled model instead (the same binary).

    Returns
    -------
    pathlib.Path
    """
    files, description, c_files = fmi3_files(spec, scheduled)
    kind = "clocked" if scheduled else "fmi3"
    folder = work / kind / spec.name
    sources.write_sources(folder / "sources", files)
    entries = {"modelDescription.xml": description, "documentation/index.html": documentation_page(spec, kind)}
    for p in _platforms(variant):
        binary = sources.compile_library(folder / "sources", c_files,
                                         folder / "binaries" / p.name / f"{spec.name}{p.suffix}", p,
                                         NATIVE_FLAGS + platform_flags(p, variant), objects, glue=("fmi3.c",))
        entries[f"binaries/{FMI3_PLATFORMS[p.name]}/{binary.name}"] = binary.read_bytes()
    entries.update({f"sources/{name}": sources.file_bytes(content) for name, content in files.items()})
    return write_zip(out / f"{spec.name}.fmu", entries)


def python_bundle(spec: ModelSpec, variant: Variant = RELEASE) -> tuple[dict, bytes, str]:
    """What the pythonfmu FMU of ``spec`` bundles: the core's sources, the glue, its modelDescription, and the
    bundle's package name, a digest of all that.

    Returns
    -------
    files : dict
        The core library's sources: name -> path or text.
    description : bytes
    package : str
    """
    files = sources.model_sources(spec)
    root = md.model_description(spec, version(), f"hydroservo {version()} (pythonfmu {pythonfmu_version()} over "
                                "the core)", True)
    description = md.to_bytes(root)
    digest = sources.digest(files, description, PYTHON_GLUE.read_bytes(), BINDING.read_bytes(), SHIM.read_bytes(), LOG_GLUE.read_bytes(),
                            documentation_page(spec, "pythonfmu"), sources.compiler_versions(), pythonfmu_version(),
                            variant.key(sources.LIBRARY))
    return files, description, f"hydroservo_{spec.name.lower()}_{digest[:10]}"


def python_digest(spec: ModelSpec, variant: Variant = RELEASE) -> str:
    """The digest of everything the pythonfmu FMU of ``spec`` is built from (its bundle's name holds it).

    Returns
    -------
    str
    """
    return python_bundle(spec, variant)[2]


def build_python(spec: ModelSpec, out: Path, work: Path, variant: Variant = RELEASE,
                 objects: Path | None = None) -> Path:
    """The pythonfmu FMU of ``spec`` in ``out``.

    Returns
    -------
    pathlib.Path
    """
    from pythonfmu.builder import FmuBuilder
    files, description, package = python_bundle(spec, variant)
    build = package.rsplit("_", 1)[1]
    stage = work / "python" / spec.name
    bundle = stage / package
    c_files = sources.write_sources(work / "python-sources" / spec.name, files)
    for p in _platforms(variant):
        library = "hscore.dll" if p.name == "win64" else "libhscore.so"
        sources.compile_library(work / "python-sources" / spec.name, c_files, bundle / p.name / library, p,
                                sources.LIBRARY + platform_flags(p, variant), objects)
    (bundle / "__init__.py").write_text(f'"""The code the {spec.name} FMU runs (build {build})."""\n')
    shutil.copyfile(PYTHON_GLUE, bundle / "slave.py")
    shutil.copyfile(BINDING, bundle / "core.py")
    (bundle / "modelDescription.xml").write_bytes(description)
    script = stage / f"{spec.name}_{build}.py"
    script.write_text(f'"""pythonfmu FMU {spec.name}: the core\'s {spec.name} model (build {build})."""\n'
                      "import ctypes\n\n"
                      f"from {package}.slave import CoreSlave\n\n"
                      "# pythonfmu 0.7's findClass releases this module's dictionary once per fmi2Instantiate (a\n"
                      "# borrowed reference from PyModule_GetDict); it runs this file each time, and this gives it back\n"
                      "ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))\n\n\n"
                      f"class {spec.name}(CoreSlave):\n"
                      f'    """{spec.description}"""\n\n'
                      f'    model = "{spec.name}"\n')
    built = stage / "built.fmu"
    import sys
    with _BUILDER:  # pythonfmu's builder imports the script: one at a time, with its folder on the path
        sys.path.insert(0, str(stage))
        try:
            FmuBuilder.build_FMU(script, dest=built, project_files=[bundle], needsExecutionTool=True,
                                 canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        finally:
            sys.path.remove(str(stage))
    guid = md.guid_of(description)
    # the shim's sources beside the model's GUID (shim_guid.c): the shim's object is named by its bytes and flags
    # alone, so that one build compiles it once per platform for every model (windows.h makes it 1 s with mingw)
    shim_sources = work / "shim" / spec.name / "sources"
    shim_sources.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(SHIM, shim_sources / SHIM.name)
    (shim_sources / "shim_guid.c").write_text(shim_guid_source(guid))
    shims = {p.name: sources.compile_library(shim_sources, [SHIM.name, "shim_guid.c"],
                                             work / "shim" / spec.name / p.name / f"shim{p.suffix}", _shim_platform(p),
                                             platform_flags(p, variant), objects)
             for p in _platforms(variant)}
    entries = _patched(built, spec.name, shims)
    entries["documentation/index.html"] = documentation_page(spec, "pythonfmu")
    return write_zip(out / f"{spec.name}.fmu", entries)


def shim_guid_source(guid: str) -> str:
    """The C file that gives the status shim its FMU's GUID.

    Returns
    -------
    str
    """
    return (f"/* The GUID of the FMU whose status shim (status_shim.c) this is: its modelDescription.xml's. */\n"
            f'const char hs_shim_guid[] = "{guid}";\n')


def _shim_platform(p: sources.Platform) -> sources.Platform:
    """The shim's compile: FMI headers from FMPy, dlopen's library on Linux."""
    headers = fmi_headers()[0].parent
    extra = ("-ldl",) if p.name == "linux64" else ()
    return replace(p, flags=p.flags + (f"-I{headers}", f"-I{LOG_GLUE.parent}", f'-DINNER_NAME="{INNER[p.name]}"'),
                   libraries=p.libraries + extra)


def _patched(fmu: Path, model_identifier: str, shims: dict) -> dict:
    """The entries of pythonfmu's FMU with the status shim in front of pythonfmu's library on each platform."""
    ours = {f"binaries/{platform}/{model_identifier}{'.dll' if platform == 'win64' else '.so'}": platform
            for platform in shims}
    entries = {}
    with zipfile.ZipFile(fmu) as src:
        for item in src.infolist():
            if item.is_dir():
                continue
            data = src.read(item.filename)
            platform = ours.get(item.filename)
            if platform is not None:
                entries[f"binaries/{platform}/{INNER[platform]}"] = data
                entries[item.filename] = shims[platform].read_bytes()
            else:
                entries[item.filename] = data
    return entries


def write_zip(path: Path, entries: dict[str, bytes]) -> Path:
    """A zip of ``entries`` (name -> bytes) in name order, every time fixed: the same entries, the same bytes.

    Written beside ``path`` and renamed over it, so no reader sees half an FMU.

    Returns
    -------
    pathlib.Path
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, entries[name])
    tmp.replace(path)
    return path


def validate(fmu: Path) -> None:
    """Raise SystemExit if fmpy's validation finds any problem in ``fmu``."""
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(fmu))
    if problems:
        raise SystemExit(f"{fmu} fails validation:\n  " + "\n  ".join(problems))


# -- every set, incrementally -------------------------------------------------------------------

def build_clocked(spec: ModelSpec, out: Path, work: Path, variant: Variant = RELEASE,
                  objects: Path | None = None) -> Path:
    """The FMI 3.0 Scheduled Execution FMU of the sampled model ``spec``: its sample clock drives it.

    Returns
    -------
    pathlib.Path
    """
    return build_fmi3(spec, out, work, variant, scheduled=True, objects=objects)


def clocked_digest(spec: ModelSpec, variant: Variant = RELEASE) -> str:
    """The digest of everything the Scheduled Execution FMU of ``spec`` is built from.

    Returns
    -------
    str
    """
    return fmi3_digest(spec, variant, scheduled=True)


#: each set: its builder, its digest, which models it has
BUILDERS = {"native": (build_native, native_digest, None), "python": (build_python, python_digest, None),
            "fmi3": (build_fmi3, fmi3_digest, None), "clocked": (build_clocked, clocked_digest, sampled)}


def build(out: Path, force: bool = False, models=None, log=print, variant: Variant = RELEASE, kinds=None,
          objects: Path | None = None) -> dict:
    """Build the FMU sets into ``out``, each model's FMUs only where what they are made from changed.

    Parameters
    ----------
    models : list of ModelSpec, optional
        The models to build (all by default).
    log : callable or None
        Where a line per FMU built goes.
    variant : Variant
        :data:`RELEASE`, or :data:`SANITIZED` for the sanitizers' runs of the tests (in a folder of its own).
    kinds : sequence of str, optional
        The sets to build (:data:`SETS`' keys; all by default).
    objects : pathlib.Path, optional
        The store of compiled objects (``out/.objects`` by default): kept between builds and shared by those
        given the same, so that a change compiles only the files it touched
        (:func:`hydroservo.sources.compile_library`); it keeps what builds used last, up to
        :data:`OBJECTS_KEPT` bytes.  ``force`` compiles every object anew, in a store of its own.

    Returns
    -------
    dict
        ``{"python": folder, "native": folder, "fmi3": folder, "clocked": folder}`` (the last: the sampled
        models' Scheduled Execution FMUs).
    """
    from . import specs as all_specs
    out = Path(out)
    all_models = all_specs() if models is None else None
    models = models or all_models
    folders = {kind: out / name for kind, name in SETS.items()}
    stamp = out / STAMP
    try:
        built = json.loads(stamp.read_text()) if stamp.exists() and not force else {}
    except ValueError:
        built = {}
    jobs = [(kind, s) for kind, (_, _, which) in BUILDERS.items() for s in models
            if (which is None or which(s)) and (kinds is None or kind in kinds)]
    wanted = {f"{kind}/{s.name}": BUILDERS[kind][1](s, variant) for kind, s in jobs}
    if models is all_models:  # a whole build: the FMUs of a model whose folder is gone go with it
        gone = [fmu for kind, folder in folders.items() if kinds is None or kind in kinds
                for fmu in (sorted(folder.glob("*.fmu")) if folder.is_dir() else ()) if f"{kind}/{fmu.stem}" not in wanted]
        for fmu in gone:
            fmu.unlink()
            built.pop(f"{next(k for k, f in folders.items() if f == fmu.parent)}/{fmu.stem}", None)
            if log:
                log(f"removed {fmu}: its model is no longer registered")
        if gone:
            stamp.write_text(json.dumps(dict(sorted(built.items())), indent=1))
    stale = [(kind, s) for kind, s in jobs
             if built.get(f"{kind}/{s.name}") != wanted[f"{kind}/{s.name}"]
             or not (folders[kind] / f"{s.name}.fmu").is_file()]
    if not stale:
        return folders
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        # forced: every object compiled anew, in a store of its own
        objects = work / "objects" if force else out / OBJECTS if objects is None else Path(objects)

        def one(job):
            kind, spec = job
            return BUILDERS[kind][0](spec, folders[kind], work / kind, variant, objects=objects)
        # the compilers run in parallel: a thread waits for each
        with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 1)) as pool:
            fmus = list(pool.map(one, stale))
        for fmu in fmus:
            validate(fmu)
            if log:
                log(f"built {fmu}: valid")
            kind = next(k for k, folder in folders.items() if fmu.parent == folder)
            built[f"{kind}/{fmu.stem}"] = wanted[f"{kind}/{fmu.stem}"]
            stamp.write_text(json.dumps(dict(sorted(built.items())), indent=1))
        sources.prune_objects(objects, OBJECTS_KEPT)
    return folders


