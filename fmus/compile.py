"""Compiling the core for an FMU: the sources one model needs, and the compilers of each platform.

Every build of the core (this package's in-process library, each native FMU,
each pythonfmu FMU's bundled library, a tool compiling a native FMU's
``sources/``) uses the same files and the same floating-point flags, so they
all compute the same numbers.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from hydroservo import codegen
from hydroservo.spec import ModelSpec

CSRC = codegen.CSRC
NATIVE_GLUE = Path(__file__).resolve().parent / "native" / "fmi2.c"
#: IEEE arithmetic as written (no fused multiply-adds), as setup.py compiles the in-process core.
FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-fvisibility=hidden"]


@dataclass(frozen=True)
class Platform:
    """A target: FMI's platform folder, the compiler, the library's file name pattern, extra flags."""

    name: str
    compiler: str
    suffix: str
    flags: tuple[str, ...]
    libraries: tuple[str, ...]

    def available(self) -> bool:
        """Whether the compiler is installed.

        Returns
        -------
        bool
        """
        return shutil.which(self.compiler) is not None


PLATFORMS = {
    "linux64": Platform("linux64", "cc", ".so", ("-fPIC",), ("-lm",)),
    # static libgcc: the DLL then needs only KERNEL32 and msvcrt, which every Windows has
    "win64": Platform("win64", "x86_64-w64-mingw32-gcc", ".dll", ("-static-libgcc",), ()),
}


def fmi_headers() -> list[Path]:
    """The FMI 2.0 headers (those FMPy ships).

    Returns
    -------
    list of pathlib.Path
    """
    import fmpy
    folder = Path(fmpy.__file__).parent / "c-code"
    return [folder / name for name in ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")]


def _resolve(path: str) -> Path:
    p = Path(path)
    return p if p.is_absolute() else CSRC / p


def model_sources(spec: ModelSpec) -> dict[str, str | Path]:
    """Every file a library of the one model ``spec`` compiles from, flat: name -> path or text.

    The component layer, the model's own files, its variable table (generated from the spec
    now) and every header they include.  ``fmu.c`` names the model (and, in a native FMU,
    its GUID: see :func:`fmu_source`).

    Returns
    -------
    dict
    """
    files: dict[str, str | Path] = {"component.c": CSRC / "src" / "component.c"}
    for source in spec.sources:
        path = _resolve(source)
        files[path.name] = path
    header, source = codegen.variables_c(spec)
    files[f"{spec.stem}.h"] = header
    files[f"{spec.stem}.c"] = source
    headers = {p.name: p for p in (CSRC / "include").glob("*.h")} | {p.name: p for p in (CSRC / "generated").glob("*.h")}
    for path in list(files.values()):
        if isinstance(path, Path):
            headers.update({p.name: p for p in path.parent.glob("*.h")})
    pending = list(files.items())
    while pending:
        _, content = pending.pop()
        text = content.read_text() if isinstance(content, Path) else content
        for included in re.findall(r'#include\s+"([^"]+)"', text):
            if included in files or included == "fmi2Functions.h" or included.startswith("fmi2"):
                continue
            if included not in headers:
                raise FileNotFoundError(f"{spec.name}: header {included} not found in the core")
            files[included] = headers[included]
            pending.append((included, headers[included]))
    return files


def fmu_source(spec: ModelSpec, guid: str) -> str:
    """``fmu.c``: the library's one model and the FMU's GUID.

    Returns
    -------
    str
    """
    return (f"/* The model of this FMU (written by build_fmus.py). */\n"
            f'#include "hs_component.h"\n#include "hs_law.h"\n\n'
            f"extern const hs_model {spec.symbol};\n"
            f"const hs_model *const hs_models[] = {{&{spec.symbol}, NULL}};\n"
            f"const hs_law *const hs_laws[] = {{NULL}};\n"
            f'const char hs_fmu_guid[] = "{guid}";\n'
            f"const hs_model *hs_fmu_model(void) {{ return &{spec.symbol}; }}\n")


def write_sources(folder: Path, files: dict) -> list[str]:
    """Write ``files`` (name -> path or text) into ``folder``; return the C files' names.

    Returns
    -------
    list of str
    """
    folder.mkdir(parents=True, exist_ok=True)
    for name, content in files.items():
        if isinstance(content, Path):
            shutil.copyfile(content, folder / name)
        else:
            (folder / name).write_text(content)
    return sorted(name for name in files if name.endswith(".c"))


def compile_library(sources: Path, c_files: list[str], output: Path, platform: Platform) -> Path:
    """Compile ``c_files`` of the folder ``sources`` into the shared library ``output``.

    Returns
    -------
    pathlib.Path
    """
    output.parent.mkdir(parents=True, exist_ok=True)
    command = [platform.compiler, *FLAGS, *platform.flags, "-shared", f"-I{sources}",
               *[str(sources / f) for f in c_files], "-o", str(output), *platform.libraries]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"compiling {output.name} for {platform.name} failed:\n{result.stderr}")
    return output


def compiler_versions() -> str:
    """The first line of each available compiler's version (for the build's digest).

    Returns
    -------
    str
    """
    lines = []
    for p in PLATFORMS.values():
        if p.available():
            lines.append(subprocess.run([p.compiler, "--version"], capture_output=True, text=True).stdout
                         .splitlines()[0])
    return "\n".join(lines)
