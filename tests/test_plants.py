"""Your plant on the bench (issue 36): a plant FMU from outside the project in run, compare and robustness, wired
by name (or by a map), its criteria from its own position, its parameters what a spec varies, and refused in one
line where it cannot be wired.

The foreign plants: the pythonfmu linear cylinder of examples/linear_cylinder (mass, spring, compressible oil, a
flow-gain valve), built here; a variant of it whose ports need a map (the command in mA, the position ``pos``);
and our own Plant FMU copied under another name.
"""
import csv
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim import recording as rec_io
from hydrostudies import cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "linear_cylinder" / "cylinder.py"
#: the variant's map: its command in mA (the loop's A per mA: 1e-3) and its position under another name
MAP = 'cmd = {name = "i_v", scale = 0.001}\npos = "y"\n'
SHORT = "3"


def build(source: Path, dest: Path) -> Path:
    subprocess.run([str(Path(sys.executable).parent / "pythonfmu"), "build", "-f", str(source), "--dest", str(dest)],
                   check=True, capture_output=True)
    return dest / f"{source.stem if source.stem != 'cylinder' else 'LinearCylinder'}.fmu"


@pytest.fixture(scope="module")
def plants(tmp_path_factory, built):
    folder = tmp_path_factory.mktemp("plants")
    out = {"cylinder": build(EXAMPLE, folder)}
    # the same model with its command in mA and its position named pos: the bench needs the map to wire it
    text = EXAMPLE.read_text().replace("class LinearCylinder", "class MappedCylinder")
    text = text.replace("self.K_q * self.i_v", "self.K_q * 1e-3 * self.i_v").replace("i_v", "cmd")
    text = text.replace('("y", "piston position [m]")', '("pos", "piston position [m]")')
    text = text.replace("self.y, self.v, self.p_L = x", "self.y, self.v, self.p_L = x\n        self.pos = self.y")
    text = text.replace("self.cmd = 0.0", "self.cmd = 0.0\n        self.pos = 0.0")
    (folder / "MappedCylinder.py").write_text(text)
    out["mapped"] = build(folder / "MappedCylinder.py", folder)
    (folder / "map.toml").write_text(MAP)
    out["map"] = folder / "map.toml"
    (folder / "only_cmd.toml").write_text('cmd = {name = "i_v", scale = 0.001}\n')
    out["only_cmd"] = folder / "only_cmd.toml"
    out["copy"] = folder / "MyServo.fmu"
    shutil.copy(built["native"] / "Plant.fmu", out["copy"])
    return out


def run_cli(capsys, *argv):
    status = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.mark.parametrize("controller", ["pi", "bs1"])
def test_pi_and_bs1_track_on_a_pythonfmu_linear_cylinder_judged_by_its_own_position(plants, controller, capsys,
                                                                                     tmp_path):
    status, out, err = run_cli(capsys, "run", "--controller", controller, "--reference", "step", "--t-end", SHORT,
                               "--plant", plants["cylinder"], "--out", tmp_path)
    assert status == 0, err
    assert "max |x_v| not measured" in out and "status: ok" in out
    recording = rec_io.read(tmp_path / f"{controller}_step.csv")
    e = recording["y_r"] - recording["y"]
    meta = json.loads((tmp_path / f"{controller}_step.json").read_text())
    # the criteria are of the foreign plant's y: the summary's APA is the recording's max |y_r - y|
    assert meta["summary"]["max_error"] == pytest.approx(float(np.max(np.abs(e))), rel=1e-12)
    assert meta["summary"]["max_error"] < (7e-3 if controller == "pi" else 2.5e-3)
    assert meta["scenario"]["plant_file"]["sha256"] == hashlib.sha256(plants["cylinder"].read_bytes()).hexdigest()
    # the plant in the loop is the declared linear model: its recorded command, held over each step, integrated
    # by scipy from the same start gives the same position
    t, i_v = recording.time, recording["i_v"]
    M, k, d, A, V_t, beta, c_L, K_q = 41.0, 65000.0, 500.0, 0.000946, 0.000782, 1.2665e9, 1e-11, 0.4291

    def rates(time, x):
        u = i_v[min(int(np.searchsorted(t, time, side="right")) - 1, len(t) - 1)]
        return [x[1], (A * x[2] - k * x[0] - d * x[1]) / M, 4 * beta / V_t * (K_q * u - A * x[1] - c_L * x[2])]
    y = [0.0]
    x = [0.0, 0.0, 0.0]
    for j in range(len(t) - 1):
        x = solve_ivp(rates, (t[j], t[j + 1]), x, rtol=1e-10, atol=[1e-12, 1e-10, 1e-3]).y[:, -1]
        y.append(x[0])
    assert np.max(np.abs(np.array(y) - recording["y"])) < 1e-8


def test_our_plant_copied_under_another_name_gives_the_built_in_loop_s_bits(plants, built, capsys, tmp_path):
    fmi3 = tmp_path / "MyServo3.fmu"
    shutil.copy(built["fmi3"] / "Plant.fmu", fmi3)
    # the native FMI 2.0 Plant in place of the native set's and of the core's; the FMI 3.0 one in the FMI 3.0 set
    for case, engine, folder, copy in (("fmu", "fmu", built["native"], plants["copy"]),
                                       ("core", "core", built["native"], plants["copy"]),
                                       ("fmi3", "fmu", built["fmi3"], fmi3)):
        runs = {}
        for where, extra in (("ours", []), ("theirs", ["--plant", copy])):
            status, _, err = run_cli(capsys, "run", "--controller", "bs2", "--reference", "step", "--t-end", "2",
                                     "--engine", engine, "--fmu-dir", folder, "--out", tmp_path / case / where,
                                     *extra)
            assert status == 0, err
            runs[where] = (tmp_path / case / where / "bs2_step.csv").read_bytes()
        assert runs["ours"] == runs["theirs"], case
    meta = json.loads((tmp_path / "core" / "theirs" / "bs2_step.json").read_text())
    assert meta["scenario"]["plant_file"]["path"].endswith("MyServo.fmu")
    assert "plant_file" not in json.loads((tmp_path / "core" / "ours" / "bs2_step.json").read_text())[
        "scenario"]


def test_a_mapped_plant_runs_as_the_unmapped_one_to_rounding(plants, capsys, tmp_path):
    rows = {}
    for name, extra in (("cylinder", []), ("mapped", ["--plant-map", plants["map"]])):
        status, _, err = run_cli(capsys, "run", "--controller", "bs1", "--reference", "sine", "--t-end", "1",
                                 "--plant", plants[name], *extra, "--out", tmp_path / name)
        assert status == 0, err
        rows[name] = rec_io.read(tmp_path / name / "bs1_sine.csv")["y"]
    # i_v / 1e-3 in the FMU, then 1e-3 x that in its flow: the same loop but for the rounding of the scale
    assert np.max(np.abs(rows["mapped"] - rows["cylinder"])) < 1e-12


def test_compare_runs_the_nominal_loops_on_a_foreign_plant_and_names_it(plants, capsys, tmp_path):
    status, out, err = run_cli(capsys, "compare", "--controller", "pi", "--controller", "bs1", "--plant",
                               plants["cylinder"], "--jobs", "2", "--out", tmp_path, "--no-figures")
    assert status == 0, err
    # --no-figures: the tables and the report, no figure and no link to one
    assert not list(tmp_path.rglob("*.png")) and "![" not in (tmp_path / "report.md").read_text()
    assert "compared PI, BS1 in 4 runs; on the plant LinearCylinder.fmu" in out
    digest = hashlib.sha256(plants["cylinder"].read_bytes()).hexdigest()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["plant"]["sha256"] == digest and summary["plant"]["generation_tool"].startswith("PythonFMU")
    assert summary["plants"] == 0 and summary["claims"] == []
    report = (tmp_path / "report.md").read_text()
    assert "## The plant" in report and f"| LinearCylinder.fmu | {digest[:12]} | 2.0 |" in report
    assert "SAT is not measured" in report and "## The paper's claims" not in report
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    bs1, pi = metrics["values"]["bs1"]["step"]["entire"], metrics["values"]["pi"]["step"]["entire"]
    assert bs1["MPA"] < pi["MPA"] and bs1["SAT"] != bs1["SAT"]  # SAT not measured: NaN


def test_robustness_varies_the_foreign_plant_s_own_parameters_on_the_same_plants(plants, capsys, tmp_path,
                                                                                 dask_scheduler):
    (tmp_path / "spec.toml").write_text("[parameters.M]\nlow = 0.5\nhigh = 2.0\n[parameters.K_q]\nlow = 0.8\n"
                                        "high = 1.2\n")
    status, out, err = run_cli(capsys, "robustness", "--controller", "pi", "--controller", "bs1", "--plant",
                               plants["cylinder"], "--spec", tmp_path / "spec.toml", "--samples", "3", "--t-end", "1",
                               "--scheduler", "none", "--out", tmp_path / "study")
    assert status == 0, err
    with open(tmp_path / "study" / "samples.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 12 and {r["status"] for r in rows} == {"ok"}
    by = {(r["sample"], r["controller"], r["reference"]): r for r in rows}
    # common random numbers: each sample's factors are the same for both controllers
    assert all(by[(s, "pi", ref)]["factor_M"] == by[(s, "bs1", ref)]["factor_M"]
               for s in "012" for ref in ("sine", "step"))
    assert by[("0", "pi", "step")]["factor_M"] == "1.0" and by[("1", "pi", "step")]["factor_M"] != "1.0"
    # a heavier or lighter plant tracks otherwise: the factor reaches the FMU
    assert len({by[(s, "pi", "sine")]["entire_APA"] for s in "012"}) == 3
    summary = json.loads((tmp_path / "study" / "summary.json").read_text())
    assert summary["plant"]["file"] == "LinearCylinder.fmu" and "LinearCylinder" in summary["study"]["plant"]
    report = (tmp_path / "study" / "report.md").read_text()
    assert "## The plant" in report and "the start values of LinearCylinder.fmu" in report
    # on a local cluster the workers get the plant's bytes with their tasks, and give the same rows
    status, _, err = run_cli(capsys, "robustness", "--controller", "pi", "--controller", "bs1", "--plant",
                             plants["cylinder"], "--spec", tmp_path / "spec.toml", "--samples", "3", "--t-end", "1",
                             "--scheduler", dask_scheduler, "--out", tmp_path / "cluster")
    assert status == 0, err
    assert (tmp_path / "cluster" / "samples.csv").read_bytes() == (tmp_path / "study" / "samples.csv").read_bytes()


@pytest.mark.parametrize("argv, words", [
    (["run", "--controller", "bs2", "--plant", "{cylinder}"], ["controller BS2 reads x_v_m", "LinearCylinder.fmu"]),
    (["compare", "--controller", "bs2of", "--controller", "bs2", "--plant", "{cylinder}"],
     ["controller BS2 reads x_v_m"]),
    (["run", "--controller", "pi", "--plant", "{mapped}"], ["MappedCylinder.fmu", "no input i_v", "--plant-map"]),
    (["run", "--controller", "pi", "--plant", "{mapped}", "--plant-map", "{only_cmd}"],
     ["MappedCylinder.fmu", "no output y", "--plant-map"]),
    (["run", "--controller", "pi", "--plant", "{map}"], ["--plant", "map.toml", "not an FMU"]),
    (["run", "--controller", "pi", "--plant", "nowhere.fmu"], ["--plant nowhere.fmu", "no such file"]),
    (["run", "--controller", "pi", "--plant-map", "{map}"], ["--plant-map", "none is given"]),
    (["compare", "--controller", "pi", "--plant", "{cylinder}", "--plants", "8"], ["--plants 8", "robustness --plant"]),
    (["robustness", "--controller", "pi", "--plant", "{cylinder}", "--samples", "2"],
     ["--plant LinearCylinder.fmu", "default spec", "M, k, d, A, V_t, beta, c_L, K_q"]),
    (["robustness", "--controller", "pi", "--plant", "{cylinder}", "--samples", "2", "--spec", "{bad_spec}"],
     ["Plant.p_s", "not a Real parameter of the plant LinearCylinder.fmu", "K_q"]),
    (["robustness", "--controller", "pi", "--plant", "{cylinder}", "--samples", "2", "--spec", "{sensors_spec}"],
     ["[sensors]", "LinearCylinder.fmu has none"]),
    (["run", "--controller", "pi", "--plant", "{cylinder}", "--set", "Plant.p_s=4e6"],
     ["--set Plant.p_s", "no parameter 'p_s'", "K_q"]),
])
def test_a_plant_the_loop_cannot_wire_is_refused_in_one_line(plants, argv, words, capsys, tmp_path):
    (tmp_path / "bad.toml").write_text("[parameters.p_s]\nlow = 0.5\nhigh = 1.0\n")
    (tmp_path / "sensors.toml").write_text("[parameters.M]\nlow = 0.5\nhigh = 1.0\n[sensors]\non = 0.5\n")
    names = dict(plants, bad_spec=tmp_path / "bad.toml", sensors_spec=tmp_path / "sensors.toml")
    argv = [a.format(**names) for a in argv]
    if argv[0] == "run":
        argv += ["--reference", "step"]
    status, out, err = run_cli(capsys, *argv, "--out", tmp_path / "out")
    assert status == 2 and out == "" and len(err.splitlines()) == 1, (status, err)
    for word in words:
        assert word in err, (word, err)
