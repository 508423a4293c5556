"""The hardening of the audit (issue 18), each where it failed before: every call returns, errors name their
FMU and cause, and the output of a run never mixes or goes unmarked.

Most bad input is in the catalogue (tests/test_catalogue.py: long and tiny steps, the stop time, tolerances,
null arrays) and forged states in tests/test_state_fuzz.py; here are the cases that need more than one call.
"""
import ctypes
import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.participant import coerce, enumeration_items
from fmus import specs
from hydroservo.core import CoreError, Instance, library

ROOT = Path(__file__).resolve().parents[1]
COSIM = [sys.executable, "-m", "hydrostudies"]


def slave(fmu: Path, tmp_path: Path, name: str = "x", guid: str | None = None, logger=None):
    md = read_model_description(str(fmu))
    s = FMU2Slave(guid=guid or md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(tmp_path / name)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    if logger is not None:
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        from fmpy import calloc, free
        from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        s.instantiate(callbacks=callbacks)
    else:
        s.instantiate()
    return s, md


# -- steps of any size -------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["native", "python"])
def test_a_tiny_step_works_and_so_do_the_steps_after_it(built, tmp_path, kind):
    s, md = slave(built[kind] / "Plant.fmu", tmp_path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.setReal([vr["i_v"]], [1e-3])
    t = 0.0
    for _ in range(10):  # a host adding up 0.1 s ten times stops 1.1e-16 s short of 1
        s.doStep(t, 0.1)
        t += 0.1
    s.doStep(t, 1.0 - t)
    for h in (0.1, 1e-300, 1e-14, 0.1):
        s.doStep(1.0 if h == 0.1 and t < 1 else t, h)
        t = (1.0 if t < 1 else t) + h
    y = s.getReal([vr["y"]])[0]
    assert math.isfinite(y) and y > 0.05
    s.terminate()
    s.freeInstance()


def test_a_huge_step_reports_a_sane_budget():
    plant = Instance("Plant")
    plant.start()
    plant.set("i_v", 1e-3)
    try:
        plant.do_step(0.0, 1e300)
    except CoreError as err:
        assert "-" not in err.message.split("steps")[0].split("its")[-1], err.message
        assert "2000000" in err.message or "budget" in err.message
    controller = Instance("BS2")
    controller.start()
    with pytest.raises(CoreError, match="sample instants"):
        controller.do_step(0.0, 1e6)


def test_a_subnormal_step_leaves_the_state_as_it_is_and_the_instance_usable():
    plant = Instance("Plant")
    plant.start()
    plant.set("i_v", 1e-3)
    plant.do_step(0.0, 1e-3)
    before = plant.output_values().copy()
    t = 1e-3
    for h in (5e-324, 1e-310, 1e-300):  # 1/(h gamma) would overflow below some 1e-308: such a step moves nothing
        plant.do_step(t, h)
        t += h
        assert np.array_equal(plant.output_values(), before)
    plant.do_step(t, 1e-3)
    assert plant.output_values()[0] != before[0]


def test_a_start_time_where_the_sample_clock_cannot_advance_is_refused():
    for model in ("PI", "BS2OF"):
        controller = Instance(model)
        with pytest.raises(CoreError, match="sample clock cannot count its instants"):
            controller.start(1e15)  # doubles 0.125 s apart: t + T_s == t
    fine = Instance("PI")
    fine.start(1e9)  # doubles 1.2e-7 s apart: a ten-thousandth of T_s
    fine.do_step(1e9, 1e-3)


# -- states -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["native", "python"])
def test_states_of_another_model_or_no_state_at_all_are_refused(built, tmp_path, kind):
    plant, _ = slave(built[kind] / "Plant.fmu", tmp_path, "plant")
    pi, _ = slave(built[kind] / "PI.fmu", tmp_path, "pi")
    for s in (plant, pi):
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
    state = pi.getFMUstate()
    assert _raw(plant, "fmi2SetFMUstate")(plant.component, state) == 3
    junk = ctypes.create_string_buffer(b"\x00" * 64)
    assert _raw(plant, "fmi2SetFMUstate")(plant.component, ctypes.cast(junk, ctypes.c_void_p)) == 3
    assert _raw(plant, "fmi2FreeFMUstate")(plant.component, None) == 0
    null_state = ctypes.c_void_p(None)
    assert _raw(plant, "fmi2FreeFMUstate")(plant.component, ctypes.byref(null_state)) == 0  # nothing to free: fine
    blob = pi.serializeFMUstate(state)
    assert _raw(plant, "fmi2DeSerializeFMUstate")(plant.component, blob, len(blob), ctypes.byref(null_state)) == 3
    junk = b"\x07" * 200
    assert _raw(plant, "fmi2DeSerializeFMUstate")(plant.component, junk, len(junk), ctypes.byref(null_state)) == 3
    short = ctypes.create_string_buffer(16)
    own = plant.getFMUstate()
    assert _raw(plant, "fmi2SerializeFMUstate")(plant.component, own, short, 16) == 3


def _raw(s, name):
    f = getattr(s.dll, name)
    f.restype = ctypes.c_int
    return f


HEADER = 32  # the serialised state's header (magic, reserved, model id, size, checksum): then the data block
SAMPLES = 56  # hs_common.samples within the data block


def forged(blob: bytes, offset: int, value: bytes) -> bytes:
    """A serialised state with ``value`` at ``offset`` of its data block, its checksum written anew (by the core's
    own hs_serialized_checksum, hs_component.h)."""
    data = bytearray(blob[HEADER:])
    data[offset:offset + len(value)] = value
    h = library().dll.hs_serialized_checksum(bytes(data), len(data))
    return blob[:24] + struct.pack("<Q", h) + bytes(data)


def test_a_forged_sample_counter_is_refused_by_name():
    controller = Instance("PI")
    controller.start()
    controller.set("y_r", 1e-3)
    for k in range(100):
        controller.do_step(k * 1e-3, 1e-3)
    blob = controller.get_state()
    assert struct.unpack_from("<q", blob, HEADER + SAMPLES)[0] == 100
    controller.set_state(forged(blob, SAMPLES, struct.pack("<q", 100)))  # the counter as it is: taken
    for wrong in (2 ** 31, 102, 0):
        with pytest.raises(CoreError, match=r"samples = %d is not the 100 sample instants" % wrong):
            controller.set_state(forged(blob, SAMPLES, struct.pack("<q", wrong)))


def _offset(blob: bytes, values) -> int:
    """Where the model's own state holds ``values``: their first copy (the integrator's workspace, after it, keeps
    another, which it overwrites before it reads it)."""
    pattern = struct.pack(f"<{len(values)}d", *values)
    assert pattern in blob
    return blob.index(pattern) - HEADER


def _stepped_plant():
    """A realistic Plant (second-order valve, 5 mm stop) one step in, its serialised state, and where its state
    vector lies in the state's data block."""
    from fmus.plant import binding
    plant = Instance("Plant")
    plant.start()
    plant.set("i_v", 1e-3)
    plant.do_step(0.0, 1e-3)
    blob = plant.get_state()
    return plant, blob, _offset(blob, binding.state(plant)[0])


def test_a_forged_integrator_step_below_its_floor_is_refused_by_name():
    plant, blob, at = _stepped_plant()
    # the integrator's step-size proposal is the one field of the state that a step below its floor makes refused
    # with its name: every double after the state vector forged in turn
    for h in (1e-300, 1e-15):
        named = []
        for o in range(at, len(blob) - HEADER - 7, 8):
            try:
                plant.check_state(forged(blob, o, struct.pack("<d", h)))
            except CoreError as err:
                if "rodas.h" in err.message:
                    named.append(o)
        assert len(named) == 1, named
    plant.check_state(forged(blob, named[0], struct.pack("<d", 1e-14)))  # the floor itself: taken


def test_a_forged_spool_state_beyond_where_the_valve_can_take_it_is_refused():
    plant, blob, at = _stepped_plant()
    plant.check_state(forged(blob, at + 8 * 4, struct.pack("<d", 0.012)))  # within 5 mm (1 + 2 L1) at D = 0.7
    with pytest.raises(CoreError, match=r"s\[x_v\] = 0.5 m is beyond where the valve's commands can take it"):
        plant.check_state(forged(blob, at + 8 * 4, struct.pack("<d", 0.5)))
    with pytest.raises(CoreError, match=r"s\[v_v\] = 1000 m/s is beyond"):
        plant.check_state(forged(blob, at + 8 * 5, struct.pack("<d", 1e3)))


def test_model_exchange_refuses_a_spool_state_out_of_its_range_and_stops_one_beyond_reach(built, tmp_path):
    from fmpy.fmi3 import FMU3Model
    fmu = built["fmi3"] / "Plant.fmu"
    md = read_model_description(str(fmu))
    messages = []
    model = FMU3Model(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path)),
                      modelIdentifier=md.modelExchange.modelIdentifier, instanceName="plant")
    model.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    model.enterInitializationMode()
    model.exitInitializationMode()
    model.enterContinuousTimeMode()
    x = (ctypes.c_double * 7)()
    model.getContinuousStates(x, 7)
    names = [v.name for v in md.modelVariables if v.name.startswith("s_")]
    spool = names.index("s_x_v")
    x[spool] = 2.0
    with pytest.raises(Exception):
        model.setContinuousStates(x, 7)
    assert "state s_x_v = 2 m is outside its range [-1, 1]" in messages[-1]
    x[spool] = 0.05  # inside its declared range, beyond where 5 mm commands take the spool
    model.setContinuousStates(x, 7)
    with pytest.raises(Exception):
        model.completedIntegratorStep()
    assert "fmi3CompletedIntegratorStep: the valve spool's x_v = 0.05" in messages[-1]
    assert "take a smaller step" in messages[-1]
    model.freeInstance()


@pytest.mark.parametrize("kind", ["native", "python"])
def test_a_guid_not_the_fmu_s_is_refused(built, tmp_path, kind):
    messages = []
    with pytest.raises(Exception):
        slave(built[kind] / "PI.fmu", tmp_path, guid="{00000000-0000-0000-0000-000000000000}",
              logger=lambda env, name, status, category, message: messages.append(message.decode()))
    assert any("GUID" in m and "PI" in m or "GUID" in m for m in messages), messages


# -- messages ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["native", "python"])
def test_a_message_names_its_fmu_in_its_text_as_formatted_text(built, tmp_path, kind):
    """A host that prints the text alone (libcosim) or does not format it (a ctypes logger) still reads who
    failed and why, with no %s left in it."""
    messages = []
    s, md = slave(built[kind] / "BS2.fmu", tmp_path, "myBS2",
                  logger=lambda env, name, status, category, message: messages.append(message.decode()))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.setupExperiment(startTime=0.0)
    with pytest.raises(Exception):
        s.setReal([vr["M"]], [math.nextafter(0.1, 0.0)])
    text = messages[-1]
    assert text.startswith("myBS2: ") and "%s" not in text
    # the value is printed with the digits that show why it is refused
    number = text.split("M = ")[1].split(" kg")[0]
    assert float(number) < 0.1


def test_an_enumeration_refused_lists_its_names():
    md = read_model_description(str(ROOT / "build" / "fmus-native" / "Plant.fmu"))
    friction = next(v for v in md.modelVariables if v.name == "friction")
    with pytest.raises(ValueError, match="0 = linear, 1 = lugre"):
        coerce("Enumeration", "friction", "dry", enumeration_items(friction))
    assert coerce("Enumeration", "friction", "lugre", enumeration_items(friction)) == 1
    with pytest.raises(ValueError):
        coerce("Real", "M", "4_1")


# -- exports ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("model", [s.name for s in specs()])
@pytest.mark.parametrize("kind", ["native", "fmi3"])
def test_a_native_binary_exports_its_fmi_functions_only(built, tmp_path, model, kind):
    prefix, (linux, windows) = {"native": ("fmi2", ("linux64", "win64")),
                                "fmi3": ("fmi3", ("x86_64-linux", "x86_64-windows"))}[kind]
    with zipfile.ZipFile(built[kind] / f"{model}.fmu") as zf:
        zf.extractall(tmp_path)
    exported = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / "binaries" / linux / f"{model}.so")],
                              capture_output=True, text=True, check=True).stdout.split()[2::3]
    assert exported and all(name.startswith(prefix) for name in exported), exported
    table = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(tmp_path / "binaries" / windows / f"{model}.dll")],
                           capture_output=True, text=True, check=True).stdout
    names = table.split("[Ordinal/Name Pointer] Table")[1].split("\n\n")[0].split()[2::3] if \
        "[Ordinal/Name Pointer] Table" in table else []
    assert names and all(n.startswith(prefix) for n in names), names


def rebuilt_from_sources(fmu: Path, folder: Path, kind: str) -> Path:
    """``fmu`` extracted into ``folder``, its linux binary compiled anew from its sources/ with a plain
    ``cc -shared -fPIC -I.``: the files its modelDescription (FMI 2) or buildDescription (FMI 3) lists, no flag of
    ours, no preprocessor definition."""
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    if kind == "native":
        listed = ET.parse(folder / "modelDescription.xml").getroot().iter("File")
    else:
        listed = ET.parse(folder / "sources" / "buildDescription.xml").getroot().iter("SourceFile")
    c_files = list(dict.fromkeys(f.get("name") for f in listed))  # co-simulation and Model Exchange list the same
    binary = folder / "binaries" / ("linux64" if kind == "native" else "x86_64-linux") / f"{fmu.stem}.so"
    binary.unlink()
    subprocess.run(["cc", "-shared", "-fPIC", "-I.", *c_files, "-o", str(binary), "-lm"], cwd=folder / "sources",
                   check=True, capture_output=True, timeout=300)
    return binary


@pytest.mark.parametrize("model", ["Plant", "PI"])
@pytest.mark.parametrize("kind", ["native", "fmi3"])
def test_a_binary_rebuilt_from_the_sources_with_plain_flags_exports_its_fmi_functions_only(built, tmp_path, model,
                                                                                           kind):
    binary = rebuilt_from_sources(built[kind] / f"{model}.fmu", tmp_path, kind)
    exported = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True,
                              check=True).stdout.split()[2::3]
    prefix = "fmi2" if kind == "native" else "fmi3"
    assert exported and all(name.startswith(prefix) for name in exported), [n for n in exported
                                                                            if not n.startswith(prefix)]


def test_two_plants_rebuilt_from_their_sources_loaded_globally_each_run_their_own_core(built, other_build, tmp_path):
    first = rebuilt_from_sources(built["native"] / "Plant.fmu", tmp_path / "first", "native").parents[2]
    second = rebuilt_from_sources(other_build["native"] / "Plant.fmu", tmp_path / "second", "native").parents[2]
    script = ROOT / "tests" / "hosts" / "global_load.py"
    out = subprocess.run([sys.executable, str(script), str(first), str(second), str(tmp_path)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    light, heavy_y = json.loads(out.stdout)
    assert light != heavy_y


def test_two_builds_loaded_globally_each_run_their_own_core(built, other_build, tmp_path):
    """RTLD_GLOBAL: the first library's symbols would bind the second's calls, were its core exported."""
    other = other_build["native"] / "Plant.fmu"
    script = ROOT / "tests" / "hosts" / "global_load.py"
    out = subprocess.run([sys.executable, str(script), str(built["native"] / "Plant.fmu"), str(other), str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    light, heavy_y = json.loads(out.stdout)
    assert light != heavy_y


# -- the command line -------------------------------------------------------------------------------

def test_a_full_disk_names_the_file_keeps_whole_rows_and_the_sidecar_records_it(tmp_path):
    """RLIMIT_FSIZE fails a write past 300 kB as a full disk fails it: part of a block written, then an error."""
    import resource

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))
    out = subprocess.run([*COSIM, "run", "--controller", "bs2", "--reference", "sine", "--engine", "core", "--t-end",
                          "20", "--out", str(tmp_path)], preexec_fn=limited, capture_output=True, text=True,
                         timeout=300)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 1 and len(lines) == 1, out.stderr
    assert f"writing {tmp_path / 'bs2_sine.csv'} failed after" in lines[0] and "File too large" in lines[0]
    text = (tmp_path / "bs2_sine.csv").read_text()
    assert text.endswith("\n") and len({row.count(",") for row in text.splitlines()}) == 1  # no torn row
    sidecar = json.loads((tmp_path / "bs2_sine.json").read_text())
    assert not sidecar["complete"] and "File too large" in sidecar["error"]
    rows = len(text.splitlines()) - 1
    assert rows > 100 and f"after {rows} rows" in sidecar["error"]


def test_two_runs_on_one_file_never_mix(native_dir, tmp_path):
    argv = [*COSIM, "run", "--controller", "pi", "--reference", "sine", "--fmu-dir", str(native_dir), "--out",
            str(tmp_path)]
    first = subprocess.Popen(argv + ["--t-end", "3000", "--set", "Plant.M=41"], stderr=subprocess.PIPE, text=True)
    csv = tmp_path / "pi_sine.csv"
    deadline = time.time() + 60
    while time.time() < deadline and (not csv.exists() or csv.stat().st_size < 100_000):
        time.sleep(0.05)
    second = subprocess.run(argv + ["--t-end", "20", "--set", "Plant.M=50"], capture_output=True, text=True,
                            timeout=120)
    first.send_signal(signal.SIGTERM)  # the first run ends now, keeping its rows
    first.communicate(timeout=120)
    assert first.returncode == 128 + signal.SIGTERM
    assert second.returncode == 1 and "another run is writing" in second.stderr
    rows = csv.read_text().splitlines()
    assert len(rows) > 2000 and len({len(r.split(",")) for r in rows}) == 1
    times = [float(r.split(",")[0]) for r in rows[1:]]
    assert times == sorted(times) and times[0] == 0.0  # one run's rows, in order
    sidecar = json.loads((tmp_path / "pi_sine.json").read_text())
    assert not sidecar["complete"] and sidecar["scenario"]["parameters"]["Plant"]["M"] == 41


@pytest.mark.parametrize("number", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_run_ended_by_a_signal_keeps_its_rows_and_says_so(native_dir, tmp_path, number):
    proc = subprocess.Popen([*COSIM, "run", "--controller", "bs2", "--reference", "sine", "--t-end", "600",
                             "--fmu-dir", str(native_dir), "--out", str(tmp_path)], stderr=subprocess.PIPE, text=True)
    csv = tmp_path / "bs2_sine.csv"
    deadline = time.time() + 60
    while time.time() < deadline and (not csv.exists() or csv.stat().st_size < 200_000):
        time.sleep(0.1)
    proc.send_signal(number)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + number, err
    sidecar = json.loads((tmp_path / "bs2_sine.json").read_text())
    rows = len(csv.read_text().splitlines()) - 1
    assert not sidecar["complete"] and "interrupted" in sidecar["error"]
    # the message says where the kept rows end
    kept_t = float(err.split("at t = ")[1].split(" s")[0])
    assert rows > 100 and abs(kept_t - (rows - 1) * 1e-3) < 2e-3, (kept_t, rows)


def test_the_workers_of_a_comparison_end_with_it(native_dir, tmp_path):
    proc = subprocess.Popen([*COSIM, "compare", "--out", str(tmp_path), "--jobs", "2", "--fmu-dir", str(native_dir),
                             "--plants", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    children = []
    deadline = time.time() + 60
    while time.time() < deadline and len(children) < 2:
        time.sleep(0.2)
        children = [int(p) for p in subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                                                     text=True).stdout.split()]
    assert children
    proc.kill()
    proc.wait()

    def alive():
        out = []
        for p in children:
            try:
                if "zombie" not in Path(f"/proc/{p}/status").read_text().lower():
                    out.append(p)
            except OSError:  # gone
                pass
        return out
    # the parent-death signal ends them at once; on a loaded machine that may take a while: poll until a deadline
    deadline = time.time() + 60
    while alive() and time.time() < deadline:
        time.sleep(0.1)
    assert not alive()


def test_a_tiny_adaptation_gain_runs(tmp_path):
    out = subprocess.run([*COSIM, "run", "--controller", "bs1", "--reference", "sine", "--t-end", "1", "--engine",
                          "core", "--set", "BS1.Gamma1=5e-324", "--out", str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_a_truncated_binary_is_one_error_line(native_dir, tmp_path):
    folder = tmp_path / "fmus"
    folder.mkdir()
    for fmu in native_dir.glob("*.fmu"):
        (folder / fmu.name).write_bytes(fmu.read_bytes())
    with zipfile.ZipFile(native_dir / "Plant.fmu") as src, zipfile.ZipFile(folder / "Plant.fmu", "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            dst.writestr(item, data[:20000] if item.filename == "binaries/linux64/Plant.so" else data)
    out = subprocess.run([*COSIM, "run", "--controller", "pi", "--reference", "sine", "--t-end", "0.1", "--fmu-dir",
                          str(folder), "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and len(out.stderr.splitlines()) == 1 and "truncated" in out.stderr, out.stderr


# -- interchange -------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["native", "python"])
def test_every_fmu_documents_itself(built, kind):
    for spec in specs():
        with zipfile.ZipFile(built[kind] / f"{spec.name}.fmu") as zf:
            page = zf.read("documentation/index.html").decode()
        assert spec.description.split(" ")[0] in page
        assert all(f"<code>{v.name}</code>" in page for v in spec.variables)
        if any(v.name == "T_s" for v in spec.variables):
            assert "1,000,000" in page  # the sample budget of one step


def test_the_ssp_packages_type_enumerations_as_enumerations(built, tmp_path):
    """An Enumeration parameter is declared as one (ssd:Enumerations) and bound by its item's name, never typed as
    an Integer; it has no connector, on which libcosim would abort."""
    from hydrostudies.scenarios import Scenario
    path = Scenario("pi", "step", fmu_dir=built["native"]).write_ssp(tmp_path / "step.ssp")
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    ssd, ssc, ssv = ("{http://ssp-standard.org/SSP1/SystemStructure" + k + "}" for k in
                     ("Description", "Common", "ParameterValues"))
    assert not [c for c in root.iter(f"{ssd}Connector") if c.get("name") in ("shape", "friction", "hydraulics")]
    declared = {e.get("name"): [i.get("name") for i in e] for e in root.iter(f"{ssc}Enumeration") if len(e)}
    assert declared["ReferenceShape"] == ["sine", "point_to_point", "table"]
    shape = next(p for p in root.iter(f"{ssv}Parameter") if p.get("name") == "shape")
    value = shape.find(f"{ssv}Enumeration")
    assert value.get("value") == "point_to_point" and value.get("name") == "ReferenceShape"
    from fmpy.ssp.ssd import read_ssd
    read_ssd(str(path), validate=True)


#: ``fmutool -input FMU -check`` for each FMU named on its command line, in one process (its imports and the FMI
#: schemas, 0.4 s, once for all): each FMU's log, then a line with its exit status
FMUTOOL = """
import sys
from fmu_manipulation_toolbox.cli.fmutool import fmutool
for path in sys.argv[1:]:
    sys.argv = ["fmutool", "-input", path, "-check"]
    try:
        fmutool()
        code = 0
    except SystemExit as stop:
        code = stop.code or 0
    sys.stderr.flush()
    print(f"=== exit {code}", flush=True)
"""


@pytest.mark.parametrize("kind", ["native", "python", "fmi3"])
def test_fmutool_finds_every_fmu_compliant(built, kind):
    """fmu-manipulation-toolbox's checker (its command line's own function), independent of fmpy's validation."""
    paths = [str(built[kind] / f"{spec.name}.fmu") for spec in specs()]
    out = subprocess.run([sys.executable, "-c", FMUTOOL, *paths], capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr
    logs = out.stdout.split("=== exit ")
    assert len(logs) == len(paths) + 1, out.stdout  # a log for each FMU, and what follows the last
    standard = "FMI-3.0" if kind == "fmi3" else "FMI-2.0"
    for path, log, after in zip(paths, logs, logs[1:]):
        assert after.startswith("0\n") and f"READING Input='{path}'" in log, log
        assert f"seems to be compliant with {standard}" in log and "No semantic error" in log, log
        assert "ERROR" not in log and "WARNING" not in log, log
