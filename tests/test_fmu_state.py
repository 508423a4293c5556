"""FMU state, in both FMU sets: fmi2Get/SetFMUstate roll an FMU back, a serialised state carries over
to a fresh instance, and fmi2Reset starts the same run again.  Every comparison is exact: the FMUs are
deterministic, so a restored run must repeat the original bit for bit."""
import math
import shutil

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

H = 1e-3
N_SPLIT, N_END = 150, 300


def _reference(k):
    t = k * H
    w = 2 * math.pi * 0.5
    return {"y_r": 0.02 * math.sin(w * t)} | {f"y_r_d{j}": 0.02 * w ** j * math.sin(w * t + j * math.pi / 2)
                                            for j in range(1, 6)}


def _measured(k):
    t = k * H
    return {"y": 0.019 * math.sin(3.1 * t), "v": 0.019 * 3.1 * math.cos(3.1 * t), "p_L": 2e6 * math.sin(3.1 * t),
            "x_v": 1e-4 * math.cos(3.1 * t), "v_v": -3.1e-4 * math.sin(3.1 * t)}


#: Inputs, one non-default parameter (so that a restored instance must take parameters from
#: the state, not from its own start values) and the outputs compared.
CASES = {
    "Plant": (lambda k: {"i_v": 8e-4 * math.sin(20 * k * H) + 2e-4 * (k > 100)}, {"M": 30.0}),
    "Reference": (lambda k: {}, {"shape": 1, "transition": 0.05, "times": "0.03 0.2", "levels": "0 0.01 -0.02"}),
    "PI": (lambda k: _reference(k) | _measured(k), {"K_p": 0.2}),
    "BS1": (lambda k: _reference(k) | _measured(k), {"L1": 80.0}),
    "BS2": (lambda k: _reference(k) | _measured(k), {"L1": 80.0}),
}


class Driver:
    """One FMU instance driven through fmpy with the case's inputs."""

    def __init__(self, fmu_dir, tmp_path, name, instance):
        self.name = name
        self.md = read_model_description(str(fmu_dir / f"{name}.fmu"))
        self.unzipdir = extract(str(fmu_dir / f"{name}.fmu"), unzipdir=str(tmp_path / instance))
        self.vr = {v.name: v for v in self.md.modelVariables}
        self.out_vr = [v.valueReference for v in self.md.modelVariables if v.causality == "output"]
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance)
        self.slave.instantiate()
        self.inputs = CASES[name][0]

    def set(self, name, value):
        v = self.vr[name]
        setter = {"Real": self.slave.setReal, "Integer": self.slave.setInteger, "Enumeration": self.slave.setInteger,
                  "String": self.slave.setString}
        setter[v.type]([v.valueReference], [value])

    def start(self, parameters):
        self.slave.setupExperiment(startTime=0.0)
        for name, value in parameters.items():
            self.set(name, value)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def run(self, k0, k1):
        rows = []
        for k in range(k0, k1):
            for name, value in self.inputs(k).items():
                if name in self.vr:
                    self.set(name, value)
            self.slave.doStep(k * H, H)
            rows.append(self.slave.getReal(self.out_vr))
        return np.array(rows)

    def free(self):
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


@pytest.mark.parametrize("name", CASES)
def test_set_state_rolls_back_and_serialised_state_continues_in_a_fresh_instance(any_fmu_dir, tmp_path, name):
    fmu_dir = any_fmu_dir
    first = Driver(fmu_dir, tmp_path, name, "first")
    first.start(CASES[name][1])
    first.run(0, N_SPLIT)
    saved = first.slave.getFMUstate()
    ahead = first.run(N_SPLIT, N_END)
    assert np.ptp(ahead, axis=0).max() > 0.0  # the outputs move, so the comparisons below can fail

    first.slave.setFMUstate(saved)
    again = first.run(N_SPLIT, N_END)
    np.testing.assert_array_equal(again, ahead)

    blob = first.slave.serializeFMUstate(saved)
    first.slave.freeFMUstate(saved)
    first.free()

    fresh = Driver(fmu_dir, tmp_path, name, "fresh")  # instantiated only: parameters and model come from the state
    state = fresh.slave.deSerializeFMUstate(blob)
    fresh.slave.setFMUstate(state)
    fresh.slave.freeFMUstate(state)
    np.testing.assert_array_equal(fresh.run(N_SPLIT, N_END), ahead)
    fresh.free()


@pytest.mark.parametrize("name", CASES)
def test_reset_repeats_the_run(any_fmu_dir, tmp_path, name):
    fmu_dir = any_fmu_dir
    d = Driver(fmu_dir, tmp_path, name, "reset")
    d.start(CASES[name][1])
    once = d.run(0, N_END)
    d.slave.reset()
    d.start(CASES[name][1])
    np.testing.assert_array_equal(d.run(0, N_END), once)
    d.slave.reset()
    d.start({})  # and a reset instance is back at its defaults
    default = d.run(0, N_END)
    d.free()
    assert not np.array_equal(default, once)
