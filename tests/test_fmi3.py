"""The FMI 3.0 co-simulation set (build/fmus-fmi3): valid, complete, run by fmusim and by our master mixed with
the FMI 2 set, trajectories equal to the FMI 2 set's to the bit, and every misuse refused by name."""
import ctypes
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

import native_hosts
from cosim.master import CoSimulation
from cosim.participant import FmuParticipant
from fmus import specs

FMU_NAMES = [s.name for s in specs()]
H = 1e-3


@pytest.fixture(scope="module")
def fmi3_dir(built) -> Path:
    return built["fmi3"]


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_fmi3_fmu_validates_and_carries_binaries_sources_and_documentation(fmi3_dir, tmp_path, name):
    fmu = fmi3_dir / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    native = read_model_description(str(fmi3_dir.parent / "fmus-native" / f"{name}.fmu"))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None
    assert (md.modelExchange is not None) == (name == "Plant") == (native.modelExchange is not None)
    assert md.guid == native.guid  # the instantiation token is the FMI 2 set's GUID
    # the same variables, value references, units, ranges and starts as the FMI 2 set, then time, then (Model
    # Exchange) the event indicators as variables
    theirs = {v.name: v for v in native.modelVariables}
    n = len(native.modelVariables)
    ours = [v for v in md.modelVariables if v.valueReference < n]
    indicators = [v for v in md.modelVariables if v.valueReference > n]
    assert [v.valueReference for v in indicators] == list(range(n + 1, n + 1 + native.numberOfEventIndicators))
    assert len(md.eventIndicators) == native.numberOfEventIndicators
    assert [v.name for v in ours] == [v.name for v in native.modelVariables]
    for v in ours:
        w = theirs[v.name]
        assert (v.valueReference, v.causality, v.unit, v.min, v.max, v.start) == \
            (w.valueReference, w.causality, w.unit, w.min, w.max, w.start), v.name
        assert v.type == {"Real": "Float64", "Integer": "Int32"}.get(w.type, w.type)
    time = next(v for v in md.modelVariables if v.causality == "independent")
    assert (time.name, time.valueReference, time.unit) == ("time", len(ours), "s")
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
        assert {f"binaries/x86_64-linux/{name}.so", f"binaries/x86_64-windows/{name}.dll",
                "sources/buildDescription.xml", "sources/fmi3.c", "documentation/index.html"} <= names
        assert "FMI 3.0 co-simulation FMU" in zf.read("documentation/index.html").decode()
        zf.extract(f"binaries/x86_64-linux/{name}.so", tmp_path)
    exported = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries" / "x86_64-linux" /
                                                                   f"{name}.so")],
                              capture_output=True, text=True, check=True).stdout.split()
    functions = [s for s in exported[2::3]]
    assert functions and all(f.startswith("fmi3") for f in functions), functions
    assert "fmi3DoStep" in functions and "fmi3InstantiateModelExchange" in functions


def test_fmi3_sources_build_from_their_build_description(fmi3_dir, tmp_path):
    """A tool that compiles the FMU itself takes the files and definitions buildDescription.xml lists."""
    from xml.etree.ElementTree import fromstring
    with zipfile.ZipFile(fmi3_dir / "Reference.fmu") as zf:
        zf.extractall(tmp_path)
    root = fromstring((tmp_path / "sources" / "buildDescription.xml").read_bytes())
    files = [f.get("name") for f in root.iter("SourceFile")]
    definitions = [f"-D{d.get('name')}" for d in root.iter("PreprocessorDefinition")]
    library = tmp_path / "rebuilt.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-O2", "-I.", *definitions, *files, "-o", str(library), "-lm"],
                   cwd=tmp_path / "sources", check=True, timeout=120)
    lib = ctypes.CDLL(str(library))
    assert lib.fmi3GetVersion is not None
    lib.fmi3GetVersion.restype = ctypes.c_char_p
    assert lib.fmi3GetVersion() == b"3.0"


def _fmusim(fmu: Path, out: Path, input_file: Path | None, stop: float) -> bytes:
    command = [str(native_hosts.fmusim()), "--interface-type", "cs", "--output-interval", repr(H), "--stop-time",
               repr(stop), "--output-file", str(out)]
    if input_file is not None:
        command += ["--input-file", str(input_file)]
    result = subprocess.run(command + [str(fmu)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    return out.read_bytes()


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmusim_runs_every_fmi3_fmu_to_the_bit_of_the_fmi2_one(fmi3_dir, native_dir, tmp_path, name):
    from test_native import _inputs_file
    md = read_model_description(str(native_dir / f"{name}.fmu"))
    input_file, stop = _inputs_file(name, tmp_path, md)
    ours = _fmusim(fmi3_dir / f"{name}.fmu", tmp_path / "fmi3.csv", input_file, stop)
    theirs = _fmusim(native_dir / f"{name}.fmu", tmp_path / "fmi2.csv", input_file, stop)
    assert ours == theirs
    table = np.genfromtxt(tmp_path / "fmi3.csv", delimiter=",", names=True)
    assert len(table) == int(round(stop / H)) + 1
    assert max(np.ptp(table[n]) for n in table.dtype.names[1:]) > 0  # the outputs move


@pytest.mark.parametrize("controller", ["PI", "BS2OF"])
def test_our_master_mixes_fmi2_and_fmi3_fmus_in_one_loop_to_the_bit(fmi3_dir, native_dir, controller):
    from hydrostudies.scenarios import REFERENCES
    parameters = {"Reference": dict(REFERENCES["sine"]), controller: {"T_s": H}, "Plant": {"sensors": "modelled"}}

    def run(kinds):
        folders = {2: native_dir, 3: fmi3_dir}
        participants = [FmuParticipant(name, folders[kind] / f"{name}.fmu", parameters[name])
                        for name, kind in zip(("Reference", controller, "Plant"), kinds)]
        return CoSimulation(participants, H).run(1.5)
    all_fmi2 = run((2, 2, 2))
    assert np.ptp(all_fmi2["y"]) > 1e-3
    for kinds in ((3, 3, 3), (3, 2, 3), (2, 3, 2)):
        mixed = run(kinds)
        assert mixed.names() == all_fmi2.names()
        assert np.array_equal(mixed.data, all_fmi2.data), kinds


class _Instance:
    """An FMI 3 instance through fmpy, its messages kept."""

    def __init__(self, fmu_dir: Path, name: str, tmp_path: Path, token: str | None = None):
        with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as zf:
            zf.extractall(tmp_path / name)
        self.md = read_model_description(str(fmu_dir / f"{name}.fmu"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []
        self.fmu = FMU3Slave(guid=token or self.md.guid, unzipDirectory=str(tmp_path / name),
                             modelIdentifier=name, instanceName="unit")
        self.fmu.instantiate(logMessage=lambda env, status, category, message: self.messages.append(
            (status, message.decode())))
        lib = self.fmu.dll
        self.lib = lib

    def call(self, function: str, *args) -> int:
        f = getattr(self.lib, function)
        f.restype = ctypes.c_int
        return f(self.fmu.component, *args)

    def last(self) -> str:
        return self.messages[-1][1] if self.messages else ""


def _array(ctype, values):
    return (ctype * len(values))(*values)


def test_fmi3_misuse_is_refused_by_name_and_the_state_round_trips(fmi3_dir, tmp_path):
    plant = _Instance(fmi3_dir, "Plant", tmp_path)
    vr = plant.vr
    u32, f64, i64, i32 = ctypes.c_uint32, ctypes.c_double, ctypes.c_int64, ctypes.c_int32
    # values and value references must pair up
    assert plant.call("fmi3SetFloat64", _array(u32, [vr["M"]]), 1, _array(f64, [1.0, 2.0]), 2) == 3
    assert "fmi3SetFloat64 refused: 2 values for 1 value references" in plant.last()
    # a non-physical parameter is named, with FMI 3's name of the call
    assert plant.call("fmi3SetFloat64", _array(u32, [vr["M"]]), 1, _array(f64, [math.nan]), 1) == 3
    assert "M" in plant.last() and "fmi2" not in plant.last()
    plant.call("fmi3Reset")
    # an Enumeration is an Int64, not an Int32
    assert plant.call("fmi3SetInt32", _array(u32, [vr["hydraulics"]]), 1, _array(i32, [1]), 1) == 3
    assert "hydraulics" in plant.last() and "Enumeration" in plant.last()
    assert plant.call("fmi3SetInt64", _array(u32, [vr["hydraulics"]]), 1, _array(i64, [2 ** 40]), 1) == 3
    assert "hydraulics = 1099511627776 is none of its items" in plant.last()
    assert plant.call("fmi3SetInt64", _array(u32, [vr["hydraulics"]]), 1, _array(i64, [1]), 1) == 0
    got = (i64 * 1)()
    assert plant.call("fmi3GetInt64", _array(u32, [vr["hydraulics"]]), 1, got, 1) == 0 and got[0] == 1
    # types no model has, and what this FMU does not do
    assert plant.call("fmi3SetBoolean", _array(u32, [0]), 1, (ctypes.c_bool * 1)(True), 1) == 3
    assert "Plant has no Boolean variables" in plant.last()
    assert plant.call("fmi3EnterEventMode") == 3 and "hasEventMode is false" in plant.last()
    # time is the independent variable: read-only, where the next step starts
    time = vr["time"]
    assert plant.call("fmi3SetFloat64", _array(u32, [time]), 1, _array(f64, [1.0]), 1) == 3
    assert "time" in plant.last() and "independent" in plant.last()
    assert plant.call("fmi3EnterInitializationMode", ctypes.c_bool(False), f64(0.0), f64(0.5), ctypes.c_bool(False),
                      f64(0.0)) == 0
    assert plant.call("fmi3ExitInitializationMode") == 0
    flags, last = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()], f64()
    out = (f64 * 2)()

    def step(t):
        assert plant.call("fmi3SetFloat64", _array(u32, [vr["i_v"]]), 1, _array(f64, [2e-3]), 1) == 0
        assert plant.call("fmi3DoStep", f64(t), f64(H), ctypes.c_bool(True), *[ctypes.byref(f) for f in flags],
                          ctypes.byref(last)) == 0
        assert last.value == pytest.approx(t + H, abs=1e-15) and not any(f.value for f in flags)
        assert plant.call("fmi3GetFloat64", _array(u32, [vr["y"], time]), 2, out, 2) == 0
        return out[0], out[1]
    step(0.5)
    # the state, serialised and back, gives the same next step
    state = ctypes.c_void_p()
    assert plant.call("fmi3GetFMUState", ctypes.byref(state)) == 0
    size = ctypes.c_size_t()
    assert plant.call("fmi3SerializedFMUStateSize", state, ctypes.byref(size)) == 0
    data = (ctypes.c_uint8 * size.value)()
    assert plant.call("fmi3SerializeFMUState", state, data, size) == 0
    first = step(0.5 + H)
    assert first[1] == pytest.approx(0.5 + 2 * H)
    restored = ctypes.c_void_p()
    assert plant.call("fmi3DeserializeFMUState", data, size, ctypes.byref(restored)) == 0
    assert plant.call("fmi3SetFMUState", restored) == 0
    assert step(0.5 + H) == first
    data[40] ^= 0xFF
    garbled = ctypes.c_void_p()
    assert plant.call("fmi3DeserializeFMUState", data, size, ctypes.byref(garbled)) == 3
    assert plant.call("fmi3SetFMUState", ctypes.c_void_p(ctypes.addressof(data))) == 3
    assert "not an FMU state of Plant" in plant.last()
    for s in (state, restored):
        assert plant.call("fmi3FreeFMUState", ctypes.byref(s)) == 0
    plant.fmu.freeInstance()


def test_an_fmi3_fmu_with_a_foreign_token_is_not_instantiated(fmi3_dir, tmp_path):
    with pytest.raises(Exception, match="Failed to instantiate"):
        _Instance(fmi3_dir, "BS2", tmp_path, token="{00000000-0000-0000-0000-000000000000}")


def test_the_win64_binary_under_wine_runs_as_the_fmi2_one_does(fmi3_dir, native_dir, tmp_path):
    """x86_64-windows: the FMI 3 DLL in a native FMI 3 host under wine64, to the bit of the FMI 2 DLL in the FMI 2
    host (the same core, the same C library), and to 1e-9 of linux (mingw-w64's libm differs in last bits)."""
    md = read_model_description(str(fmi3_dir / "Plant.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = (md.guid, 500, H, vr["i_v"], 1e-3, 2.0, [vr["y"], vr["p_L"], vr["p_A"], vr["x_v"]])
    with zipfile.ZipFile(fmi3_dir / "Plant.fmu") as zf:
        zf.extractall(tmp_path / "fmi3")
    with zipfile.ZipFile(native_dir / "Plant.fmu") as zf:
        zf.extractall(tmp_path / "fmi2")
    binaries = tmp_path / "fmi3" / "binaries"
    windows = native_hosts.run_host("win64", tmp_path, binaries / "x86_64-windows" / "Plant.dll", *args, fmi_version=3)
    linux = native_hosts.run_host("linux64", tmp_path, binaries / "x86_64-linux" / "Plant.so", *args, fmi_version=3)
    windows2 = native_hosts.run_host("win64", tmp_path, tmp_path / "fmi2" / "binaries" / "win64" / "Plant.dll", *args)
    assert windows.shape == (501, 5) and np.ptp(windows[:, 1]) > 1e-4
    assert np.array_equal(windows, windows2)
    np.testing.assert_allclose(windows, linux, rtol=1e-9, atol=0.0)
