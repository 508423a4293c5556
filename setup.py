"""Build of the two compiled parts: the core of hydroservo (every model of fmus/) and the stepper of cosim
(its loop and its CSV formatter).

Both are plain C libraries, loaded with ctypes; they link no libpython, so one build
serves every Python version.  The core's sources are those :func:`hydroservo.sources.model_sources`
lists for every model, with the variable tables written now from the declarations
(:mod:`hydroservo.tables`); the FMU build compiles the same files with the same flags.
"""
import os
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))  # the declarations and the source lists, importable without the package installed

import fmus  # noqa: E402
from cosim import shortest  # noqa: E402
from fmus import build as fmu_build  # noqa: E402
from hydroservo import sources  # noqa: E402

FOLDER = Path("build") / "core-sources"
#: The stepper's generated header (the CSV formatter's power-of-five tables, cosim/shortest.py).
STEPPER_FOLDER = Path("build") / "stepper-sources"


def core_sources() -> list[str]:
    """Write the core's sources into one folder (the generated tables with them); return the C files."""
    specs = fmus.specs()
    files = sources.model_sources(specs, laws=sources.laws_of(specs), digests=True)
    return [str(FOLDER / name) for name in sources.write_sources(ROOT / FOLDER, files)]


class BuildExtensions(build_ext):
    """The core compiled as the FMU build compiles a library of the core (a pythonfmu FMU's): its command, its
    flags, and its store of objects (build/.objects), where the build then finds every model's linux64 objects
    (:func:`hydroservo.sources.compile_library`); the stepper as setuptools compiles an extension."""

    def build_extension(self, ext):
        if ext.name != "hydroservo._core":
            return super().build_extension(ext)
        linux = sources.PLATFORMS["linux64"]
        output = Path(self.get_ext_fullpath(ext.name)).resolve()
        sources.compile_library(ROOT / FOLDER, [Path(s).name for s in ext.sources], output, linux,
                                sources.LIBRARY + fmu_build.platform_flags(linux), ROOT / "build" / fmu_build.OBJECTS,
                                jobs=os.cpu_count() or 1)


core = Extension("hydroservo._core", sources=core_sources())
shortest.write(ROOT / STEPPER_FOLDER / "cs_pow5.h")
stepper = Extension(
    "cosim._stepper",
    sources=[str(Path("cosim") / "stepper.c"), str(Path("cosim") / "format.c")],
    include_dirs=[str(STEPPER_FOLDER)],
    extra_compile_args=list(sources.FLAGS),
)

# the core's files compile in parallel, one compiler per CPU
setup(ext_modules=[core, stepper], cmdclass={"build_ext": BuildExtensions})
