"""The controllers as FMI 3.0 Scheduled Execution FMUs (build/fmus-fmi3-clocked): valid, their periodic sample
clock ticked by our master once per step, to the bit of their co-simulation twins; the clock's interval, its
ticks and every misuse answered by name."""
import ctypes
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.master import CoSimulation
from cosim.participant import CoSimulationError, FmuParticipant
from cosim.scheduled import ScheduledParticipant
from fmus.controller import CONTROLLERS

H = 1e-3
CONTROLLER_FMUS = [c.fmu for c in CONTROLLERS.values()]


@pytest.mark.parametrize("name", CONTROLLER_FMUS)
def test_every_controller_is_a_valid_scheduled_execution_fmu_with_one_periodic_clock(built, name):
    fmu = built["clocked"] / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert md.scheduledExecution is not None and md.coSimulation is None and md.modelExchange is None
    clocks = [v for v in md.modelVariables if v.type == "Clock"]
    assert len(clocks) == 1 and clocks[0].causality == "input" and clocks[0].intervalVariability == "fixed"
    from xml.etree.ElementTree import fromstring
    with zipfile.ZipFile(fmu) as zf:
        variables = fromstring(zf.read("modelDescription.xml")).find("ModelVariables")
    clocked = [v for v in variables if v.get("causality") in ("input", "output") and v.tag != "Clock"]
    assert clocked and all(v.get("clocks") == str(clocks[0].valueReference) and v.get("variability") == "discrete"
                           for v in clocked)
    fmutool = Path(sys.executable).parent / "fmutool"
    out = subprocess.run([str(fmutool), "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=120)
    assert "seems to be compliant with FMI-3.0" in out.stdout + out.stderr and "ERROR" not in out.stdout + out.stderr


@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_our_master_ticks_the_clock_once_per_step_to_the_bit_of_co_simulation(built, controller):
    from hydrostudies.scenarios import REFERENCES
    name = CONTROLLERS[controller].fmu
    parameters = {"Reference": dict(REFERENCES["sine"]), name: {"T_s": H}}

    def loop(participant):
        return CoSimulation([FmuParticipant("Reference", built["fmi3"] / "Reference.fmu", parameters["Reference"]),
                             participant, FmuParticipant("Plant", built["native"] / "Plant.fmu")], H).run(1.0)
    cs = loop(FmuParticipant(name, built["native"] / f"{name}.fmu", parameters[name]))
    se = loop(ScheduledParticipant(name, built["clocked"] / f"{name}.fmu", parameters[name]))
    assert np.ptp(cs["i_v"]) > 0
    assert se.names() == cs.names() and np.array_equal(se.data, cs.data)


def test_a_master_step_other_than_the_clock_s_interval_is_refused(built):
    participants = [FmuParticipant("Reference", built["native"] / "Reference.fmu"),
                    ScheduledParticipant("BS2", built["clocked"] / "BS2.fmu", {"T_s": 2e-3}),
                    FmuParticipant("Plant", built["native"] / "Plant.fmu")]
    with pytest.raises(CoSimulationError, match="its clock ticks every 0.002 s; the master, which ticks it once per "
                                                "step, steps 0.001 s"):
        CoSimulation(participants, H).run(0.1)


def test_the_clock_by_hand_interval_ticks_and_misuse(built, tmp_path):
    from fmpy.fmi3 import FMU3ScheduledExecution
    fmu_path = built["clocked"] / "PI.fmu"
    md = read_model_description(str(fmu_path))
    with zipfile.ZipFile(fmu_path) as zf:
        zf.extractall(tmp_path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    clock = vr["sample_clock"]
    messages = []
    fmu = FMU3ScheduledExecution(guid=md.guid, unzipDirectory=str(tmp_path), modelIdentifier="PI",
                                 instanceName="pi")
    fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    lib = fmu.dll

    def call(function, *args):
        f = getattr(lib, function)
        f.restype = ctypes.c_int
        return f(ctypes.c_void_p(fmu.component), *args)

    def interval():
        value, qualifier = ctypes.c_double(), ctypes.c_int()
        assert call("fmi3GetIntervalDecimal", ctypes.byref(ctypes.c_uint32(clock)), ctypes.c_size_t(1),
                    ctypes.byref(value), ctypes.byref(qualifier)) == 0
        return value.value, qualifier.value
    assert interval()[1] == 0  # not yet known before initialisation
    fmu.enterInitializationMode(startTime=0.5)
    fmu.setFloat64([vr["T_s"]], [2e-3])
    fmu.exitInitializationMode()
    assert interval() == (2e-3, 2)  # changed: now known
    assert interval() == (2e-3, 1)  # unchanged since

    def tick(t, y_m):
        fmu.setFloat64([vr["y_r"], vr["y_m"]], [1e-2, y_m])
        status = call("fmi3ActivateModelPartition", ctypes.c_uint32(clock), ctypes.c_double(t))
        return status, fmu.getFloat64([vr["i_v"]])[0]
    first = tick(0.5, 0.0)
    assert first[0] == 0 and first[1] != 0.0
    assert tick(0.502, 1e-3)[0] == 0
    # a tick off the clock's grid, and the co-simulation's call, are refused by name
    assert tick(0.505, 1e-3)[0] == 3
    assert "the sample clock ticks every T_s = 0.002 s from the start time; its next tick is at t = 0.504" in \
        messages[-1]
    fmu2 = FMU3ScheduledExecution(guid=md.guid, unzipDirectory=str(tmp_path), modelIdentifier="PI",
                                  instanceName="pi2")
    fmu2.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    f = lib.fmi3DoStep
    f.restype = ctypes.c_int
    flags = [ctypes.c_bool() for _ in range(3)]
    assert f(ctypes.c_void_p(fmu2.component), ctypes.c_double(0.0), ctypes.c_double(H), ctypes.c_bool(True),
             *[ctypes.byref(b) for b in flags], ctypes.byref(ctypes.c_double())) == 3
    assert "instantiated for Scheduled Execution" in messages[-1]
    f = lib.fmi3ActivateModelPartition
    f.restype = ctypes.c_int
    assert f(ctypes.c_void_p(fmu2.component), ctypes.c_uint32(clock + 7), ctypes.c_double(0.0)) == 3
    assert "is not the sample clock" in messages[-1]
    fmu2.freeInstance()
    fmu.terminate()
    fmu.freeInstance()


def test_the_plant_and_the_reference_have_no_scheduled_execution(built, tmp_path):
    assert not (built["clocked"] / "Plant.fmu").exists() and not (built["clocked"] / "Reference.fmu").exists()
    from fmpy.fmi3 import FMU3ScheduledExecution
    md = read_model_description(str(built["fmi3"] / "Plant.fmu"))
    with zipfile.ZipFile(built["fmi3"] / "Plant.fmu") as zf:
        zf.extractall(tmp_path)
    messages = []
    fmu = FMU3ScheduledExecution(guid=md.guid, unzipDirectory=str(tmp_path), modelIdentifier="Plant",
                                 instanceName="plant")
    with pytest.raises(Exception):
        fmu.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    assert "has no sample clock" in messages[-1]


def test_a_start_time_where_the_clock_cannot_advance_is_refused_by_the_scheduled_execution_fmu(built):
    participants = [FmuParticipant("Reference", built["native"] / "Reference.fmu"),
                    ScheduledParticipant("PI", built["clocked"] / "PI.fmu"),
                    FmuParticipant("Plant", built["native"] / "Plant.fmu")]
    # at 1e15 s the doubles are 0.125 s apart: t + T_s == t, and the clock would never sample
    with pytest.raises(CoSimulationError, match="sample clock cannot count its instants"):
        CoSimulation(participants, H).run(1e15 + 1.0, t_start=1e15)
