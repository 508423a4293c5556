"""The co-simulation master: connections by name, coupling schemes, recording, failure handling."""
import json

import numpy as np
import pytest

from cosim import recording as rec_io
from cosim.master import CoSimulation, CoSimulationError, Slave
from hydroservo import parameters as P
from hydroservo import pi as pi_law
from hydroservo import plant


def pi_loop(fmu_dir, scheme, t_end=0.3, plant_parameters=None):
    slaves = [Slave("Reference", fmu_dir / "Reference.fmu"), Slave("PI", fmu_dir / "PI.fmu"),
              Slave("Plant", fmu_dir / "Plant.fmu", plant_parameters)]
    return CoSimulation(slaves, 1e-3, scheme).run(t_end)


def replay_plant(recording, values, drive_rows):
    """Run the layer-1 plant on the recorded currents; ``drive_rows[k]`` drives step k."""
    p = plant.Plant(dict(values), **P.REALISTIC)
    ys = [p.out[0]]
    i_v = recording["i_v"]
    steps = np.diff(recording.time)  # the master steps from grid point to grid point
    for k in range(len(recording.time) - 1):
        p.step(steps[k], i_v[drive_rows[k]])
        ys.append(p.out[0])
    return np.array(ys)


def replay_pi(recording):
    law = pi_law.PIController(pi_law.K_P, pi_law.K_I, 1e-3, 5e-3)
    return np.array([law.sample(r, y) for r, y in zip(recording["y_r"], recording["y"])])


def test_connections_are_made_by_name(fmu_dir):
    slaves = [Slave("Reference", fmu_dir / "Reference.fmu"), Slave("PI", fmu_dir / "PI.fmu"),
              Slave("Plant", fmu_dir / "Plant.fmu")]
    sim = CoSimulation(slaves, 1e-3)
    assert set(map(tuple, sim.connections)) == {("Reference", "y_r", "PI", "y_r"), ("Plant", "y", "PI", "y"),
                                                ("PI", "i_v", "Plant", "i_v")}
    assert sim.unconnected == ["Plant.F_ext"]


def test_gauss_seidel_is_the_sampled_loop_without_delay(fmu_dir, plant_values):
    """Row k: the command computed from y(t_k), y_r(t_k) drives the plant over [t_k, t_k+1]."""
    rec = pi_loop(fmu_dir, "gauss-seidel")
    commands = replay_pi(rec)
    assert np.array_equal(rec["i_v"][:-1], commands[:-1])
    rows = np.arange(len(rec.time) - 1)
    assert np.array_equal(replay_plant(rec, plant_values, rows), rec["y"])
    assert rec["y_r"][1] == pytest.approx(0.05 * np.sin(2 * np.pi * 0.5 * 1e-3))  # reference at t_k in row k


def test_jacobi_delays_the_command_by_one_step(fmu_dir, plant_values):
    rec = pi_loop(fmu_dir, "jacobi")
    commands = replay_pi(rec)
    assert rec["i_v"][0] == 0.0
    assert np.array_equal(rec["i_v"][1:], commands[:-1])  # computed at t_k, in effect from t_k+1
    rows = np.arange(len(rec.time) - 1)
    assert np.array_equal(replay_plant(rec, plant_values, rows), rec["y"])


def test_schemes_differ_by_the_one_sample_delay_only(fmu_dir):
    gs, jac = pi_loop(fmu_dir, "gauss-seidel"), pi_loop(fmu_dir, "jacobi")
    difference = np.abs(gs["y"] - jac["y"]).max()
    assert 0.0 < difference < 1e-3


def test_a_failing_run_keeps_what_it_recorded(fmu_dir):
    with pytest.raises(CoSimulationError) as err:
        pi_loop(fmu_dir, "gauss-seidel", t_end=2.0, plant_parameters={"V_t": 2e-5})
    e = err.value
    assert e.fmu == "Plant" and "end of the stroke" in e.message
    rec = e.recording
    assert 10 < len(rec.time) < 2001
    assert rec.time[-1] == pytest.approx(e.time)
    assert np.all(np.isfinite(rec.data))


def test_recording_files_name_signals_units_and_provenance(fmu_dir, tmp_path):
    rec = pi_loop(fmu_dir, "gauss-seidel", t_end=0.05)
    csv_path, json_path = rec_io.write(rec, tmp_path / "run.csv", {"controller": "pi"})
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]" and "y [m]" in header and "i_v [A]" in header and "p_L [Pa]" in header
    meta = json.loads(json_path.read_text())
    assert meta["complete"] and meta["scenario"]["controller"] == "pi"
    assert set(meta["cosimulation"]["fmus"]) == {"Reference", "PI", "Plant"}
    assert all(f["guid"] for f in meta["cosimulation"]["fmus"].values())
    assert meta["versions"]["fmpy"] != "not installed" and meta["cosimulation"]["wall_time"] > 0
    back = rec_io.read(csv_path)
    assert np.array_equal(back.data, rec.data) and np.array_equal(back.time, rec.time)


def test_bad_settings_are_refused(fmu_dir):
    slaves = [Slave("Plant", fmu_dir / "Plant.fmu")]
    with pytest.raises(ValueError, match="step size"):
        CoSimulation(slaves, 0.0)
    with pytest.raises(ValueError, match="scheme"):
        CoSimulation(slaves, 1e-3, "newton")
    with pytest.raises(ValueError, match="not a parameter"):
        Slave("Plant", fmu_dir / "Plant.fmu", {"y": 1.0})
    with pytest.raises(ValueError, match="whole number"):
        CoSimulation(slaves, 1e-3).run(0.0105)
