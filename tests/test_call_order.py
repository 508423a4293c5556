"""FMI 2.0 call order, in both FMU sets, through fmpy's low-level API: each misuse gets fmi2Error with a message
(never fmi2Fatal), and the instance stays usable where the standard allows."""
import shutil

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

FMI2_ERROR = 3


class Checked:
    """One FMU instance with its log."""

    def __init__(self, fmu, tmp_path):
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v for v in self.md.modelVariables}
        self.dir = extract(str(fmu), unzipdir=str(tmp_path / "fmu"))
        self.messages = []
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="checked",
                               fmiCallLogger=None)
        self.slave.instantiate(loggingOn=False, callbacks=None)

    def initialise(self):
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def refused(self, call, *args):
        with pytest.raises(FMICallException) as err:
            call(*args)
        assert err.value.status == FMI2_ERROR, f"{call.__name__} returned {err.value.status}"

    def step(self, t, h=1e-3):
        self.slave.doStep(t, h)

    def close(self):
        self.slave.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.fixture(params=["python", "native"])
def plant(request, built, tmp_path):
    checked = Checked(built[request.param] / "Plant.fmu", tmp_path)
    yield checked
    checked.close()


def test_initialisation_cannot_be_left_twice_or_entered_again(plant):
    plant.initialise()
    plant.refused(plant.slave.exitInitializationMode)
    plant.refused(plant.slave.enterInitializationMode)
    plant.refused(plant.slave.setupExperiment, False, 0.0, 0.0)
    plant.step(0.0)  # still usable


def test_no_step_before_initialisation_nor_after_terminate(plant):
    plant.refused(plant.step, 0.0)
    plant.initialise()
    plant.step(0.0)
    plant.slave.terminate()
    plant.refused(plant.step, 1e-3)


def test_a_communication_point_must_follow_the_previous_step(plant):
    plant.initialise()
    plant.step(0.0)
    plant.refused(plant.step, 0.5)      # skips time
    plant.refused(plant.step, 0.0)      # repeats a step without restoring a state
    plant.step(1e-3)                    # the right point still works


def test_variables_of_another_kind_are_refused_and_the_instance_goes_on(plant):
    plant.initialise()
    y, m, friction = plant.vr["y"], plant.vr["M"], plant.vr["friction"]
    plant.refused(plant.slave.setReal, [y.valueReference], [1.0])            # an output
    plant.refused(plant.slave.setInteger, [m.valueReference], [1])          # a Real
    plant.refused(plant.slave.getReal, [friction.valueReference])           # an Enumeration
    plant.refused(plant.slave.setReal, [10 ** 6], [1.0])                    # no such variable
    plant.refused(plant.slave.getReal, [10 ** 6])
    plant.refused(plant.slave.setBoolean, [m.valueReference], [True])       # no Booleans
    plant.step(0.0)


def test_a_fixed_parameter_set_after_initialisation_is_refused_and_the_state_keeps_its_value(built, plant, tmp_path):
    m = plant.vr["M"].valueReference
    plant.initialise()
    plant.refused(plant.slave.setReal, [m], [30.0])
    assert plant.slave.getReal([m]) == [41.0]
    plant.step(0.0)
    blob = plant.slave.serializeFMUstate(plant.slave.getFMUstate())
    plant.step(1e-3)
    ahead = plant.slave.getReal([plant.vr["y"].valueReference, plant.vr["p_A"].valueReference])
    # a fresh instance that loads the state has the value the model ran with, and continues the same way
    kind = "native" if "native" in plant.md.generationTool else "python"
    fresh = Checked(built[kind] / "Plant.fmu", tmp_path / "fresh")
    fresh.slave.setFMUstate(fresh.slave.deSerializeFMUstate(blob))
    assert fresh.slave.getReal([m]) == [41.0]
    fresh.step(1e-3)
    assert fresh.slave.getReal([plant.vr["y"].valueReference, plant.vr["p_A"].valueReference]) == ahead
    fresh.close()


def test_a_garbled_serialised_state_is_refused(plant):
    plant.initialise()
    plant.step(0.0)
    good = plant.slave.serializeFMUstate(plant.slave.getFMUstate())
    for garbage in (b"not a state", bytes(len(good)), good[:-1], good[:40] + bytes([good[40] ^ 0xFF]) + good[41:]):
        with pytest.raises(FMICallException) as err:
            plant.slave.setFMUstate(plant.slave.deSerializeFMUstate(garbage))
        assert err.value.status == FMI2_ERROR
    plant.slave.setFMUstate(plant.slave.deSerializeFMUstate(good))
    plant.step(1e-3)


@pytest.mark.parametrize("name", ["Reference", "PI", "BS1", "BS2"])
def test_every_fmu_refuses_misuse_the_same_way(built, tmp_path, name):
    for kind in ("python", "native"):
        checked = Checked(built[kind] / f"{name}.fmu", tmp_path / kind)
        checked.refused(checked.step, 0.0)
        checked.initialise()
        checked.refused(checked.slave.exitInitializationMode)
        output = next(v for v in checked.md.modelVariables if v.causality == "output")
        checked.refused(checked.slave.setReal, [output.valueReference], [0.0])
        checked.step(0.0)
        checked.refused(checked.step, 0.0)
        checked.step(1e-3)
        checked.close()


@pytest.mark.parametrize("call", ["do_step", "get_real", "terminate", "plant_state", "stepper_functions"])
def test_the_core_refuses_an_instance_not_instantiated_or_freed_by_name(call):
    """The in-process core's instances are handed to C as addresses: before instantiate() and after
    free_instance() a call is a CoreError naming the instance, never a null pointer in the core."""
    from fmus.plant import binding
    from hydroservo import core
    calls = {"do_step": lambda i: i.do_step(0.0, 1e-3), "get_real": lambda i: i.get_real([0]),
             "terminate": lambda i: i.terminate(), "plant_state": binding.state,
             "stepper_functions": lambda i: i.stepper_functions()}
    fresh = core.Instance("Plant", name="plant_a")
    with pytest.raises(core.CoreError, match="plant_a: the Plant instance does not exist in the core"):
        calls[call](fresh)
    freed = core.Instance("Plant", name="plant_b")
    freed.start()
    freed.do_step(0.0, 1e-3)
    freed.free_instance()
    assert not freed.instantiated
    with pytest.raises(core.CoreError, match="plant_b: .*freed"):
        calls[call](freed)
