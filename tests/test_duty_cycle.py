"""A reference from a file (issue 36, the duty cycle): the Reference FMU's table spline, cosim run --reference FILE,
what the sidecar records of the file, and every refusal naming its line."""
import json

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

from hydroservo.core import CoreError, Instance, simulate
from hydrostudies import cli, duty_cycle

#: a press's cycle: approach, press (slowly, the last 10 mm), hold under load, return, and rest
PRESS = """time [s],position [m]
0.0,0.0
1.0,0.0
2.0,0.040
3.0,0.050
4.5,0.050
5.5,0.0
7.0,0.0
"""


def table(times, values) -> dict:
    return {"shape": 2, "table_times": " ".join(repr(float(t)) for t in times),
            "table_values": " ".join(repr(float(y)) for y in values)}


def test_the_reference_s_table_is_scipy_s_quintic_spline_at_rest_at_both_ends_and_held_beyond():
    t = np.array([0.0, 1.0, 1.5, 3.0, 4.0, 6.0])
    y = np.array([0.0, 0.05, 0.05, -0.02, 0.0, 0.01])
    times, out = simulate("Reference", 1e-3, 7000, parameters=table(t, y))
    rest = [(1, 0.0), (2, 0.0)]
    spline = make_interp_spline(t, y, k=5, bc_type=(rest, rest))
    inside = (times > 0) & (times < 6.0)
    for d in range(6):
        ours, theirs = out[inside, d], spline(times[inside], nu=d)
        assert np.max(np.abs(ours - theirs)) <= 1e-12 * np.max(np.abs(theirs)), d
    beyond = times > 6.0
    assert np.all(out[beyond, 0] == 0.01) and np.all(out[beyond, 1:] == 0.0)
    # y_r to its fourth derivative continuous at every inner time of the table: a nanosecond before and after agree
    for knot in t[1:-1]:
        _, around = simulate("Reference", 1e-9, 2, parameters=table(t, y), start_time=knot - 1e-9)
        for d in range(5):
            scale = np.max(np.abs(out[:, d]))
            assert abs(around[0, d] - around[2, d]) < 1e-6 * scale, (knot, d)


def test_a_table_that_samples_the_point_to_point_reference_reproduces_it():
    """The point-to-point reference's first 2.8 s (a step of 50 mm from 1 s, at rest by 1.5 s) sampled every
    20 ms: its table's spline is that reference within 1e-6 of the step, and its derivatives within 1e-4
    (velocity), 1e-3 (acceleration), 1e-2 (jerk) and 5e-2 (the fourth) of their peaks."""
    times, steps = simulate("Reference", 1e-3, 2800, parameters={"shape": 1})
    rows = np.arange(0, 2801, 20)
    _, spline = simulate("Reference", 1e-3, 2800, parameters=table(times[rows], steps[rows, 0]))
    for d, tolerance in enumerate((1e-6, 1e-4, 1e-3, 1e-2, 5e-2)):
        peak = np.max(np.abs(steps[:, d]))
        assert np.max(np.abs(spline[:, d] - steps[:, d])) <= tolerance * peak, d


def test_a_press_cycle_runs_on_the_fmus_and_in_the_core_to_the_same_bit_and_the_sidecar_names_the_file(
        native_dir, tmp_path, capsys):
    (tmp_path / "press.csv").write_text(PRESS)
    for engine in ("core", "fmu"):
        argv = ["run", "--controller", "bs2of", "--reference", str(tmp_path / "press.csv"), "--t-end", "7",
                "--check-feasible", "--out", str(tmp_path / engine)]
        argv += ["--engine", "core"] if engine == "core" else ["--fmu-dir", str(native_dir)]
        assert cli.main(argv) == 0, capsys.readouterr().err
    core, fmu = (tmp_path / "core" / "bs2of_press.csv"), (tmp_path / "fmu" / "bs2of_press.csv")
    assert core.read_bytes() == fmu.read_bytes()
    sidecar = json.loads((tmp_path / "core" / "bs2of_press.json").read_text())
    described = sidecar["scenario"]["reference_file"]
    cycle = duty_cycle.read(tmp_path / "press.csv")
    assert described["sha256"] == cycle.sha256 and described["points"] == 7 and described["length"] == 7.0
    assert 0.04 < described["peak_velocity"] < 0.1 and described["peak_acceleration"] > 0
    assert sidecar["complete"] and sidecar["summary"]["status"] == "ok"
    assert sidecar["summary"]["max_error"] < 1e-3  # BS2OF tracks the cycle within a millimetre


def test_compare_runs_every_controller_on_a_duty_cycle_beside_the_paper_s_references(native_dir, tmp_path, capsys):
    (tmp_path / "press.csv").write_text(PRESS)
    argv = ["compare", "--controller", "pi", "--controller", "bs1", "--reference", str(tmp_path / "press.csv"),
            "--plants", "1", "--jobs", "2", "--fmu-dir", str(native_dir), "--out", str(tmp_path / "compare")]
    assert cli.main(argv) == 0, capsys.readouterr().err
    assert "compared PI, BS1 in 14 runs" in capsys.readouterr().out  # 2 x (6 of the paper's + the cycle)
    out = tmp_path / "compare"
    cycles = json.loads((out / "metrics.json").read_text())["duty_cycles"]
    assert set(cycles) == {"pi", "bs1"} and set(cycles["pi"]) == {"press"}
    # the comparison's run on the cycle is cosim run's: the same loop, the same APA
    assert cli.main(["run", "--controller", "bs1", "--reference", str(tmp_path / "press.csv"), "--t-end", "20",
                     "--fmu-dir", str(native_dir), "--out", str(tmp_path / "run")]) == 0
    single = json.loads((tmp_path / "run" / "bs1_press.json").read_text())["summary"]
    assert cycles["bs1"]["press"]["entire"]["APA"] == pytest.approx(single["max_error"], rel=1e-12)
    assert cycles["bs1"]["press"]["entire"]["MPA"] < cycles["pi"]["press"]["entire"]["MPA"]
    report = (out / "report.md").read_text()
    cycle = duty_cycle.read(tmp_path / "press.csv")
    assert "## On the duty cycles from files" in report and f"| press | {tmp_path / 'press.csv'} | " \
        f"{cycle.sha256[:12]} | 7 | 7 s |" in report
    # the figures (this is the suite's comparison that draws them): bar charts like the paper's figures 11 to 13,
    # and tracking, error and input of every nominal run, each shown in the report
    for name in ("apa.png", "mpa.png", "wpa.png"):
        assert (out / name).stat().st_size > 0 and f"]({name})" in report
    for c in ("pi", "bs1"):
        for ref in ("sine", "step", "press"):
            for kind in ("tracking", "error", "input"):
                figure = f"figures/{c}_{ref}_{kind}.png"
                assert (out / figure).stat().st_size > 0 and f"]({figure})" in report
    # and the paired study's spec curves, named in the verdict by their path from the report
    assert "The curves: study/figures/spec_curves.png." in report
    assert (out / "study" / "figures" / "spec_curves.png").stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference_files"]["press"]["sha256"] == cycle.sha256 and summary["plants"] == 1
    # a built-in name is no file: compare runs those always
    assert cli.main(["compare", "--reference", "sine", "--out", str(tmp_path / "x")]) == 2
    assert "compare runs the paper's sine and step always" in capsys.readouterr().err


@pytest.mark.parametrize("text, words", [
    ("0,0\n1,0.01\n0.9,0\n", ["line 3", "0.9 s does not follow 1 s"]),
    ("t,y\n0,0\n1,nan\n", ["line 3", "not a finite number"]),
    ("0,0\n20,0.01\n", ["line 2", "a gap of 20 s"]),
    ("0,0\n1,1.5\n", ["line 2", "outside [-1, 1] m"]),
    ("0,0\n1,0,0,0\n", ["line 2", "4 columns"]),
    ("0,0\n", ["1 rows", "at least two"]),
    ("0,0\nabc,1\n", ["line 2", "is not numbers"]),
    ("".join(f"{0.01 * k},0\n" for k in range(300)), ["line 257", "more than 256 rows"]),
    ("0,0\n0.1,0.3\n0.2,0.3\n", ["--check-feasible", "line 2", "mm/s the valve delivers at full stroke"]),
    ("".join(f"{k / 7},{k / 700}\n" for k in range(250)), ["more than the 4095 a String parameter holds"]),
])
def test_a_reference_file_that_cannot_be_one_is_refused_in_one_line_naming_the_line(tmp_path, capsys, text, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    status = cli.main(["run", "--controller", "pi", "--reference", str(path), "--engine", "core", "--t-end", "1",
                       "--check-feasible", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    for word in words:
        if word != "--check-feasible":
            assert word in err[0], (word, err[0])
    assert not (tmp_path / "out").exists()


def test_a_missing_file_or_check_feasible_without_one_is_a_usage_error(tmp_path, capsys):
    assert cli.main(["run", "--controller", "pi", "--reference", str(tmp_path / "none.csv"), "--engine", "core"]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli.main(["run", "--controller", "pi", "--reference", "sine", "--check-feasible", "--engine", "core"]) == 2
    assert "--check-feasible checks a --reference FILE" in capsys.readouterr().err


@pytest.mark.parametrize("times, values, words", [
    ("0 1 1", "0 0 0", "time 2 = 1 s does not follow time 1"),
    ("0 1", "0", "needs one value per time of table_times (2 times, 1 values)"),
    ("0", "0", "at least two times"),
    ("0 1", "0 2", "value 1 = 2 m lies outside [-1, 1] m"),
    ("0 nan", "0 0", "table_times"),
])
def test_the_reference_fmu_refuses_a_table_that_is_no_cycle_by_name(times, values, words):
    reference = Instance("Reference", parameters={"shape": 2, "table_times": times, "table_values": values})
    with pytest.raises(CoreError, match="table_"):
        reference.start()
    assert words in reference.last_message()


def test_a_robustness_study_runs_a_duty_cycle_on_the_same_plants_in_process_and_on_a_cluster(tmp_path, capsys,
                                                                                            dask_scheduler):
    (tmp_path / "press.csv").write_text(PRESS)
    rows = {}
    for name, where in (("scheduler", "none"), ("cluster", dask_scheduler)):
        out = tmp_path / name
        status = cli.main(["robustness", "--samples", "3", "--seed", "4", "--t-end", "7", "--controller", "pi",
                           "--controller", "bs2of", "--reference", str(tmp_path / "press.csv"), "--reference", "step",
                           "--out", str(out), "--scheduler", where])
        assert status == 0, capsys.readouterr().err
        rows[name] = (out / "samples.csv").read_text()
    assert rows["scheduler"] == rows["cluster"]  # the table travels with the tasks
    lines = rows["scheduler"].splitlines()
    assert len(lines) == 1 + 3 * 2 * 2 and sum(",press," in row for row in lines) == 6
    summary = json.loads((tmp_path / "scheduler" / "summary.json").read_text())
    cycle = duty_cycle.read(tmp_path / "press.csv")
    assert summary["reference_files"]["press"]["sha256"] == cycle.sha256
    report = (tmp_path / "scheduler" / "report.md").read_text()
    assert "## The references from files" in report and cycle.sha256[:12] in report


def test_the_amplitude_factor_scales_a_duty_cycle_s_positions(tmp_path):
    from hydrostudies.robustness import Spec, sample_parameters
    (tmp_path / "spec.toml").write_text("[reference.amplitude]\nlow = 0.6\nhigh = 1.6\n")
    spec = Spec.read(tmp_path / "spec.toml")
    tables = {"press": table([0.0, 1.0, 2.0], [0.0, 0.04, 0.0])}
    factors = [1.0] * len(spec.names)
    factors[spec.names.index("reference.amplitude")] = 1.5
    parameters = sample_parameters(spec, factors, 1, "press", 20.0, tables)
    assert [float(y) for y in parameters["Reference"]["table_values"].split()] == [0.0, 0.04 * 1.5, 0.0]
