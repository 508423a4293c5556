"""Both FMU sets: validation, declarations, one interface in both, independence of instances, bad input."""
import math

import numpy as np
import pytest

from fmus.plant import PLANT
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.participant import CoSimulationError, FmuParticipant
from fmus import spec, specs as core_specs
from hydroservo.units import DISPLAY_UNITS

FMU_NAMES = [s.name for s in core_specs()]
FMI2_ERROR = 3


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmu_validates_with_zero_problems(any_fmu_dir, name):
    assert validate_fmu(str(any_fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_variable_is_declared_with_description_unit_display_unit_and_range(any_fmu_dir, name):
    md = read_model_description(str(any_fmu_dir / f"{name}.fmu"))
    units = {u.name: u for u in md.unitDefinitions}
    declared = {v.name: v for v in spec(name).variables}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
            # a physical range, or none on a side no physics bounds (the declaration's inf); never a placeholder
            ours = declared.get(v.name)
            if ours is not None:
                assert (v.min is None) == math.isinf(ours.min) and (v.max is None) == math.isinf(ours.max), v.name
            for bound in (v.min, v.max):
                assert bound is None or abs(float(bound)) < 1e29, (v.name, bound)
            if v.min is not None and v.max is not None:
                assert float(v.min) <= float(v.max), v.name
            if v.unit in DISPLAY_UNITS:
                assert v.displayUnit == DISPLAY_UNITS[v.unit][0], v.name
                assert v.displayUnit in [d.name for d in units[v.unit].displayUnits]
        if v.type == "Enumeration":
            assert v.declaredType is not None and len(v.declaredType.items) >= 2, v.name
    assert md.defaultExperiment is not None and float(md.defaultExperiment.stepSize) == 1e-3
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    if md.modelExchange is None:
        assert {u.variable.name for u in md.initialUnknowns} == outputs
        assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough
        return
    # Model Exchange (the native Plant): the states and their derivatives are initial unknowns too, and the
    # outputs depend on the states (and on some inputs) as the generated structure says
    states = {u.variable.derivative.name for u in md.derivatives} | {u.variable.name for u in md.derivatives}
    assert {u.variable.name for u in md.initialUnknowns} == outputs | states
    declared = PLANT.exchange.dependencies
    for u in md.outputs + md.derivatives:
        assert sorted(d.name for d in u.dependencies) == sorted(declared[u.variable.name]), u.variable.name
    assert {d.name for u in md.outputs for d in u.dependencies} <= states | {"i_v", "F_ext"}


def test_the_mode_switches_are_enumerations_and_positions_show_in_mm(fmu_dir):
    md = read_model_description(str(fmu_dir / "Plant.fmu"))
    v = {x.name: x for x in md.modelVariables}
    assert [i.name for i in v["friction"].declaredType.items] == ["linear", "lugre"]
    assert v["hydraulics"].type == "Enumeration" and v["valve"].type == "Enumeration"
    assert (v["y"].displayUnit, v["p_A"].displayUnit, v["Q_A"].displayUnit) == ("mm", "bar", "L/min")
    pi = {x.name: x for x in read_model_description(str(fmu_dir / "PI.fmu")).modelVariables}
    assert pi["i_v"].displayUnit == "mA"


@pytest.mark.parametrize("name", FMU_NAMES)
def test_both_sets_declare_the_same_variables(fmu_dir, native_dir, name):
    def declarations(folder):
        md = read_model_description(str(folder / f"{name}.fmu"))
        return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit, v.displayUnit, v.start, v.min,
                 v.max, v.description) for v in md.modelVariables]
    assert declarations(fmu_dir) == declarations(native_dir)


def test_signal_names_match_across_connections(fmu_dir):
    md = {n: read_model_description(str(fmu_dir / f"{n}.fmu")) for n in FMU_NAMES}
    outputs = lambda n: {v.name: v.unit for v in md[n].modelVariables if v.causality == "output"}
    inputs = lambda n: {v.name: v.unit for v in md[n].modelVariables if v.causality == "input"}
    assert inputs("Plant")["i_v"] == outputs("PI")["i_v"] == "A"
    assert inputs("PI")["y_m"] == outputs("Plant")["y_m"] == outputs("Plant")["y"] == "m"
    assert inputs("PI")["y_r"] == outputs("Reference")["y_r"] == "m"
    assert {"y", "v", "p_L", "x_v", "v_v", "p_A", "p_B", "F_fric"} <= set(outputs("Plant"))
    assert set(outputs("Reference")) == {"y_r"} | {f"y_r_d{k}" for k in range(1, 6)}
    for name in FMU_NAMES:  # every controller input is an output of the plant or the reference
        if name not in ("Plant", "Reference"):
            assert set(inputs(name)) <= set(outputs("Plant")) | set(outputs("Reference")), name


def _drive(slave, inputs, steps, t0=0.0, h=1e-3):
    """Step a started slave with a function of k giving the inputs; return the outputs after each step."""
    outputs = [p.value_reference for p in slave.output_signals()]
    rows = []
    for k in range(steps):
        for name, value in inputs(k).items():
            slave.set(name, value, t0 + k * h)
        slave.do_step(t0 + k * h, h)
        rows.append(slave.get_real(outputs))
    return np.array(rows)


def _start(folder, name, instance, parameters=None):
    s = FmuParticipant(instance, folder / f"{name}.fmu", parameters)
    s.start(0.0, 1.0)
    return s


def test_two_instances_in_one_process_do_not_share_state(any_fmu_dir):
    def current_a(k):
        return {"i_v": 1e-3}

    def current_b(k):
        return {"i_v": -5e-4 * math.sin(0.05 * k)}
    alone_a = _start(any_fmu_dir, "Plant", "alone_a")
    ra = _drive(alone_a, current_a, 100)
    alone_a.free_instance()
    alone_b = _start(any_fmu_dir, "Plant", "alone_b", {"M": 30.0})
    rb = _drive(alone_b, current_b, 100)
    alone_b.free_instance()
    a = _start(any_fmu_dir, "Plant", "a")
    b = _start(any_fmu_dir, "Plant", "b", {"M": 30.0})
    both_a, both_b = [], []
    for k in range(100):  # interleaved
        both_a.append(_drive(a, lambda _: current_a(k), 1, t0=k * 1e-3)[0])
        both_b.append(_drive(b, lambda _: current_b(k), 1, t0=k * 1e-3)[0])
    a.free_instance()
    b.free_instance()
    assert np.array_equal(np.array(both_a), ra)
    assert np.array_equal(np.array(both_b), rb)
    assert not np.allclose(ra, rb)


def _error_of(call):
    with pytest.raises(CoSimulationError) as err:
        call()
    return err.value


@pytest.mark.parametrize("name, value", [("M", 0.0), ("M", -41.0), ("beta", 0.0), ("V_t", -1e-4), ("beta", 1e30),
                                         ("rho", 0.0), ("x_v_max", -5e-3), ("M", math.nan), ("k", math.inf)])
def test_non_physical_plant_parameter_gives_fmi2error_naming_it(any_fmu_dir, name, value):
    s = FmuParticipant("plant", any_fmu_dir / "Plant.fmu", {name: value})
    err = _error_of(lambda: s.start(0.0, 1.0))
    s.free_instance()
    assert err.status == FMI2_ERROR
    assert f"parameter {name} = " in err.message


def test_pressure_beyond_supply_gives_fmi2error(any_fmu_dir):
    s = FmuParticipant("plant", any_fmu_dir / "Plant.fmu", {"p_L0": 9e6})
    err = _error_of(lambda: s.start(0.0, 1.0))
    s.free_instance()
    assert err.status == FMI2_ERROR and "p_L0" in err.message and "beyond supply" in err.message


@pytest.mark.parametrize("fmu, signal", [("Plant", "i_v"), ("Plant", "F_ext"), ("PI", "y_m"), ("PI", "y_r")])
def test_nan_input_gives_fmi2error_naming_the_signal(any_fmu_dir, fmu, signal):
    s = _start(any_fmu_dir, fmu, "nan")
    err = _error_of(lambda: s.set(signal, math.nan, 0.0))
    assert err.status == FMI2_ERROR and f"input {signal} = nan" in err.message
    err = _error_of(lambda: s.do_step(0.0, 1e-3))
    s.free_instance()
    assert err.status == FMI2_ERROR  # a bad value leaves the instance in its error state


@pytest.mark.parametrize("fmu", FMU_NAMES)
@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan])
def test_bad_step_size_gives_fmi2error(any_fmu_dir, fmu, h):
    s = _start(any_fmu_dir, fmu, "step")
    err = _error_of(lambda: s.do_step(0.0, h))
    s.do_step(0.0, 1e-3)  # a refused call leaves the instance usable
    s.free_instance()
    assert err.status == FMI2_ERROR and "step size" in err.message


@pytest.mark.parametrize("fmu, parameters, culprit", [
    ("PI", {"T_s": 0.0}, "T_s"), ("PI", {"K_p": -1.0}, "K_p"), ("Reference", {"frequency": -1.0}, "frequency"),
    ("BS2", {"L1": 1e30}, "L1"), ("BS2", {"M": 1e30}, "M"), ("BS1", {"A": 1e30}, "A")])
def test_bad_controller_and_reference_parameters_give_fmi2error(any_fmu_dir, fmu, parameters, culprit):
    s = FmuParticipant("x", any_fmu_dir / f"{fmu}.fmu", parameters)
    err = _error_of(lambda: s.start(0.0, 1.0))
    s.free_instance()
    assert err.status == FMI2_ERROR and f"parameter {culprit} = " in err.message


def test_bad_point_to_point_string_gives_fmi2error(any_fmu_dir):
    s = FmuParticipant("ref", any_fmu_dir / "Reference.fmu", {"shape": 1, "levels": "0 0.01 x"})
    err = _error_of(lambda: s.start(0.0, 1.0))
    s.free_instance()
    assert err.status == FMI2_ERROR and "levels" in err.message
