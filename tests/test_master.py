"""The co-simulation master: connections by name, coupling schemes, recording, failure handling."""
import json

import numpy as np
import pytest

from cosim import recording as rec_io
from cosim.master import CoSimulation
from cosim.participant import CoSimulationError, FmuParticipant
from hydroservo.core import Instance


def pi_loop(fmu_dir, scheme, t_end=0.3, plant_parameters=None, **run):
    participants = [FmuParticipant("Reference", fmu_dir / "Reference.fmu"), FmuParticipant("PI", fmu_dir / "PI.fmu"),
              FmuParticipant("Plant", fmu_dir / "Plant.fmu", plant_parameters)]
    return CoSimulation(participants, 1e-3, scheme).run(t_end, **run)


def replay_plant(recording, drive_rows):
    """Run a core Plant on the recorded currents; ``drive_rows[k]`` drives step k."""
    p = Instance("Plant")
    p.start()
    ys = [p.get("y")]
    i_v = recording["i_v"]
    for k in range(len(recording.time) - 1):
        p.set("i_v", i_v[drive_rows[k]])
        p.do_step(recording.time[k], recording.time[k + 1] - recording.time[k])
        ys.append(p.get("y"))
    return np.array(ys)


def replay_pi(recording):
    c = Instance("PI")
    c.start()
    out = []
    for k, (r, y) in enumerate(zip(recording["y_r"], recording["y"])):
        c.set("y_r", r)
        c.set("y_m", y)
        c.do_step(recording.time[k], 1e-3)
        out.append(c.get("i_v"))
    return np.array(out)


def test_connections_are_made_by_name(fmu_dir):
    participants = [FmuParticipant("Reference", fmu_dir / "Reference.fmu"), FmuParticipant("PI", fmu_dir / "PI.fmu"),
              FmuParticipant("Plant", fmu_dir / "Plant.fmu")]
    sim = CoSimulation(participants, 1e-3)
    assert set(map(tuple, sim.connections)) == {("Reference", "y_r", "PI", "y_r"), ("Plant", "y_m", "PI", "y_m"),
                                                ("PI", "i_v", "Plant", "i_v")}
    assert sim.unconnected == ["Plant.F_ext"]


def test_gauss_seidel_is_the_sampled_loop_without_delay(fmu_dir):
    """Row k: the command computed from y(t_k), y_r(t_k) drives the plant over [t_k, t_k+1]."""
    rec = pi_loop(fmu_dir, "gauss-seidel")
    commands = replay_pi(rec)
    assert np.array_equal(rec["i_v"][:-1], commands[:-1])
    rows = np.arange(len(rec.time) - 1)
    assert np.array_equal(replay_plant(rec, rows), rec["y"])
    assert rec["y_r"][1] == pytest.approx(0.05 * np.sin(2 * np.pi * 0.5 * 1e-3))  # reference at t_k in row k


def test_jacobi_delays_the_command_by_one_step(fmu_dir):
    rec = pi_loop(fmu_dir, "jacobi")
    commands = replay_pi(rec)
    assert rec["i_v"][0] == 0.0
    assert np.array_equal(rec["i_v"][1:], commands[:-1])  # computed at t_k, in effect from t_k+1
    rows = np.arange(len(rec.time) - 1)
    assert np.array_equal(replay_plant(rec, rows), rec["y"])


def test_schemes_differ_by_the_one_sample_delay_only(fmu_dir):
    gs, jac = pi_loop(fmu_dir, "gauss-seidel"), pi_loop(fmu_dir, "jacobi")
    difference = np.abs(gs["y"] - jac["y"]).max()
    assert 0.0 < difference < 1e-3


def test_the_kept_columns_are_those_of_the_whole_recording(fmu_dir):
    whole = pi_loop(fmu_dir, "gauss-seidel")
    some = pi_loop(fmu_dir, "gauss-seidel", record=("y", "PI.i_v"))
    assert [s.name for s in some.signals] == ["y", "i_v"]
    assert np.array_equal(some.data, np.column_stack([whole["y"], whole["i_v"]]))
    assert np.array_equal(some.time, whole.time)


class _Reader:
    """A sink that keeps the rows it is given; ``reads``, where given, declares what it reads of them."""

    def __init__(self, reads=None):
        if reads is not None:
            self.reads = reads
        self.rows = []

    def open(self, signals, meta):
        self.names = [s.name for s in signals]

    def write(self, times, rows):
        self.rows.append(np.array(rows))

    def close(self, meta, error):
        pass


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_a_step_reads_only_what_is_kept_connected_or_read_and_that_changes_nothing(fmu_dir, scheme):
    """With a recording of two signals and a sink that reads a third, the loop leaves the other outputs unread
    (their columns are NaN), and what is read is the whole run's to the bit."""
    whole_sink = _Reader()
    whole = pi_loop(fmu_dir, scheme, sinks=[whole_sink])
    some_sink = _Reader(reads=("p_L",))
    some = pi_loop(fmu_dir, scheme, record=("y", "x_v"), sinks=[some_sink])
    assert np.array_equal(some.data, np.column_stack([whole["y"], whole["x_v"]]))
    full, partial = np.concatenate(whole_sink.rows), np.concatenate(some_sink.rows)
    names = whole_sink.names
    for name in ("y", "x_v", "p_L", "y_m", "i_v", "y_r"):  # kept, read by the sink, connected
        assert np.array_equal(partial[:, names.index(name)], full[:, names.index(name)]), name
    unread = [j for j, name in enumerate(names) if name in ("v", "p_A", "Q_A")]
    assert len(unread) == 3
    assert np.all(np.isnan(partial[:, unread])) and np.all(np.isfinite(full))
    # a sink that does not say what it reads gets every signal
    every = _Reader()
    pi_loop(fmu_dir, scheme, record=("y",), sinks=[some_sink, every])
    assert np.array_equal(np.concatenate(every.rows), full)


def test_a_failing_run_keeps_what_it_recorded(fmu_dir, tmp_path):
    sink = rec_io.CsvSink(tmp_path / "failed.csv", {"what": "a plant reaching the end of its stroke"})
    with pytest.raises(CoSimulationError) as err:
        pi_loop(fmu_dir, "gauss-seidel", t_end=2.0, plant_parameters={"V_t": 2e-5}, sinks=[sink])
    e = err.value
    assert e.fmu == "Plant" and "end of the stroke" in e.message
    rec = e.recording
    assert 10 < len(rec.time) < 2001
    assert rec.time[-1] == pytest.approx(e.time)
    assert np.all(np.isfinite(rec.data))
    on_disk = rec_io.read(tmp_path / "failed.csv")
    assert np.array_equal(on_disk.data, rec.data) and np.array_equal(on_disk.time, rec.time)
    sidecar = json.loads((tmp_path / "failed.json").read_text())
    assert not sidecar["complete"] and "end of the stroke" in sidecar["error"]


def test_recording_files_name_signals_units_and_provenance(fmu_dir, tmp_path):
    sink = rec_io.CsvSink(tmp_path / "run.csv", {"controller": "pi"})
    rec = pi_loop(fmu_dir, "gauss-seidel", t_end=0.05, sinks=[sink])
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]" and "y [m]" in header and "i_v [A]" in header and "p_L [Pa]" in header
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["complete"] and meta["scenario"]["controller"] == "pi"
    assert set(meta["cosimulation"]["fmus"]) == {"Reference", "PI", "Plant"}
    assert all(f["guid"] for f in meta["cosimulation"]["fmus"].values())
    assert meta["versions"]["fmpy"] != "not installed" and meta["cosimulation"]["wall_time"] > 0
    back = rec_io.read(tmp_path / "run.csv")
    assert np.array_equal(back.data, rec.data) and np.array_equal(back.time, rec.time)


def test_bad_settings_are_refused(fmu_dir):
    participants = [FmuParticipant("Plant", fmu_dir / "Plant.fmu")]
    with pytest.raises(ValueError, match="step size"):
        CoSimulation(participants, 0.0)
    with pytest.raises(ValueError, match="scheme"):
        CoSimulation(participants, 1e-3, "newton")
    with pytest.raises(ValueError, match="not a parameter"):
        FmuParticipant("Plant", fmu_dir / "Plant.fmu", {"y": 1.0})
    with pytest.raises(ValueError, match="whole number"):
        CoSimulation(participants, 1e-3).run(0.0105)


@pytest.mark.parametrize("name, value, message", [
    ("noise_seed", 0.5, "is not an integer"), ("noise_seed", 2 ** 40, "32 bits"), ("noise_seed", "abc", "not an integer"),
    ("noise_seed", "4_1", "not an integer"), ("friction", 0.5, "is not one of 0 = linear, 1 = lugre"),
    ("friction", 7, "is not one of 0 = linear, 1 = lugre"), ("friction", "dry", "is not one of")])
def test_integers_that_are_not_integers_are_refused_before_the_fmu(fmu_dir, name, value, message):
    s = FmuParticipant("Plant", fmu_dir / "Plant.fmu", {name: value})
    with pytest.raises(ValueError, match=message):
        s.start(0.0, 1.0)
    s.free_instance()


class _Enough:
    """A monitor: ends the run once it has seen ``rows`` rows, and takes them at most ``max_chunk`` at a time."""

    max_chunk = 50

    def __init__(self, rows):
        self.rows, self.seen, self.blocks = rows, 0, []

    def open(self, signals, meta):
        pass

    def write(self, times, rows):
        self.seen += len(rows)
        self.blocks.append(len(rows))
        return self.seen >= self.rows

    def close(self, meta, error):
        self.closed = (meta.get("stopped"), error)


def test_a_sink_may_end_the_run_and_the_recording_keeps_what_ran(fmu_dir):
    monitor = _Enough(120)
    rec = pi_loop(fmu_dir, "gauss-seidel", t_end=1.0, sinks=[monitor])
    assert rec.metadata["stopped"] == "_Enough" and monitor.closed == ("_Enough", None)
    assert 120 <= len(rec.time) <= 121 + 50 and rec.time[-1] < 1.0
    assert max(monitor.blocks) <= 50
    whole = pi_loop(fmu_dir, "gauss-seidel", t_end=1.0)
    assert np.array_equal(whole["y"][:len(rec.time)], rec["y"])  # the same run, ended early
    assert "stopped" not in whole.metadata


def test_the_tracking_monitor_ends_a_lost_run_within_half_a_second(fmu_dir):
    from hydrostudies.failures import TrackingMonitor
    monitor = TrackingMonitor(1e-3)
    rec = pi_loop(fmu_dir, "gauss-seidel", t_end=5.0, sinks=[monitor])  # the PI lags a 50 mm sine by more than 1 mm
    assert rec.metadata["stopped"] == "TrackingMonitor" and monitor.worst > 1e-3
    assert rec.time[-1] <= monitor.at + 0.5 + 1e-9
    error = np.abs(rec["y_r"] - rec["y"])
    assert error[rec.time < monitor.at].max() <= 1e-3 < error[rec.time == monitor.at][0]
