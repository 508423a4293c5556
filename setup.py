"""Build of the two compiled parts: the core of hydroservo and the stepper of cosim.

Both are plain C libraries, loaded with ctypes; they link no libpython, so one build
serves every Python version.  ``hydroservo/native.py`` compiles the same core sources
with the same floating-point flags into the FMUs.
"""
from pathlib import Path

from setuptools import Extension, setup

ROOT = Path(__file__).parent
CSRC = Path("hydroservo") / "csrc"
# IEEE arithmetic as written: no contraction into fused multiply-adds, so that every build of the
# core (this library, the FMUs, a tool compiling the FMU sources) computes the same numbers
FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math"]

core = Extension(
    "hydroservo._core",
    sources=sorted(str(p) for p in (CSRC / "src").glob("*.c")) + sorted(str(p) for p in (CSRC / "generated").glob("*.c")),
    include_dirs=[str(CSRC / "include"), str(CSRC / "generated")],
    depends=sorted(str(p) for p in CSRC.rglob("*.h")),
    extra_compile_args=FLAGS,
    libraries=["m"],
)
stepper = Extension(
    "cosim._stepper",
    sources=[str(Path("cosim") / "stepper.c")],
    extra_compile_args=FLAGS,
)

setup(ext_modules=[core, stepper])
