"""Two native Plant binaries loaded with RTLD_GLOBAL, as some hosts load them, each stepped for 1 s.

    python global_load.py FIRST.fmu SECOND.fmu SCRATCH     (an FMU may be the folder it was extracted into)

Prints the position each reached, as JSON: were the second binary's calls bound to the first's core, both
would be the same.
"""
import ctypes
import json
import sys
import zipfile
from pathlib import Path

from fmpy import read_model_description


def run(fmu: Path, folder: Path) -> float:
    if fmu.is_dir():  # an FMU extracted already (its binary rebuilt from its sources, say)
        folder = fmu
    else:
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(folder)
    md = read_model_description(str(folder / "modelDescription.xml"))
    lib = ctypes.CDLL(str(folder / "binaries" / "linux64" / "Plant.so"), mode=ctypes.RTLD_GLOBAL)
    for name in ("fmi2Instantiate",):
        getattr(lib, name).restype = ctypes.c_void_p
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_void_p,
                                    ctypes.c_int, ctypes.c_int]
    c = ctypes.c_void_p(lib.fmi2Instantiate(b"plant", 1, md.guid.encode(), b"", None, 0, 0))
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    lib.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_int,
                                        ctypes.c_double]
    assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert lib.fmi2EnterInitializationMode(c) == 0 and lib.fmi2ExitInitializationMode(c) == 0
    vr = {v.name: v.valueReference for v in md.modelVariables}
    value = (ctypes.c_double * 1)(1e-3)
    assert lib.fmi2SetReal(c, (ctypes.c_uint * 1)(vr["i_v"]), ctypes.c_size_t(1), value) == 0
    for k in range(1000):
        assert lib.fmi2DoStep(c, k * 1e-3, 1e-3, 1) == 0
    out = (ctypes.c_double * 1)()
    assert lib.fmi2GetReal(c, (ctypes.c_uint * 1)(vr["y"]), ctypes.c_size_t(1), out) == 0
    return out[0]


if __name__ == "__main__":
    first, second, scratch = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
    print(json.dumps([run(first, scratch / "first"), run(second, scratch / "second")]))
