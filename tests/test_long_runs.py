"""Long runs from the command line: memory flat in the run's length, and Ctrl-C keeps every row done."""
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

# cosim run in a fresh process that reports its own peak resident memory (kB) on its last line
PEAK_RSS = ("import resource, sys\nfrom hydrostudies.cli import main\nstatus = main(sys.argv[1:])\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\nsys.exit(status)\n")


def _cosim(args, cwd, **kwargs):
    return subprocess.Popen([sys.executable, "-c", PEAK_RSS, "run", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def test_a_600_s_run_needs_no_more_memory_than_a_20_s_run(native_dir, tmp_path):
    """The rows stream to disk and the summary is taken as they come: 48 MB at 20 s and at 600 s."""
    runs = {t: _cosim(["--controller", "pi", "--reference", "sine", "--t-end", str(t), "--fmu-dir", str(native_dir),
                       "--out", f"out{t}"], tmp_path) for t in (20, 600)}
    peak = {}
    for t, process in runs.items():
        out, err = process.communicate(timeout=600)
        assert process.returncode == 0, err
        peak[t] = int(out.splitlines()[-1])
    rows = sum(1 for _ in open(tmp_path / "out600" / "pi_sine.csv")) - 1
    assert rows == 600001
    assert peak[600] < 2 * peak[20], peak
    assert peak[600] < 1.25 * peak[20], peak  # flat, not merely within the bound


@pytest.mark.parametrize("set_name", ["native", "python"])
def test_ctrl_c_stops_the_run_with_its_rows_and_an_incomplete_sidecar(built, tmp_path, set_name):
    process = _cosim(["--controller", "bs2", "--reference", "step", "--t-end", "600",
                      "--fmu-dir", str(built[set_name])], tmp_path)
    csv = tmp_path / "out" / "bs2_step.csv"
    deadline = time.time() + 120
    while time.time() < deadline and (not csv.exists() or csv.stat().st_size < 2_000_000):
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "interrupted" in lines[0], err
    assert "Traceback" not in err
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    kept = int(lines[0].split("kept ")[1].split(" rows")[0])
    assert len(data) == kept > 1000
    assert np.allclose(np.diff(data[:, 0]), 1e-3)  # contiguous, every row whole
    assert data[-1, 0] < 600.0
    sidecar = json.loads(csv.with_suffix(".json").read_text())
    assert sidecar["complete"] is False and "interrupted" in sidecar["error"]
    assert sidecar["cosimulation"]["completed_steps"] == kept - 1
