"""The catalogue of bad input: every case gets a named error, none hangs, none returns NaN with fmi2OK.

The FMU cases are generated from the modelDescriptions of both FMU sets (every parameter
with NaN, infinities and values beyond its range, set after initialisation, or its legal
bounds; every input likewise; every output set; bad step sizes; calls out of order); the
command-line cases from the parameters of every FMU of the loop, and the command lines of
issue 13 (a bad output folder, corrupt or swapped FMUs, an impossible duration, ...).
Each runs in a forked child with a time limit (tests/catalogue.py).
"""
import collections

import pytest

import catalogue
from fmpy import read_model_description
from fmus.controller import CONTROLLERS

MODELS = ("Plant", "Reference", *(c.fmu for c in CONTROLLERS.values()))
TIMEOUT = 30.0


def _summary(failures, total):
    kinds = collections.Counter(v.split(":")[0] for _, v in failures)
    listing = "\n".join(f"{name}: {v}" for name, v in failures[:40])
    return f"{len(failures)} of {total} cases went wrong ({dict(kinds)}):\n{listing}"


@pytest.mark.parametrize("set_name", ["native", "python"])
def test_every_bad_fmi_input_gets_a_named_fmi2error(built, set_name, tmp_path):
    cases = [case for model in MODELS for case in catalogue.fmu_cases(built[set_name] / f"{model}.fmu", set_name)]
    assert len(cases) > 1000
    # each set takes every other case, the two sets between them every case once (both answer through the same
    # core and glue checks); CI's sanitizers' job (tools/sanitizers.sh) runs every case on both sets
    cases = cases[set_name == "python"::2]
    reports = catalogue.run_in_server(cases, TIMEOUT, tmp_path)
    failures = [(case.name, wrong) for case, report in zip(cases, reports)
                if (wrong := catalogue.verdict(case, report))]
    assert not failures, _summary(failures, len(cases))


def _controller_of(model):
    return next((c.name for c in CONTROLLERS.values() if c.fmu == model), "pi")


def _command_line_cases(native):
    base = ("run", "--reference", "sine", "--t-end", "0.05", "--fmu-dir", str(native))
    cases = []
    for model in MODELS:
        md = read_model_description(str(native / f"{model}.fmu"))
        loop = ("--controller", _controller_of(model))
        for v in md.modelVariables:
            if v.causality != "parameter":
                continue
            key = f"{model}.{v.name}"
            # not a number, and beyond the range, for every parameter; NaN and overflow for the Plant's
            # (the same check answers them in every model, and the FMI catalogue tries them all)
            values = {"String": ["1 x"]}.get(v.type, ["abc", "nan", "1e400"] if model == "Plant" else ["abc"])
            if v.type == "Real":
                values.append(repr(float(v.max) * 10 + 1))
            if v.type in ("Integer", "Enumeration"):
                values += ["0.5", str(2 ** 40), str(int(v.max if v.max is not None else 99) + 1)]
            for value in values:
                # a value the declaration refuses is a bad command line (exit 2); a String the model reads is
                # refused when it runs (exit 1)
                cases.append(catalogue.CommandLine(f"--set {key}={value}", (*base, *loop, "--set", f"{key}={value}"),
                                                   v.name, exit=None if v.type == "String" else 2))
    fmus = str(native)
    special = [
        ("--out below a regular file", ("--out", "afile/sub"), "afile", (("file", "afile", "text"),)),
        ("--out in /proc", ("--out", "/proc/x"), "/proc/x", ()),
        ("a corrupt Plant.fmu", ("--fmu-dir", "corrupt"), "Plant.fmu",
         (("folder_of", "corrupt", fmus), ("file", "corrupt/Plant.fmu", "garbage"))),
        ("PI.fmu copied over Plant.fmu", ("--fmu-dir", "swapped"), "Plant.fmu",
         (("folder_of", "swapped", fmus), ("copy", "swapped/Plant.fmu", f"{fmus}/PI.fmu"))),
        ("an empty FMU folder", ("--fmu-dir", "empty"), "empty", (("folder_of", "empty", "/nonexistent"),)),
        ("--t-end 1e9", ("--t-end", "1e9"), "--t-end", ()),
        ("--t-end -1", ("--t-end", "-1"), "--t-end", ()),
        ("--t-end nan", ("--t-end", "nan"), "--t-end", ()),
        ("--step-size 0", ("--step-size", "0"), "--step-size", ()),
        ("--step-size nan", ("--step-size", "nan"), "--step-size", ()),
        ("--step-size 1e-9 over 20 s", ("--t-end", "20", "--step-size", "1e-9"), "--step-size", ()),
        ("--set without a value", ("--set", "Plant.M"), "Plant.M", ()),
        ("--set of an FMU not in the loop", ("--set", "Nope.M=1"), "Nope", ()),
        ("--set of an output", ("--set", "Plant.y=0.1"), "'y'", ()),
        ("--set of an input", ("--set", "Plant.i_v=0.5"), "'i_v'", ()),
        ("p_L0 beyond supply", ("--set", "Plant.p_L0=9e6"), "p_L0", ()),
        ("tank above supply", ("--set", "Plant.p_T=9e6"), "p_T", ()),
        ("the piston starts beyond its stroke", ("--set", "Plant.y0=0.5"), "y0", ()),
        ("vapour pressure above atmospheric", ("--set", "Plant.p_vap=4e4", "--set", "Plant.p_atm=3e4"), "p_vap", ()),
        ("a number with an underscore", ("--set", "Plant.M=4_1"), "4_1", ()),
        ("a hexadecimal level", ("--reference", "step", "--set", "Reference.levels=0 0x10"), "0x10", ()),
        ("an enumeration by a wrong name", ("--set", "Plant.friction=dry"), "lugre", ()),
    ]
    # usage errors: exit 2, one line naming the option or the file
    usage = [
        ("--step-size 1e-300", ("--step-size", "1e-300"), "--step-size", ()),
        ("--step-size -1e-3 (a negative number, not an option)", ("--step-size", "-1e-3"), "--step-size", ()),
        ("a step that does not divide --t-end", ("--step-size", "0.0007"), "--t-end", ()),
        ("--fmu-dir that does not exist", ("--fmu-dir", "nowhere"), "nowhere", ()),
        ("--fmu-dir that is a file", ("--fmu-dir", "afile"), "afile", (("file", "afile", "text"),)),
        ("--out that is a file", ("--out", "afile"), "afile", (("file", "afile", "text"),)),
    ]
    for name, extra, culprit, prepare in special + usage:
        argv = ("run", "--controller", "pi", "--reference", "sine", "--t-end", "0.05", "--fmu-dir", fmus, *extra)
        wanted = 2 if name in ("a number with an underscore", "an enumeration by a wrong name") or \
            (name, extra, culprit, prepare) in usage else None
        cases.append(catalogue.CommandLine(name, argv, culprit, prepare, exit=wanted))
    for name, argv, culprit, prepare in (
            ("robustness --fmu-dir that does not exist", ("robustness", "--samples", "2", "--fmu-dir", "nowhere"),
             "nowhere", ()),
            ("robustness --fmu-dir that is a file", ("robustness", "--samples", "2", "--fmu-dir", "afile"), "afile",
             (("file", "afile", "text"),)),
            ("robustness --out that is a file", ("robustness", "--samples", "2", "--out", "afile"), "afile",
             (("file", "afile", "text"),)),
            ("robustness --resume of a folder with no study",
             ("robustness", "--samples", "2", "--t-end", "0.05", "--resume", "--out", "empty"), "empty",
             (("folder_of", "empty", "/nonexistent"),)),
            ("describe a file that is no FMU", ("describe", "afile"), "afile", (("file", "afile", "text"),)),
            ("describe a zip without a modelDescription", ("describe", "z.fmu"), "z.fmu",
             (("file", "z.fmu", "PK\x05\x06" + "\0" * 18),))):
        cases.append(catalogue.CommandLine(name, argv, culprit, prepare, exit=2))
    cases.append(catalogue.CommandLine("compare into a regular file", ("compare", "--out", "afile/x",
                                                                      "--fmu-dir", fmus),
                                       "afile", (("file", "afile", "text"),)))
    cases.append(catalogue.CommandLine("describe a missing FMU", ("describe", "missing.fmu"), "missing.fmu", exit=2))
    return cases


def test_every_bad_command_line_gets_one_named_error_line(native_dir, tmp_path):
    cases = _command_line_cases(native_dir)
    assert len(cases) > 200
    folders = [tmp_path / f"case{i}" for i in range(len(cases))]
    for folder in folders:
        folder.mkdir()
    reports = catalogue.run_in_server(cases, TIMEOUT, tmp_path / "server", folders)
    failures = [(case.name, wrong) for case, report in zip(cases, reports)
                if (wrong := catalogue.verdict(case, report))]
    assert not failures, _summary(failures, len(cases))


def test_the_harness_sees_hangs_crashes_nan_and_anonymous_errors(native_dir, tmp_path):
    plant = str(native_dir / "Plant.fmu")
    hang = catalogue.Case("hang", plant, (("init",), ("sleep", 60.0)), "x")
    fine = catalogue.Case("a good run", plant, (("init",), ("step", 0.0, 1e-3)), "x")
    reports = catalogue.run_in_server([hang, fine], 2.0, tmp_path)
    assert reports[0]["hang"] and reports[0]["seconds"] < 10
    assert catalogue.verdict(hang, reports[0]) == "hang"
    assert reports[1]["status"] == catalogue.FMI2_OK
    assert catalogue.verdict(fine, reports[1]).startswith("status 0")  # a bad case that succeeds is wrong
    bad_case = catalogue.Case("c", plant, (), "beta")
    nan_ok = {"status": 0, "call": None, "nonfinite": [["step", 0.0, 1e-3, ["y"]]], "messages": []}
    anonymous = {"status": 3, "call": "init", "nonfinite": [], "messages": ["something failed"]}
    fatal = {"status": 4, "call": "init", "nonfinite": [], "messages": ["parameter beta = 1e30"]}
    assert "non-finite" in catalogue.verdict(bad_case, nan_ok)
    assert "do not name 'beta'" in catalogue.verdict(bad_case, anonymous)
    assert "status 4" in catalogue.verdict(bad_case, fatal)
    line = catalogue.CommandLine("l", (), "M")
    assert "traceback" in catalogue.verdict(line, {"code": 1, "stdout": "", "stderr": "Traceback (most recent..."})
    assert "exit status 0" in catalogue.verdict(line, {"code": 0, "stdout": "", "stderr": "error: M"})
    assert "one error line" in catalogue.verdict(line, {"code": 1, "stdout": "", "stderr": "error: M\nmore\n"})
    assert catalogue.verdict(line, {"code": 2, "stdout": "", "stderr": "error: M is bad\n"}) is None
