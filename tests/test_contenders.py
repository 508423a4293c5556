"""Your controller on the bench: controller FMUs from outside the project's build in run, compare, robustness and
tune, wired by name (or by a map), refused in one line where they cannot be, isolated where they fail.

The FMUs are built here (tests/foreign/build.py): a hand-written PD in C as FMI 2.0 and 3.0 FMUs (with variants
that need a map, declare a wrong unit, have a port the loop lacks, are Model Exchange only, fail at t = 0.5 s
with an error, a segmentation fault or a hang), and the pythonfmu PD of examples/.
"""
import csv
import json
import shutil

import numpy as np
import pytest

from cosim import recording as rec_io
from foreign.build import MAPPED_MAP, c_fmu, python_fmu, without_binary
from hydrostudies import cli
from hydrostudies.contenders import Contender, ContenderError, declared_space, resolve

#: A short run: 1 s holds the first step of the point-to-point reference and the faults at 0.5 s.
SHORT = "1"


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    """name -> the path of each foreign FMU (and the map of the mapped ones)."""
    folder = tmp_path_factory.mktemp("foreign")
    out = {f"{variant}{version}": c_fmu(folder, version, variant)
           for version in (2, 3) for variant in ("standard", "mapped")}
    for variant in ("wrong_unit", "missing_port", "model_exchange", "error", "segfault", "hang"):
        out[variant] = c_fmu(folder, 2, variant)
    out["error3"] = c_fmu(folder, 3, "error")
    out["segfault3"] = c_fmu(folder, 3, "segfault")
    out["python"] = python_fmu(folder / "python")
    out["windows"] = without_binary(out["standard2"], folder)
    (folder / "map.toml").write_text(MAPPED_MAP)
    out["map"] = folder / "map.toml"
    return out


def run_cli(capsys, *argv):
    status = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


# -- refused in one line, naming the FMU and the port ---------------------------------------------------------

@pytest.mark.parametrize("case, words", [
    ("wrong_unit", ["PD2_wrong_unit.fmu", "y_m", "'mm'", "'m'", "--map"]),
    ("missing_port", ["PD2_missing_port.fmu", "input F_load has no source"]),
    ("model_exchange", ["PD2_model_exchange.fmu", "Model Exchange", "co-simulation"]),
    ("windows", ["PD2_standard_windows.fmu", "no binary for this platform", "win64"]),
    ("mapped2", ["PD2_mapped.fmu", "not a controller", "no output i_v"]),  # its names need the map
])
def test_a_controller_the_loop_cannot_wire_is_refused_in_one_line(foreign, capsys, tmp_path, case, words):
    status, out, err = run_cli(capsys, "run", "--controller", foreign[case], "--reference", "step", "--engine",
                               "core", "--t-end", SHORT, "--out", tmp_path)
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and not out, err
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert not list(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("command", ["compare", "robustness", "tune"])
def test_every_command_refuses_what_run_refuses(foreign, capsys, tmp_path, command):
    extra = {"robustness": ["--samples", "2"], "tune": ["--budget", "20"]}.get(command, [])
    for case, word in (("wrong_unit", "'mm'"), ("missing_port", "F_load")):
        status, out, err = run_cli(capsys, command, "--controller", foreign[case], *extra, "--out", tmp_path / case)
        assert status == 2 and len(err.strip().splitlines()) == 1 and word in err, err
        assert not (tmp_path / case).exists()


def test_a_map_belongs_to_the_controller_it_follows(foreign, capsys, tmp_path):
    status, _, err = run_cli(capsys, "robustness", "--map", foreign["map"], "--controller", foreign["mapped2"],
                             "--samples", "2", "--out", tmp_path)
    assert status == 2 and "give it after the --controller FMU it maps" in err
    status, _, err = run_cli(capsys, "compare", "--controller", foreign["mapped2"], "--map", foreign["map"], "--map",
                             foreign["map"], "--out", tmp_path)
    assert status == 2 and "has a map already" in err


def test_files_that_are_no_controller_fmu_are_refused_in_one_line(foreign, built, capsys, tmp_path):
    text = tmp_path / "notes.fmu"
    text.write_text("not a zip")
    for path, word in ((text, "not an FMU"), (built["native"] / "Plant.fmu", "no output i_v"),
                       (tmp_path / "missing.fmu", "no such file")):
        status, _, err = run_cli(capsys, "run", "--controller", path, "--reference", "step", "--out", tmp_path / "o")
        assert status == 2 and len(err.strip().splitlines()) == 1 and word in err, err


@pytest.mark.parametrize("entry, words", [
    ('nowhere = "y_m"', ["nowhere", "has no variable"]),
    ('pos = "y"', ["pos", "no signal 'y'"]),
    ('pos = {name = "y_m", scale = 0}', ["pos", "scale = 0"]),
    ('pos = "y_m"\nvel = "y_m"', ["vel", "maps to 'y_m' already"]),
    ('cmd = "y_r"', ["cmd", "output maps to i_v"]),
])
def test_a_bad_map_is_refused_naming_its_entry(foreign, capsys, tmp_path, entry, words):
    bad = tmp_path / "bad.toml"
    bad.write_text(entry + "\n")
    status, _, err = run_cli(capsys, "run", "--controller", foreign["mapped2"], "--map", bad, "--reference", "step",
                             "--out", tmp_path / "o")
    assert status == 2 and len(err.strip().splitlines()) == 1 and str(bad) in err, err
    for word in words:
        assert word in err, (word, err)


def test_a_map_without_scale_still_checks_the_unit(foreign, tmp_path):
    unscaled = tmp_path / "unscaled.toml"
    unscaled.write_text(MAPPED_MAP.replace('pos = {name = "y_m", scale = 0.001}', 'pos = "y_m"'))
    with pytest.raises(ContenderError, match=r"port pos is declared in 'mm', the loop's y_m in 'm'"):
        resolve(str(foreign["mapped2"]), unscaled)


# -- run: wired by name, the same bits as the built-in loop ---------------------------------------------------

def test_our_own_controller_fmu_under_another_name_gives_the_built_in_loops_bits(native_dir, capsys, tmp_path):
    mine = tmp_path / "MyPI.fmu"
    shutil.copy(native_dir / "PI.fmu", mine)
    for controller, folder in (("pi", "builtin"), (mine, "foreign")):
        status, out, err = run_cli(capsys, "run", "--controller", controller, "--reference", "step", "--engine",
                                   "core", "--t-end", "2", "--out", tmp_path / folder)
        assert status == 0, err
    a, b = rec_io.read(tmp_path / "builtin" / "pi_step.csv"), rec_io.read(tmp_path / "foreign" / "MyPI_step.csv")
    assert a.names() == b.names() and np.array_equal(a.data, b.data)
    sidecar = json.loads((tmp_path / "foreign" / "MyPI_step.json").read_text())
    assert sidecar["complete"] and sidecar["scenario"]["controller_file"] == str(mine.resolve())


def test_fmi2_fmi3_pythonfmu_and_a_mapped_fmu_run_the_same_controller(foreign, capsys, tmp_path):
    """One PD five ways: the same C as FMI 2 and FMI 3 to the bit; with mm, mA and another sample-period name
    through the map to rounding; the pythonfmu PD of examples/ to rounding."""
    runs = {}
    for key, extra in (("standard2", []), ("standard3", []), ("mapped2", ["--map", foreign["map"]]),
                       ("mapped3", ["--map", foreign["map"]]), ("python", [])):
        status, out, err = run_cli(capsys, "run", "--controller", foreign[key], *extra, "--reference", "sine",
                                   "--engine", "core", "--t-end", SHORT, "--out", tmp_path / key)
        assert status == 0, err
        runs[key] = rec_io.read(next((tmp_path / key).glob("*.csv")))
    y, i_v = runs["standard2"]["y"], runs["standard2"]["i_v"]
    assert np.abs(i_v).max() > 1e-4  # it moved the spool (its limit is 5 mA)
    assert np.array_equal(runs["standard3"]["y"], y)
    for key in ("mapped2", "mapped3", "python"):
        assert np.allclose(runs[key]["y"], y, rtol=1e-9, atol=1e-12), key
        assert np.allclose(runs[key]["i_v"], i_v, rtol=1e-9, atol=1e-12), key


# -- faults in a foreign binary: the run fails, what it recorded is kept, nothing else is lost -----------------

@pytest.mark.parametrize("case, words", [
    ("error", ["PD2_error at t = 0.5 s", "injected fault"]),
    ("segfault3", ["PD3_segfault.fmu crashed", "SIGSEGV"]),
    ("hang", ["PD2_hang.fmu hung", "time limit of 5 s"]),
])
def test_a_foreign_fmus_fault_fails_its_run_with_its_message_and_keeps_the_rows(foreign, capsys, tmp_path, case,
                                                                              words):
    status, out, err = run_cli(capsys, "run", "--controller", foreign[case], "--reference", "step", "--engine",
                               "core", "--t-end", SHORT, "--out", tmp_path, "--run-timeout", "5")
    lines = err.strip().splitlines()
    assert status == 1 and len(lines) == 1, err
    for word in words:
        assert word in lines[0], (word, lines[0])
    csv_path = next(tmp_path.glob("*.csv"))
    text = csv_path.read_text()
    # the header and the rows written before the fault, no torn row (a crash loses the rows its writer thread had
    # not yet written: on a loaded machine it may be none)
    assert text.startswith("time [s],") and text.endswith("\n")
    rows = list(csv.reader(text.splitlines()))
    assert all(len(r) == len(rows[0]) for r in rows) and (len(rows) == 1 or float(rows[-1][0]) <= 0.5 + 1e-9)
    assert f"kept {len(rows) - 1} rows" in lines[0]
    sidecar = json.loads(csv_path.with_suffix(".json").read_text())
    assert sidecar["complete"] is False and words[0].split(" at ")[0] in sidecar["error"]


# -- compare, robustness, tune ----------------------------------------------------------------------------------

def test_compare_puts_foreign_controllers_beside_the_built_in_ones_with_their_provenance(foreign, capsys, tmp_path):
    status, out, err = run_cli(capsys, "compare", "--controller", "pi", "--controller", foreign["python"],
                               "--controller", foreign["segfault"], "--engine", "core", "--jobs", "2", "--out",
                               tmp_path, "--plants", "2", "--no-figures")  # tests/test_duty_cycle.py's draws them
    assert status == 1  # the segfaulting FMU's runs failed; the comparison is whole
    assert "PD2_segfault" in err and "SIGSEGV" in err
    assert "compared PI, PD, PD2_segfault in 18 runs; the paper's claims not judged (they need PI, BS1 and BS2" in out
    report = (tmp_path / "report.md").read_text()
    digest = Contender.from_plain(resolve(str(foreign["python"])).plain()).sha256
    assert "| PD.fmu | " + digest[:12] in report and "PythonFMU" in report
    assert "a hand-written PD controller (a foreign FMU: PD2_segfault.fmu, FMI 2.0" in report
    assert "PI with anti-windup" in report  # the built-in's own text; a foreign one's from its modelDescription
    assert "## Runs that failed" in report and "SIGSEGV" in report
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["provenance"]["PD"]["sha256"] == digest and metrics["provenance"]["PD"]["fmi_version"] == "2.0"
    pd = metrics["values"]["PD"]["step"]["entire"]
    assert 0 < pd["MPA"] < pd["APA"] < 0.05
    assert (tmp_path / "runs" / "PD_step.csv").stat().st_size > 0
    # the paired study's verdict opens the report; the nominal tables follow
    first_screen = report[:report.index("## On the nominal plant")]
    assert "## The verdict" in first_screen and "Every controller on the same 2 plants" in first_screen
    assert "### Spec curves" in first_screen and "Failures (losses of control) by kind" in first_screen
    assert "The curves:" not in first_screen and not (tmp_path / "study" / "figures").exists()  # none drawn
    assert "| PD2_segfault | 2 `fmu_crashed` | 2 `fmu_crashed` |" in first_screen
    assert "the paper’s criterion" in report and "CI ranks " in report
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["controllers"]["PD"]["provenance"]["model"] == "PD"
    assert summary["plants"] == 2
    pair = summary["verdict"]["pairs"]["step/entire_MPA/PD/PD2_segfault"]
    assert pair["share"] == 1.0 and pair["plants"] == 2  # a run that kept control beats every crash
    assert {f["job"] for f in summary["failed"]} == {f"PD2_segfault_{r}{v}" for r in ("sine", "step")
                                                     for v in ("", "_reduced_supply", "_sensors")}


def test_robustness_runs_foreign_controllers_on_the_same_plants_in_process_and_on_a_cluster(foreign, tmp_path,
                                                                                           dask_scheduler):
    from hydrostudies.contenders import bench
    from hydrostudies.robustness import Spec
    from studies import run_study
    spec = Spec.read(None)
    rows = {}
    for name, where, extra in (("none", "none", [str(foreign["python"]), [str(foreign["mapped3"]), foreign["map"]]]),
                               ("cluster", dask_scheduler, [str(foreign["hang"])])):
        contenders = bench(["pi", str(foreign["standard2"]), str(foreign["error3"]), str(foreign["segfault"]), *extra])
        out = tmp_path / name
        summary = run_study(spec, out, samples=2, seed=3, engine="core", scheduler=where, workers=2, t_end=1.0, batch=1,
                        controllers=contenders, references=("step",), figures=False, run_timeout=3.0)
        with open(out / "samples.csv") as f:
            rows[name] = list(csv.DictReader(f))
        by = {(r["controller"], r["sample"]): r for r in rows[name]}
        for sample in ("0", "1"):
            assert by[("PD3_error", sample)]["status"] == "fmu_error"
            assert "injected fault" in by[("PD3_error", sample)]["message"]
            assert by[("PD2_segfault", sample)]["status"] == "fmu_crashed"
            assert "SIGSEGV" in by[("PD2_segfault", sample)]["message"]
            assert by[("PD2_standard", sample)]["entire_MPA"] != ""
            # common random numbers: every controller on the sample's plant, factor for factor
            factors = [k for k in by[("pi", sample)] if k.startswith("factor_")]
            assert all(by[(c, sample)][k] == by[("pi", sample)][k] for c in ("PD2_standard", "PD2_segfault")
                       for k in factors)
            if name == "cluster":
                assert by[("PD2_hang", sample)]["status"] == "fmu_hung"
            else:  # the same PD through pythonfmu, and in mm and mA through its map: the same run to rounding
                for other in ("PD", "PD3_mapped"):
                    assert by[(other, sample)]["status"] == by[("PD2_standard", sample)]["status"]
                    assert float(by[(other, sample)]["entire_MPA"]) == pytest.approx(
                        float(by[("PD2_standard", sample)]["entire_MPA"]), rel=1e-9)
        assert summary["provenance"]["PD2_standard"]["file"] == "PD2_standard.fmu"
        assert summary["provenance"]["PD2_standard"]["sha256"] == resolve(str(foreign["standard2"])).sha256
        assert "| PD2_standard | a hand-written PD controller" in (out / "report.md").read_text()
    # the same rows whatever runs them (those of the controllers both studies ran)
    both = {"pi", "PD2_standard", "PD3_error", "PD2_segfault"}
    assert [r for r in rows["cluster"] if r["controller"] in both] == [r for r in rows["none"] if r["controller"] in both]


def test_a_foreign_fmus_space_comes_from_its_declared_ranges_or_from_a_space_file(foreign, tmp_path):
    from fmpy import read_model_description
    space = {t.name: t for t in declared_space(read_model_description(str(foreign["standard2"])), "T_s")}
    assert "T_s" not in space  # the sample period is the master's
    assert (space["K_p"].low, space["K_p"].high, space["K_p"].scale) == (1e-3, 10.0, "log")
    assert (space["K_d"].low, space["K_d"].high, space["K_d"].scale) == (0.0, 0.1, "linear")
    assert resolve(str(foreign["python"])).tunables == ()  # pythonfmu declares no ranges
    chosen = tmp_path / "space.toml"
    chosen.write_text('K_p = {low = 0.01, high = 1.0, scale = "log"}\n')
    assert [t.name for t in resolve(str(foreign["python"]), space_file=chosen).tunables] == ["K_p"]
    beyond = tmp_path / "beyond.toml"
    beyond.write_text('K_p = {low = 1e-4, high = 1.0, scale = "log"}\n')
    with pytest.raises(ContenderError, match="beyond its declared range"):
        resolve(str(foreign["standard2"]), space_file=beyond)


def test_tune_searches_a_foreign_fmu_with_the_built_in_optimiser(foreign, capsys, tmp_path):
    chosen = tmp_path / "space.toml"
    chosen.write_text('K_p = {low = 0.01, high = 1.0, scale = "log"}\nK_d = {low = 1e-5, high = 1e-2, scale = "log"}\n')
    status, out, err = run_cli(capsys, "tune", "--controller", foreign["standard3"], "--space", chosen, "--budget",
                               "20", "--plants", "0", "--seeds", "1", "--t-end", SHORT, "--scheduler", "none",
                               "--out", tmp_path / "tune")
    assert status == 0, err
    result = json.loads((tmp_path / "tune" / "PD3_standard.json").read_text())
    assert result["provenance"]["file"] == "PD3_standard.fmu" and result["provenance"]["fmi_version"] == "3.0"
    assert [s["name"] for s in result["space"]] == ["K_p", "K_d"] and result["evaluations"] == 20
    history = result["seeds"][0]["history"]
    assert history[0]["values"] == {"K_p": 0.1, "K_d": 0.0005}  # its defaults, evaluated first
    feasible = [h["objective"] for h in history if h["feasible"]]
    assert feasible and result["objective_tuned"] == min(feasible)
    toml = (tmp_path / "tune" / "PD3_standard.toml").read_text()
    assert "[PD3_standard]" in toml and "K_p = " in toml
    # what it wrote is what --params reads, in a run of that FMU
    status, out, err = run_cli(capsys, "run", "--controller", foreign["standard3"], "--params",
                               tmp_path / "tune" / "PD3_standard.toml", "--reference", "step", "--engine", "core",
                               "--t-end", SHORT, "--out", tmp_path / "tuned")
    assert status == 0, err


def test_the_readme_example_tunes_with_its_space_file(foreign, capsys, tmp_path):
    from foreign.build import ROOT
    status, out, err = run_cli(capsys, "tune", "--controller", foreign["python"], "--space",
                               ROOT / "examples" / "pd_controller" / "space.toml", "--budget", "20", "--plants", "0",
                               "--seeds", "1", "--t-end", SHORT, "--scheduler", "none", "--out", tmp_path)
    assert status == 0 and out.startswith("tune PD: MPA "), err
    result = json.loads((tmp_path / "PD.json").read_text())
    assert result["provenance"]["generation_tool"].startswith("PythonFMU") and result["evaluations"] == 20


def test_a_shipped_fmu_runs_where_its_file_is_not(foreign, tmp_path):
    """A task carries a foreign FMU's bytes: a worker that lacks the file writes them to its cache, once."""
    copy = tmp_path / "Shipped.fmu"
    shutil.copy(foreign["standard2"], copy)
    plain = resolve(str(copy)).plain(ship=True)
    copy.unlink()
    again = Contender.from_plain(plain)
    assert again.path != str(copy) and resolve(again.path).sha256 == plain["sha256"]
    plain["bytes"] = plain["bytes"][:-1] + b"x"
    plain["sha256"] = "0" * 64
    with pytest.raises(ContenderError, match="not those of its sha256"):
        Contender.from_plain(plain)
