"""What a core library is compiled from, how, and what that is worth as a digest.

Every build of the core (the in-process library of ``setup.py``, each native FMU,
each pythonfmu FMU's bundled library, a library built on demand for a model the
installed core does not hold, a tool compiling a native FMU's ``sources/``) uses
the files that :func:`model_sources` lists and the same floating-point flags, so
they all compute the same numbers.

A digest names the bytes a build is made from, under their names relative to
their folders: the same sources give the same digest wherever the checkout lives.
"""
from __future__ import annotations

import functools
import hashlib
import os
import re
import shutil
import struct
import subprocess
import threading
from dataclasses import dataclass
from pathlib import Path

from . import tables
from .spec import ModelSpec

HERE = Path(__file__).resolve().parent
CSRC = HERE / "csrc"
#: The component layer every model's library holds.
COMPONENT = CSRC / "src" / "component.c"
#: Where a model's includes are looked for beyond its own folder.
INCLUDE = (CSRC / "include", CSRC / "src")
#: IEEE arithmetic as written, in every build of the core: no fused multiply-adds, no reassociation (so -O3's
#: vectoriser changes no bit: the comparison's digests are those of -O2).  Nothing reads errno after a math
#: function, so none sets it (-fno-math-errno): sqrt is then one instruction, with the same result.  A call of an
#: undeclared function is an error, not a warning nobody reads (the build shows the compiler's output only when
#: it fails): C99 has no implicit declarations, and one guessed wrong would pass the wrong types.
FLAGS = ("-std=c99", "-O3", "-ffp-contract=off", "-fno-fast-math", "-fno-math-errno",
         "-Werror=implicit-function-declaration")
#: Only the FMI functions are exported from a library built here (hs_* stay inside it).
VISIBILITY = ("-fvisibility=hidden",)
#: A library of the core (the in-process core, a pythonfmu FMU's bundle, one built on demand): its hs_* functions
#: are its interface, exported (hs_component.h; without it the sources build an FMU's binary, hs_* hidden).
LIBRARY = ("-DHS_LIBRARY",)
#: An FMU's binary (the native sets), which exports its FMI functions only.
FMU = ("-DHS_FMU",)


@dataclass(frozen=True)
class Platform:
    """A target: FMI's platform folder, the compiler, the library's file name suffix, extra flags."""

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


def core_constant(name: str, source: Path = CSRC / "include" / "hs_component.h") -> int:
    """An integer constant a C file defines (``HS_SAMPLE_BUDGET`` of the component layer's header, ...): declared
    there once, read here.

    Returns
    -------
    int
    """
    found = re.search(rf"^#define {name} (\d+)", Path(source).read_text(), flags=re.M)
    if found is None:
        raise KeyError(f"{Path(source).name} defines no integer {name}")
    return int(found.group(1))


def platforms() -> list[Platform]:
    """The platforms this machine can compile for (linux64 always; win64 with mingw-w64).

    Returns
    -------
    list of Platform
    """
    return [p for p in PLATFORMS.values() if p.available()]


def _includes(text: str) -> list[str]:
    return re.findall(r'#include\s+"([^"]+)"', text)


def model_sources(specs, laws=(), fmu_guid: str | None = None, digests: bool = False) -> dict[str, str | Path]:
    """Every file a library of the models ``specs`` compiles from, flat: name -> path, or text if generated.

    The component layer, each model's own files, their variable tables and the list of models
    (:mod:`hydroservo.tables`), and every header they include, found beside the file that
    includes it, in the models' folders or in the shared core.

    Parameters
    ----------
    specs : ModelSpec or list of ModelSpec
    laws : list of str
        The generated law functions to list in the library (the in-process core's tests call them).
    fmu_guid : str, optional
        The GUID of the native FMU this library is the binary of (one model).
    digests : bool
        List each model's :func:`model_digest` in the library (the in-process core: a model whose
        sources have changed since is then built anew, :func:`hydroservo.ondemand.library_for`).

    Returns
    -------
    dict
    """
    specs = [specs] if isinstance(specs, ModelSpec) else list(specs)
    if digests:
        return {**model_sources(specs, laws, fmu_guid),
                "models.c": tables.model_list_c(specs, laws, fmu_guid, [model_digest(s) for s in specs])}
    files: dict[str, str | Path] = {"component.c": COMPONENT}
    folders = list(INCLUDE)
    for spec in specs:
        for path in spec.sources:
            if path.name in files and files[path.name] != path:
                raise ValueError(f"{spec.name}: two source files are named {path.name} ({files[path.name]}, {path})")
            files[path.name] = path
            if path.parent not in folders:
                folders.insert(0, path.parent)
    files.update(tables.tables(specs, laws, fmu_guid))
    pending = list(files.items())
    while pending:
        _, content = pending.pop()
        text = content.read_text() if isinstance(content, Path) else content
        for name in _includes(text):
            if name in files or name.startswith("fmi2") or name.startswith("fmi3"):
                continue
            found = next((f / name for f in folders if (f / name).is_file()), None)
            if found is None:
                raise FileNotFoundError(f"header {name} is found neither beside the models' files nor in the core")
            files[name] = found
            pending.append((name, found))
    return dict(sorted(files.items()))


def laws_of(specs) -> list[str]:
    """The generated law functions that the models' sources define (``hs_law_<name>`` in a law's C file).

    Returns
    -------
    list of str
    """
    out = []
    for spec in specs:
        for path in spec.sources:
            out += re.findall(r"^const hs_law hs_law_(\w+) =", path.read_text(), flags=re.M)
    return out


def model_digest(spec: ModelSpec) -> str:
    """The digest of what one model's library is compiled from: its files (not the list of models), the flags
    and the host compiler.

    Returns
    -------
    str
    """
    files = {k: v for k, v in model_sources(spec).items() if k != "models.c"}
    return digest(files, " ".join(FLAGS + LIBRARY), compiler_versions().split("\n")[0])


def file_bytes(content: str | Path) -> bytes:
    """The bytes of one entry of :func:`model_sources`.

    Returns
    -------
    bytes
    """
    return content.read_bytes() if isinstance(content, Path) else content.encode()


def digest(files: dict, *extra: str | bytes) -> str:
    """A digest of ``files`` (name -> path or text) by name and content, and of ``extra``.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    h = hashlib.sha256()
    for name in sorted(files):
        data = file_bytes(files[name])
        h.update(f"{name}\0{len(data)}\0".encode())
        h.update(data)
    for item in extra:
        data = item if isinstance(item, bytes) else item.encode()
        h.update(f"\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def write_sources(folder: Path, files: dict) -> list[str]:
    """Write ``files`` (name -> path or text) into ``folder``; return the C files' names.

    Returns
    -------
    list of str
    """
    folder.mkdir(parents=True, exist_ok=True)
    for name, content in files.items():
        data, path = file_bytes(content), folder / name
        if not (path.is_file() and path.read_bytes() == data):  # unchanged files keep their times
            path.write_bytes(data)
    return sorted(name for name in files if name.endswith(".c"))


def compile_library(sources: Path, c_files: list[str], output: Path, platform: Platform,
                    flags: tuple[str, ...] = (), objects: Path | None = None, glue: tuple[str, ...] = (),
                    jobs: int = 1) -> Path:
    """Compile ``c_files`` of the folder ``sources`` into the shared library ``output``.

    Parameters
    ----------
    objects : pathlib.Path, optional
        A folder of compiled objects to take each file's object from, and to put it in, named by what makes
        it: the compiler, the flags, and the bytes of the file and of every header of the folder it includes
        (:func:`object_key`).  One build of many models and sets compiles the shared files (the component
        layer, the FMI glue) once per platform so.  Without it the files are compiled and linked in one call.
        With it, an FMU's binary (``flags`` with :data:`FMU`) takes a library's object of each file but
        ``glue`` that defines nothing a library exports (:func:`defines_exported`).
    glue : tuple of str
        The files of an FMU's binary that define the FMI functions it exports (no library has them).
    jobs : int
        Compilers run at once (with ``objects``).

    Returns
    -------
    pathlib.Path
    """
    output.parent.mkdir(parents=True, exist_ok=True)
    # compiled in the sources' folder under their bare names: no path of this machine enters the binary
    head = [platform.compiler, *FLAGS, *VISIBILITY, *platform.flags, *flags]
    if objects is None:
        _run(head + ["-shared", "-I.", *c_files, "-o", str(Path(output).resolve()), *platform.libraries], sources,
             output, platform)
        return output
    objects.mkdir(parents=True, exist_ok=True)
    # an FMU's binary takes a library's object of every file that defines nothing a library exports (the
    # models' equations, laws and controllers: all but the component layer and the Plant's bindings).  Such a
    # file compiles to the same instructions either way; only the visibility its references to hs_* carry
    # differs, and the link gives each symbol the most constraining visibility of any declaration of it: the
    # component layer's hidden definitions hide them in the FMU's binary as before.  One build of both sets
    # compiles such a file once per platform so (the Plant's generated equations: 2 s each time).  The command
    # is a library's of the same flags (FMU's one flag in LIBRARY's place), so that the library's build finds it
    library_head = [LIBRARY[0] if f == FMU[0] else f for f in head] if FMU[0] in flags else None

    def one(c_file: str) -> str:
        obj = None
        if library_head is not None and c_file not in glue:
            shared = _object(sources, c_file, library_head, objects, output, platform)
            obj = None if defines_exported(shared.read_bytes()) else shared
        if obj is None:
            obj = _object(sources, c_file, head, objects, output, platform)
        return str(obj.resolve())
    if jobs > 1:
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(max_workers=jobs) as pool:  # a thread waits for each compiler
            compiled = list(pool.map(one, c_files))
    else:
        compiled = [one(c_file) for c_file in c_files]
    _run(head + ["-shared", *compiled, "-o", str(Path(output).resolve()), *platform.libraries], sources, output,
         platform)
    return output


def _object(sources: Path, c_file: str, head: list[str], objects: Path, output: Path, platform: Platform) -> Path:
    """The object of ``c_file`` compiled by ``head``, from the store ``objects`` or compiled into it."""
    obj = objects / f"{object_key(sources, c_file, head)}.o"
    with _COMPILING_LOCK:
        compiling = _COMPILING.setdefault(str(obj), threading.Lock())
    with compiling:  # a thread that wants an object another is compiling waits for it, instead of compiling it too
        if obj.is_file():
            os.utime(obj)  # used: the store keeps what builds use (prune_objects)
            return obj
        part = objects / f"{obj.stem}.{os.getpid()}.{threading.get_ident()}.part"
        _run(head + ["-I.", "-c", c_file, "-o", str(part.resolve())], sources, output, platform)
        os.replace(part, obj)  # whole or absent, whoever compiles the same object beside
        return obj


_COMPILING: dict[str, threading.Lock] = {}
_COMPILING_LOCK = threading.Lock()


def defines_exported(data: bytes) -> bool:
    """Whether an object file (ELF64 or COFF) defines a symbol a library exports: an ELF global of default
    visibility (with -fvisibility=hidden, one declared HS_EXPORT), or a COFF object's export directive (a
    definition marked dllexport).

    Returns
    -------
    bool
    """
    if data[:4] == b"\x7fELF":
        shoff, = struct.unpack_from("<Q", data, 0x28)
        entsize, count = struct.unpack_from("<HH", data, 0x3A)
        for at in range(shoff, shoff + entsize * count, entsize):
            kind, = struct.unpack_from("<I", data, at + 4)
            if kind != 2:  # SHT_SYMTAB
                continue
            offset, size = struct.unpack_from("<QQ", data, at + 0x18)
            step, = struct.unpack_from("<Q", data, at + 0x38)
            for sym in range(offset, offset + size, step):
                info, other, section = struct.unpack_from("<BBH", data, sym + 4)
                if section != 0 and info >> 4 in (1, 2) and other & 3 == 0:  # defined, global or weak, default
                    return True
        return False
    count, = struct.unpack_from("<H", data, 2)
    optional, = struct.unpack_from("<H", data, 16)
    for at in range(20 + optional, 20 + optional + 40 * count, 40):
        if data[at:at + 8].rstrip(b"\0") == b".drectve":
            size, pointer = struct.unpack_from("<II", data, at + 16)
            return b"-export:" in data[pointer:pointer + size].lower()
    return False


def prune_objects(objects: Path, kept: int) -> None:
    """Remove the objects of the store ``objects`` that builds used longest ago, until at most ``kept`` bytes
    are left (an object's time is its last use: :func:`compile_library` touches what it takes)."""
    if not objects.is_dir():
        return
    found = []
    for obj in objects.glob("*.o"):
        try:
            info = obj.stat()
        except FileNotFoundError:  # another build's pruning
            continue
        found.append((info.st_mtime_ns, info.st_size, obj))
    total = sum(size for _, size, _ in found)
    for _, size, obj in sorted(found, key=lambda f: f[0]):
        if total <= kept:
            break
        obj.unlink(missing_ok=True)
        total -= size


def object_key(sources: Path, c_file: str, command: list[str]) -> str:
    """What an object compiled from ``c_file`` of the folder ``sources`` by ``command`` is made of, as a digest:
    the command, the compilers' versions (:func:`compiler_versions`: the system headers come with them), and the
    bytes of the file and of each header of the folder it includes, transitively.

    Returns
    -------
    str
    """
    digest = hashlib.sha256("\0".join([*command, compiler_versions()]).encode())
    seen, todo = set(), [c_file]
    while todo:
        name = todo.pop()
        if name in seen or not (sources / name).is_file():
            continue
        seen.add(name)
        data = (sources / name).read_bytes()
        digest.update(f"\0{name}\0{len(data)}\0".encode() + data)
        todo.extend(_includes(data.decode("utf-8", "replace")))
    return digest.hexdigest()[:32]


def _run(command: list[str], cwd: Path, output: Path, platform: Platform) -> None:
    result = subprocess.run(command, capture_output=True, text=True, cwd=cwd)
    if result.returncode != 0:
        raise RuntimeError(f"compiling {output.name} for {platform.name} failed:\n{result.stderr}")


@functools.cache
def compiler_versions() -> str:
    """The first line of each available compiler's version (for the builds' digests).

    Returns
    -------
    str
    """
    lines = []
    for p in platforms():
        lines.append(subprocess.run([p.compiler, "--version"], capture_output=True, text=True).stdout
                     .splitlines()[0])
    return "\n".join(lines)
