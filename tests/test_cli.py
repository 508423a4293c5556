"""The command line: summary line, files, one-line errors and exit codes."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import recording as rec_io


def cosim(*args, cwd, timeout=300):
    """``cosim ARGS`` as a process of its own, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "hydrostudies", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout)


@pytest.fixture
def here(capsys, monkeypatch):
    """``cosim ARGS`` in this process (``cli.main``, as the entry point calls it), in ``cwd``: the exit status and
    what it printed, as :func:`cosim` gives them (a process costs the imports, most of a second)."""
    from hydrostudies import cli

    def run(*args, cwd):
        monkeypatch.chdir(cwd)
        capsys.readouterr()
        try:
            code = cli.main(list(args))
        except SystemExit as stop:
            code = stop.code
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(args, code, out, err)
    return run


def test_run_prints_a_summary_line_and_its_status_and_writes_recording_and_figures(fmu_dir, tmp_path):
    result = cosim("run", "--controller", "pi", "--reference", "sine", "--t-end", "1", "--out", str(tmp_path),
                   "--plot", "--fmu-dir", str(fmu_dir), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 2 and "RMS error" in lines[0] and "real-time factor" in lines[0] and lines[1] == "status: ok"
    for suffix in (".csv", ".json", "_tracking.png", "_error.png", "_input.png"):
        assert (tmp_path / f"pi_sine{suffix}").stat().st_size > 0
    rec = rec_io.read(tmp_path / "pi_sine.csv")
    assert len(rec.time) == 1001
    sidecar = json.loads((tmp_path / "pi_sine.json").read_text())
    assert sidecar["complete"] and sidecar["summary"]["rms_error"] > 0


def test_run_states_a_limit_cycle_with_its_frequency_and_amplitude(tmp_path, here):
    result = here("run", "--controller", "bs2", "--reference", "step", "--engine", "core", "--out", str(tmp_path),
                   cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    status = result.stdout.strip().splitlines()[-1]
    assert status.startswith("status: limit_cycle ") and status.endswith("mm peak to peak in the holds"), status
    frequency, amplitude = float(status.split()[2]), float(status.split()[4])
    assert 9.0 <= frequency <= 11.5 and 0.25 <= amplitude <= 0.45
    sidecar = json.loads((tmp_path / "bs2_step.json").read_text())
    assert sidecar["summary"]["status"] == "limit_cycle"


def test_pi_holds_zero_steady_state_error_on_a_step(fmu_dir, tmp_path, here):
    result = here("run", "--controller", "pi", "--reference", "step", "--t-end", "30", "--out", str(tmp_path),
                   "--fmu-dir", str(fmu_dir), "--set", "Reference.levels=0 0.05", "--set", "Reference.times=1",
                   cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    rec = rec_io.read(tmp_path / "pi_step.csv")
    e = np.abs(rec["y_r"] - rec["y"])
    t = rec.time
    assert e[np.searchsorted(t, 29.99):].max() < 1e-7
    assert e[np.searchsorted(t, 20.0)] < e[np.searchsorted(t, 10.0)] < e[np.searchsorted(t, 3.0)]


def test_a_value_beyond_its_declared_range_is_a_bad_command_line(fmu_dir, tmp_path, here):
    result = here("run", "--controller", "pi", "--reference", "step", "--out", str(tmp_path),
                   "--fmu-dir", str(fmu_dir), "--set", "Plant.beta=-1", cwd=tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --set Plant.beta=-1") and "physical range" in lines[0]


def test_bad_parameter_gives_one_line_and_exit_status_1(fmu_dir, tmp_path, here):
    """A value within its range that the model refuses with the others (here: beyond the supply) fails the run."""
    result = here("run", "--controller", "pi", "--reference", "step", "--out", str(tmp_path),
                   "--fmu-dir", str(fmu_dir), "--set", "Plant.p_L0=9e6", cwd=tmp_path)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: Plant at t = 0 s") and "p_L0" in lines[0]


def test_failure_during_the_run_keeps_the_rows(fmu_dir, tmp_path, here):
    result = here("run", "--controller", "pi", "--reference", "sine", "--t-end", "2", "--out", str(tmp_path),
                   "--fmu-dir", str(fmu_dir), "--set", "Plant.V_t=2e-5", cwd=tmp_path)
    assert result.returncode == 1 and "Plant at t = " in result.stderr and "kept" in result.stderr
    rec = rec_io.read(tmp_path / "pi_sine.csv")
    assert 10 < len(rec.time) < 2001
    sidecar = json.loads((tmp_path / "pi_sine.json").read_text())
    assert not sidecar["complete"] and "end of the stroke" in sidecar["error"]


def test_zero_step_size_is_refused(fmu_dir, tmp_path, here):
    result = here("run", "--controller", "pi", "--reference", "sine", "--step-size", "0", cwd=tmp_path)
    assert result.returncode == 2 and "step-size" in result.stderr and len(result.stderr.splitlines()) == 1


def test_missing_fmus_are_reported(tmp_path, here):
    result = here("run", "--controller", "pi", "--reference", "sine", "--fmu-dir", str(tmp_path), cwd=tmp_path)
    assert result.returncode == 1 and "build_fmus.py" in result.stderr and len(result.stderr.splitlines()) == 1


def test_the_core_engine_runs_the_same_loop_as_the_fmus(fmu_dir, tmp_path, here):
    for engine in ("fmu", "core"):
        result = here("run", "--controller", "bs2", "--reference", "step", "--t-end", "2", "--out",
                       str(tmp_path / engine), "--fmu-dir", str(fmu_dir), "--engine", engine, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
    a, b = rec_io.read(tmp_path / "fmu" / "bs2_step.csv"), rec_io.read(tmp_path / "core" / "bs2_step.csv")
    assert np.array_equal(a.data, b.data)


def test_the_parser_made_once_per_process_parses_each_command_line_afresh():
    """cli.parser() is made once per process; a command line's repeated --controller and --map leave nothing
    behind for the next."""
    from hydrostudies.cli import parser
    assert parser() is parser()
    first = parser().parse_args(["compare", "--controller", "pi", "--controller", "x.fmu", "--map", "m.toml"])
    assert first.controller == [["pi", None], ["x.fmu", Path("m.toml")]]
    again = parser().parse_args(["compare", "--controller", "bs1"])
    assert again.controller == [["bs1", None]] and parser().parse_args(["compare"]).controller == []
