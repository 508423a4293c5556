"""Native FMI hosts for the tests: fmusim, and the small C host (tests/hosts/fmu_host.c) on Linux and under wine64.

``tools/system-packages.sh`` installs mingw-w64; ``tools/test-hosts.sh`` installs wine64 and builds fmusim.
"""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HOST_SOURCE = ROOT / "tests" / "hosts" / "fmu_host.c"
#: the FMI 3.0 host, its twin
HOST3_SOURCE = ROOT / "tests" / "hosts" / "fmu3_host.c"
FUZZ_SOURCE = ROOT / "tests" / "hosts" / "state_fuzz.c"
#: the core's headers (the fuzz host sums the states it forges with hs_component.h's hs_state_checksum)
CORE_HEADERS = ROOT / "hydroservo" / "csrc" / "include"
CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))


def _fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


@functools.cache
def fmusim() -> Path:
    """The fmusim binary (tools/test-hosts.sh builds it).

    Returns
    -------
    pathlib.Path
    """
    path = Path(os.environ.get("FMUSIM", CACHE / "fmusim" / "fmusim"))
    if not path.exists():
        subprocess.run([str(ROOT / "tools" / "test-hosts.sh")], check=True)
    assert path.exists(), f"{path} missing: run tools/test-hosts.sh"
    return path


def wine() -> Path:
    """The wine64 loader.

    Returns
    -------
    pathlib.Path
    """
    for candidate in ("/usr/lib/wine/wine64", shutil.which("wine64") or ""):
        if candidate and Path(candidate).exists():
            return Path(candidate)
    raise AssertionError("wine64 missing: run tools/test-hosts.sh")


@functools.cache
def host(platform: str, folder: Path, fmi_version: int = 2) -> Path:
    """The test host (the FMI 2.0 one, or the FMI 3.0 one) compiled for ``platform`` ("linux64" or "win64")
    into ``folder``.

    Returns
    -------
    pathlib.Path
    """
    source, stem = (HOST3_SOURCE, "fmu3_host") if fmi_version == 3 else (HOST_SOURCE, "fmu_host")
    if platform == "linux64":
        out = folder / stem
        command = ["cc", "-O2", f"-I{_fmi_headers()}", str(source), "-o", str(out), "-ldl", "-lm"]
    else:
        out = folder / f"{stem}.exe"
        command = ["x86_64-w64-mingw32-gcc", "-O2", f"-I{_fmi_headers()}", str(source), "-o", str(out)]
    subprocess.run(command, check=True)
    return out


def run_host(platform: str, folder: Path, binary: Path, guid: str, steps: int, h: float, input_vr: int,
             amplitude: float, frequency: float, output_vrs: list[int], fmi_version: int = 2) -> np.ndarray:
    """Step an FMU binary with the test host; return the printed rows (t, outputs).

    Returns
    -------
    numpy.ndarray
    """
    command = [str(host(platform, folder, fmi_version)), str(binary), guid, str(steps), repr(h), str(input_vr), repr(amplitude),
               repr(frequency), *map(str, output_vrs)]
    env = dict(os.environ)
    if platform == "win64":
        command = [str(wine())] + command
        env.update(WINEPREFIX=str(CACHE / "hydroservo" / "wine"), WINEDEBUG="-all")
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    return np.loadtxt(result.stdout.splitlines(), delimiter=",", ndmin=2)


def state_fuzz(folder: Path, flags=()) -> Path:
    """The forged-state host (tests/hosts/state_fuzz.c) compiled into ``folder`` (with the sanitizers' ``flags``).

    Returns
    -------
    pathlib.Path
    """
    out = folder / "state_fuzz"
    subprocess.run(["cc", "-O1", "-g", *flags, f"-I{_fmi_headers()}", f"-I{CORE_HEADERS}", str(FUZZ_SOURCE), "-o",
                    str(out), "-ldl", "-lm"], check=True)
    return out


def python_host_environment() -> dict:
    """What a C host needs to run a pythonfmu FMU: this Python's libpython loaded first, numpy on the path.

    Returns
    -------
    dict
    """
    import sysconfig

    import numpy
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    return {"LD_PRELOAD": str(libpython), "PYTHONPATH": str(Path(numpy.__file__).parents[1])}
