"""The FMUs: validation, units and descriptions, independence of instances, bad input."""
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.master import CoSimulationError, Slave

FMU_NAMES = ("Plant", "Reference", "PI", "BS1", "BS2")
FMI2_ERROR = 3


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmu_validates_with_zero_problems(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_variable_has_a_description_and_every_real_an_si_unit(fmu_dir, name):
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
    assert md.defaultExperiment is not None and float(md.defaultExperiment.stepSize) == 1e-3
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.initialUnknowns} == outputs
    assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough


def test_signal_names_match_across_connections(fmu_dir):
    md = {n: read_model_description(str(fmu_dir / f"{n}.fmu")) for n in FMU_NAMES}
    outputs = lambda n: {v.name: v.unit for v in md[n].modelVariables if v.causality == "output"}
    inputs = lambda n: {v.name: v.unit for v in md[n].modelVariables if v.causality == "input"}
    assert inputs("Plant")["i_v"] == outputs("PI")["i_v"] == "A"
    assert inputs("PI")["y"] == outputs("Plant")["y"] == "m"
    assert inputs("PI")["y_r"] == outputs("Reference")["y_r"] == "m"
    assert {"y", "v", "p_L", "x_v", "v_v", "p_A", "p_B", "F_fric"} <= set(outputs("Plant"))
    assert set(outputs("Reference")) == {"y_r"} | {f"y_r_d{k}" for k in range(1, 6)}


def _drive(slave, inputs, steps, t0=0.0, h=1e-3):
    """Step an instantiated slave with a list of input dicts; return the outputs after each step."""
    import ctypes
    rows = []
    out = np.zeros(len(slave.outputs))
    for k in range(steps):
        for name, value in inputs(k).items():
            slave.set(name, value, t0 + k * h)
        status = slave._do_step(slave._c, t0 + k * h, h, 1)
        slave._check(status, "fmi2DoStep", t0 + k * h)
        slave._get_real(slave._c, slave.out_vr, len(slave.outputs), out.ctypes.data_as(ctypes.c_void_p))
        rows.append(out.copy())
    return np.array(rows)


def _start(fmu_dir, name, instance, parameters=None):
    s = Slave(instance, fmu_dir / f"{name}.fmu", parameters)
    s.instantiate(0.0, 1.0)
    s.exit_initialization(0.0)
    return s


def test_two_instances_in_one_process_do_not_share_state(fmu_dir):
    def current_a(k):
        return {"i_v": 1e-3}

    def current_b(k):
        return {"i_v": -5e-4 * math.sin(0.05 * k)}
    alone_a = _start(fmu_dir, "Plant", "alone_a")
    ra = _drive(alone_a, current_a, 100)
    alone_a.free()
    alone_b = _start(fmu_dir, "Plant", "alone_b", {"M": 30.0})
    rb = _drive(alone_b, current_b, 100)
    alone_b.free()
    a = _start(fmu_dir, "Plant", "a")
    b = _start(fmu_dir, "Plant", "b", {"M": 30.0})
    both_a, both_b = [], []
    for k in range(100):  # interleaved
        both_a.append(_drive(a, lambda _: current_a(k), 1, t0=k * 1e-3)[0])
        both_b.append(_drive(b, lambda _: current_b(k), 1, t0=k * 1e-3)[0])
    a.free()
    b.free()
    assert np.array_equal(np.array(both_a), ra)
    assert np.array_equal(np.array(both_b), rb)
    assert not np.allclose(ra, rb)


def _error_of(call):
    with pytest.raises(CoSimulationError) as err:
        call()
    return err.value


@pytest.mark.parametrize("name, value", [("M", 0.0), ("M", -41.0), ("beta", 0.0), ("V_t", -1e-4),
                                         ("rho", 0.0), ("x_v_max", -5e-3), ("M", math.nan), ("k", math.inf)])
def test_non_physical_plant_parameter_gives_fmi2error_naming_it(fmu_dir, name, value):
    s = Slave("plant", fmu_dir / "Plant.fmu", {name: value})
    err = _error_of(lambda: s.instantiate(0.0, 1.0))
    s.free()
    assert err.status == FMI2_ERROR
    assert name in err.message


def test_pressure_beyond_supply_gives_fmi2error(fmu_dir):
    s = Slave("plant", fmu_dir / "Plant.fmu", {"p_L0": 9e6})
    s.instantiate(0.0, 1.0)
    err = _error_of(lambda: s.exit_initialization(0.0))
    s.free()
    assert err.status == FMI2_ERROR and "p_L0" in err.message and "beyond supply" in err.message


@pytest.mark.parametrize("fmu, signal", [("Plant", "i_v"), ("Plant", "F_ext"), ("PI", "y"), ("PI", "y_r")])
def test_nan_input_gives_fmi2error_naming_the_signal(fmu_dir, fmu, signal):
    s = _start(fmu_dir, fmu, "nan")
    err = _error_of(lambda: s.set(signal, math.nan, 0.0))
    assert err.status == FMI2_ERROR and signal in err.message
    err = _error_of(lambda: s._check(s._do_step(s._c, 0.0, 1e-3, 1), "fmi2DoStep", 0.0))
    s.free()
    assert err.status == FMI2_ERROR  # the instance stays in error


@pytest.mark.parametrize("fmu", FMU_NAMES)
@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan])
def test_bad_step_size_gives_fmi2error(fmu_dir, fmu, h):
    s = _start(fmu_dir, fmu, "step")
    err = _error_of(lambda: s._check(s._do_step(s._c, 0.0, h, 1), "fmi2DoStep", 0.0))
    s.free()
    assert err.status == FMI2_ERROR and "step size" in err.message


def test_controller_refuses_a_communication_step_longer_than_its_sample_period(fmu_dir):
    s = _start(fmu_dir, "PI", "pi", {"T_s": 1e-3})
    err = _error_of(lambda: s._check(s._do_step(s._c, 0.0, 2e-3, 1), "fmi2DoStep", 0.0))
    s.free()
    assert err.status == FMI2_ERROR and "T_s" in err.message


@pytest.mark.parametrize("fmu, parameters, culprit", [
    ("PI", {"T_s": 0.0}, "T_s"), ("PI", {"K_p": -1.0}, "K_p"), ("Reference", {"frequency": -1.0}, "frequency")])
def test_bad_controller_and_reference_parameters_give_fmi2error(fmu_dir, fmu, parameters, culprit):
    s = Slave("x", fmu_dir / f"{fmu}.fmu", parameters)
    err = _error_of(lambda: s.instantiate(0.0, 1.0))
    s.free()
    assert err.status == FMI2_ERROR and culprit in err.message


def test_bad_point_to_point_string_gives_fmi2error(fmu_dir):
    s = Slave("ref", fmu_dir / "Reference.fmu", {"shape": 1, "levels": "0 0.01 x"})
    s.instantiate(0.0, 1.0)
    err = _error_of(lambda: s.exit_initialization(0.0))
    s.free()
    assert err.status == FMI2_ERROR and "levels" in err.message


def test_plant_fmu_runs_its_ahead_of_time_kernels_and_matches_the_jit(fmu_dir, plant_values):
    """In a fresh process the Plant FMU uses its bundled compiled kernels, without numba."""
    script = textwrap.dedent(f"""
        import sys, ctypes, numpy as np
        sys.path.insert(0, {str(fmu_dir.parents[1])!r})
        from cosim.master import Slave
        s = Slave("plant", {str(fmu_dir / "Plant.fmu")!r})
        s.instantiate(0.0, 1.0); s.exit_initialization(0.0)
        out = np.zeros(len(s.outputs))
        vr = s.variables["i_v"].valueReference
        for k in range(200):
            s.set("i_v", 1e-3 * np.sin(0.03 * k), k * 1e-3)
            s._check(s._do_step(s._c, k * 1e-3, 1e-3, 1), "fmi2DoStep", k * 1e-3)
        s._get_real(s._c, s.out_vr, len(s.outputs), out.ctypes.data_as(ctypes.c_void_p))
        print(repr(float(out[0])), "_plant_aot" in sys.modules, "numba" in sys.modules)
        s.free()
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    y, aot, numba_loaded = result.stdout.split()
    assert aot == "True" and numba_loaded == "False"
    from hydroservo import parameters as P, plant
    p = plant.Plant(dict(plant_values), **P.REALISTIC)
    for k in range(200):
        p.step(1e-3, 1e-3 * np.sin(0.03 * k))
    assert float(y) == p.out[0]
