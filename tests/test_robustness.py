"""The robustness study: its plants, its spec, rows the same on any cluster, resume that never keeps a bad row,
the report's first screen, the command line's input and output."""
import csv
import io
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim import recording as rec_io
from fmus.controller import CONTROLLERS
from fmus.plant import PLANT
from hydrostudies import cli, criteria, failures, statistics
from hydrostudies.cluster import QUIET, Cluster
from hydrostudies.robustness import Spec, StudyError, draw, plants, sample_parameters
from studies import run_study
from hydrostudies.robustness_report import RANKING

SHORT = 2.0  # s per run in the tests: the steady window (from 10 s) is then empty, "—"
FACTORS = 21  # the default spec: 20 Plant parameters and the sensors
LOW_SUPPLY = Spec.from_dict({"parameters": {"p_s": {"low": 0.25, "high": 0.4}}})  # BS2 diverges on every such plant


def _rows(out):
    with open(Path(out) / "samples.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_plants_are_a_seeded_latin_hypercube_with_the_nominal_plant_first():
    spec = Spec.read(None)
    factors = draw(spec, 41, seed=5)
    assert factors.shape == (41, FACTORS) and len(spec.factors) == FACTORS
    assert [f.nominal for f in spec.factors] == list(factors[0])  # 1 for a factor, 0 (off) for the sensors
    assert np.array_equal(factors, draw(spec, 41, seed=5)) and not np.array_equal(factors, draw(spec, 41, seed=6))
    for j, f in enumerate(spec.factors[:-1]):  # one value in each of the 40 strata of every continuous factor
        u = (np.log(factors[1:, j] / f.low) / np.log(f.high / f.low) if f.distribution == "loguniform"
             else (factors[1:, j] - f.low) / (f.high - f.low))
        assert sorted(np.floor(u * 40)) == list(range(40)), f.name
    assert {"omega_v", "D", "K_v"} <= set(spec.names) and spec.names[-1] == "sensors"
    on = factors[1:, -1]
    assert set(on) == {0.0, 1.0} and 10 <= on.sum() <= 30  # the sensor models on for about half the plants
    parameters = sample_parameters(spec, factors[3], 3, "sine", 20.0)["Plant"]
    omega_v = PLANT.variable("omega_v").start * factors[3, spec.names.index("omega_v")]
    assert parameters["M"] == 41.0 * factors[3, 0] and parameters["omega_v"] == omega_v
    assert ("noise_seed" in parameters) == (factors[3, -1] == 1.0)


def test_the_reference_varies_in_amplitude_frequency_and_holds():
    spec = Spec.from_dict({"reference": {"amplitude": {"low": 0.5, "high": 1.5}, "frequency": {"low": 0.5, "high": 2},
                                         "hold": {"low": 0.5, "high": 1.5}}})
    values = [0.6, 2.0, 1.5]
    sine = sample_parameters(spec, values, 1, "sine", 20.0)["Reference"]
    assert sine == {"amplitude": 0.6 * 0.05, "frequency": 2.0 * 0.5}
    step = sample_parameters(spec, values, 1, "step", 20.0)["Reference"]
    times = [float(x) for x in step["times"].split()]
    assert times[:3] == [1.5, 4.5, 7.5] and times[-1] < 20.0
    assert [float(x) for x in step["levels"].split()][:4] == [0.0, 0.6 * 0.05, 0.0, -0.6 * 0.05]


@pytest.mark.parametrize("table, culprit", [
    ({"parameters": {"Mx": {"low": 0.8, "high": 1.2}}}, "Plant.Mx is not a Real parameter"),
    ({"parameters": {"M": {"low": 1.2, "high": 0.8}}}, "Plant.M: the bounds are reversed"),
    ({"parameters": {"M": {"low": 0.5, "high": 1000}}}, "the factor high = 1000 makes it 41000 kg, outside its"),
    ({"parameters": {"p_T": {"low": 0.5, "high": 2}}}, "Plant.p_T: its nominal value is 0"),
    ({"parameters": {"M": {"distribution": "gauss", "low": 0.9, "high": 1.1}}}, "distribution 'gauss'"),
    ({"parameters": {"M": {"low": 0.9}}}, "Plant.M: high is missing"),
    ({"parameters": {"M": {"low": 0.9, "high": 1.1, "sigma": 2}}}, "Plant.M: unknown key 'sigma'"),
    ({"parameters": {"M": {"low": True, "high": 1.2}}}, "Plant.M: low = True must be a number"),
    ({"parameters": {"M": {"low": "0.8", "high": 1.2}}}, "low = '0.8' must be a number"),
    ({"M": {"low": 0.8, "high": 1.2}}, "unknown key 'M' at its top .a parameter goes under .parameters.NAME.."),
    ({"parameters": {"M": {"low": 0.8, "high": 1.2}}, "seed": 3}, "unknown key 'seed' at its top"),
    ({"sensors": {"on": True}}, "on = True must be a number"),
    ({"sensors": {"on": 1.5}}, "must be a share"),
    ({"sensors": {"noise": 2}}, "no key 'noise'"),
    ({"reference": {"phase": {"low": 0.5, "high": 1.5}}}, "no factor 'phase'"),
    ({"parameters": {"M": {"low": 0.8, "high": 1.2}}, "failure": {"divergence": True}},
     "divergence = True must be a positive"),
    ({"parameters": {"M": {"low": 0.8, "high": 1.2}}, "failure": {"mpa": 1e-3}}, "unknown key 'mpa'"),
    ({}, "nothing to vary"),
])
def test_a_bad_spec_is_refused_naming_the_culprit(table, culprit):
    with pytest.raises(StudyError, match=culprit):
        Spec.from_dict(table)


@pytest.mark.parametrize("args, culprit", [
    (["--samples", "0"], "--samples"),
    (["--samples", "2", "--seed", "-1"], "--seed"),
    (["--samples", "2", "--seed", "1.5"], "--seed"),
    (["--samples", "3", "--design", "sobol"], "--samples 3: the Sobol design's base size 3 must be a power of 2"),
    (["--samples", "2", "--design", "grid"], "--design"),
    (["--samples", "2", "--spec", "missing.toml"], "missing.toml"),
    (["--samples", "2", "--spec", "bad.toml"], "bad.toml"),
    (["--samples", "2", "--spec", "reversed.json"], "Plant.M: the bounds are reversed"),
    (["--samples", "2", "--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9"),
    (["--samples", "2", "--engine", "fmu", "--fmu-dir", "nowhere"], "--fmu-dir: nowhere: no such folder"),
])
def test_bad_command_lines_get_one_line_naming_the_option(tmp_path, capsys, monkeypatch, args, culprit):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text("M = [")
    (tmp_path / "reversed.json").write_text(json.dumps({"parameters": {"M": {"low": 2, "high": 1}}}))
    status = cli.main(["robustness", "--out", "study", "--t-end", "1", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith("error: ") and culprit in err[0], err
    assert not (tmp_path / "study" / "samples.csv").exists()  # nothing written for a study that did not start


def test_a_design_s_bad_size_is_refused_before_its_sampler_is_imported():
    """The one-line error comes at once: before, SALib (with pandas) and scipy.stats were imported first, 2 s."""
    import subprocess
    import sys
    code = ("import sys\nfrom hydrostudies.robustness import Spec, StudyError, draw\n"
            "try:\n    draw(Spec.read(None), 3, 0, 'sobol')\nexcept StudyError as err:\n    print(err)\n"
            "print(sorted(m for m in ('SALib', 'pandas', 'scipy.stats') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out == ["--samples 3: the Sobol design's base size 3 must be a power of 2 (at least 2)", "[]"]


def test_rows_are_the_same_to_the_bit_serially_on_two_workers_and_in_any_batch(tmp_path, dask_scheduler):
    kwargs = dict(spec=Spec.read(None), samples=7, seed=3, t_end=SHORT, figures=False)
    run_study(out=tmp_path / "serial", scheduler="none", batch=3, **kwargs)
    run_study(out=tmp_path / "dask", scheduler=dask_scheduler, batch=2, **kwargs)
    run_study(out=tmp_path / "one", scheduler="none", batch=1, **kwargs)
    serial = (tmp_path / "serial" / "samples.csv").read_bytes()
    assert serial == (tmp_path / "dask" / "samples.csv").read_bytes() == (tmp_path / "one" / "samples.csv").read_bytes()
    rows = _rows(tmp_path / "serial")
    assert len(rows) == 7 * len(CONTROLLERS) * 2 and len({r["entire_MPA"] for r in rows}) == len(rows)
    assert all(r["steady_MPA"] == "nan" for r in rows)  # 2 s runs: no steady window
    assert {r["status"] for r in rows} <= set(failures.STATUSES)
    # figures=False: the tables alone (the report's figures are drawn by default, and checked below)
    assert not (tmp_path / "serial" / "figures").exists()
    assert "## Figures" not in (tmp_path / "serial" / "report.md").read_text()


def test_the_fmu_engine_gives_the_core_engines_rows_resetting_its_fmus_between_plants(native_dir, fmu_dir, tmp_path):
    kwargs = dict(spec=Spec.read(None), samples=3, seed=1, t_end=SHORT, scheduler="none", figures=False)
    run_study(out=tmp_path / "core", **kwargs)
    run_study(out=tmp_path / "native", engine="fmu", fmu_dir=native_dir, **kwargs)
    run_study(out=tmp_path / "python", engine="fmu", fmu_dir=fmu_dir, controllers=("bs2",), **kwargs)
    core = _rows(tmp_path / "core")
    assert _rows(tmp_path / "native") == core
    assert _rows(tmp_path / "python") == [r for r in core if r["controller"] == "bs2"]


def test_a_worker_resets_its_core_instances_between_runs_and_gets_a_fresh_instances_rows():
    from hydrostudies import robustness as R
    study = R.Study(Spec.read(None), 2, 2, t_end=SHORT, controllers=("bs2", "pi"))
    task = study.tasks(draw(study.spec, 2, 2, "lhs"), batch=2)[0]
    runs = [(sample, by_reference[reference], controller, reference) for sample, by_reference in task["samples"]
            for controller in task["controllers"] for reference in task["references"]]
    fresh = []
    for run in runs:
        R._PARTICIPANTS.clear()
        fresh.append(R.run_one(task, *run))
    R._PARTICIPANTS.clear()
    reused, plants_used = [], set()
    for run in runs:
        reused.append(R.run_one(task, *run))
        plants_used.add(id(R._PARTICIPANTS[("Plant", "core", task["libraries"]["Plant"], 0)]))
    assert len(plants_used) == 1  # one Plant instance served every run
    assert sorted(k[0] for k in R._PARTICIPANTS) == ["BS2", "PI", "Plant", "Reference"]
    assert [repr(r) for r in reused] == [repr(r) for r in fresh] and len({r["entire_MPA"] for r in fresh}) == 8


def test_failures_count_in_every_statistic_and_the_first_screen_says_so(tmp_path):
    summary = run_study(LOW_SUPPLY, tmp_path, samples=12, seed=3, t_end=SHORT, scheduler="none",
                    controllers=("bs1", "bs2"))
    rows = _rows(tmp_path)
    # BS2 fails on samples 1-11 (the nominal plant, sample 0, has the full supply), on both references, and nearly
    # always by diverging within the 2 s; a run at the edge whose adaptation has not overflowed by its end (which
    # the trajectories' last bits decide) fails by its tracking instead
    low = [r for r in rows if r["controller"] == "bs2" and r["sample"] != "0"]
    assert len(low) == 22 and all(r["status"] != "ok" for r in low)
    diverged = [r for r in rows if r["status"] == "diverged"]
    assert {r["controller"] for r in diverged} == {"bs2"} and len(diverged) >= 20
    assert all(r["message"].startswith("BS2 at t = ") and r["entire_MPA"] == "" and r["figure"] == "" for r in diverged)
    for (c, ref), cell in ((k, summary["controllers"][k[0]][k[1]]) for k in
                           [(c, ref) for c in ("bs1", "bs2") for ref in ("sine", "step")]):
        runs = [r for r in rows if r["controller"] == c and r["reference"] == ref]
        failed = [r["status"] != "ok" for r in runs]
        assert cell["failures"] == sum(failed) and cell["failure_ci"] == list(
            statistics.clopper_pearson(sum(failed), len(runs)))
        x = statistics.censored([float(r[RANKING]) if r[RANKING] else math.nan for r in runs], failed)
        assert cell["windows"]["entire"]["MPA"]["median"] == statistics.censored_quantile(x, 0.5)
        assert cell["windows"]["entire"]["MPA"]["p95"] == statistics.censored_quantile(x, 0.95)
    bs2 = summary["controllers"]["bs2"]["step"]
    assert bs2["failures"] == 11 and bs2["kinds"]["diverged"] >= 10 and bs2["windows"]["entire"]["MPA"]["median"] == \
        math.inf
    assert summary["best_fraction"]["bs2"]["step"]["entire"]["MPA"] <= 1 / 12  # a failed run is never best
    loaded = json.loads((tmp_path / "summary.json").read_text())  # strict JSON: NaN and inf written as null
    assert loaded["controllers"]["bs2"]["step"]["windows"]["entire"]["MPA"]["median"] is None

    report = (tmp_path / "report.md").read_text().splitlines()
    assert report[0] == "# Robustness: BS1, BS2 on 12 plants" and report[2] == "## The verdict"
    assert any("Failed runs count as worst" in line for line in report[:120])
    header = report.index("| controller | reference | failed [95 %] | MPA median [95 %] (mm) | MPA p95 [95 %] (mm) "
                          "| matters most to MPA |")
    assert header < 160  # after the verdict, before the study's description
    line = report[header + 2 + 2 + 1]  # BS2, point-to-point
    low, high = statistics.clopper_pearson(11, 12)
    assert line.startswith(f"| BS2 | point-to-point | 11/12 = 91.7 % [{100 * low:.3g}, {100 * high:.3g}] % | failed ")
    for figure in ("mpa_ecdf", "failure_rate", "failure_by_factor", "sensitivity"):
        assert (tmp_path / "figures" / f"{figure}.png").stat().st_size > 5000


def test_the_worst_case_command_reproduces_the_worst_run_and_prints_its_apa_and_mpa(tmp_path, monkeypatch, capsys):
    spec = Spec.from_dict({"parameters": {"M": {"low": 0.8, "high": 1.2}, "omega_v": {"low": 0.8, "high": 1.2}},
                           "sensors": {"on": 0.5}, "reference": {"amplitude": {"low": 0.8, "high": 1.2}}})
    summary = run_study(spec, tmp_path / "study", samples=5, seed=2, t_end=3.0, scheduler="none", controllers=("bs1",),
                    figures=False)
    worst = summary["worst"]["bs1"]
    assert worst["command"].startswith("cosim run --controller bs1 --reference")
    row = next(r for r in _rows(tmp_path / "study") if int(r["sample"]) == worst["sample"]
               and r["controller"] == "bs1" and r["reference"] == worst["reference"])
    monkeypatch.chdir(tmp_path)
    assert cli.main(shlex.split(worst["command"])[1:] + ["--out", "again"]) == 0
    line = capsys.readouterr().out
    again = rec_io.read(tmp_path / "again" / f"bs1_{worst['reference']}.csv")
    run = criteria.Run(again.time, again["y_r"] - again["y"], again["x_v"], 5e-3)
    values = criteria.run_criteria(run, 0.0)
    assert values["MPA"] == float(row[RANKING]) and values["APA"] == float(row["entire_APA"])  # to the bit
    assert f"APA {1e3 * values['APA']:.4g} mm, MPA {1e3 * values['MPA']:.4g} mm" in line


def _corrupt(path: Path) -> None:
    """An interrupted study's table as a crash leaves it: a foreign row, a row with a crash but no message, and
    the last line cut mid-write."""
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    header = next(csv.reader(io.StringIO(lines[0])))
    foreign = dict(zip(header, next(csv.reader(io.StringIO(lines[1])))))
    foreign["factor_M"] = repr(float(foreign["factor_M"]) * 1.01)
    silent = dict(zip(header, next(csv.reader(io.StringIO(lines[2])))))
    silent.update({k: "" for k in header if k.startswith(("entire_", "steady_"))}, status="diverged", message="")
    out = io.StringIO()
    writer = csv.DictWriter(out, header, lineterminator="\n")
    writer.writerows([foreign, silent])
    path.write_text(lines[0] + "".join(lines[3:]) + out.getvalue() + lines[1][: len(lines[1]) // 2])


def test_resume_checks_every_row_and_reruns_the_torn_and_foreign_ones(tmp_path):
    spec = Spec.read(None)
    whole = run_study(spec, tmp_path / "whole", samples=6, seed=4, t_end=SHORT, scheduler="none", batch=2, figures=False)

    def interrupt(done, total):
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(spec, tmp_path / "cut", samples=6, seed=4, t_end=SHORT, scheduler="none", batch=2, progress=interrupt)
    kept = _rows(tmp_path / "cut")
    assert {int(r["sample"]) for r in kept} == {0, 1, 2, 3}
    _corrupt(tmp_path / "cut" / "samples.csv")
    with pytest.raises(StudyError, match="already holds a study .3 samples done.: give --resume"):
        run_study(spec, tmp_path / "cut", samples=6, seed=4, t_end=SHORT, scheduler="none")
    with pytest.raises(StudyError, match="holds a different study .seed: 4 there, 5 here"):
        run_study(spec, tmp_path / "cut", samples=6, seed=5, t_end=SHORT, scheduler="none", resume=True)
    resumed = run_study(spec, tmp_path / "cut", samples=6, seed=4, t_end=SHORT, scheduler="none", resume=True,
                    figures=False)
    assert resumed["resumed_samples"] == 3  # sample 0 lost its rows: it is run again
    assert (tmp_path / "cut" / "samples.csv").read_bytes() == (tmp_path / "whole" / "samples.csv").read_bytes()
    assert json.dumps(resumed["controllers"]) == json.dumps(whole["controllers"])  # NaN != NaN: compare text
    assert "nan" not in resumed["worst"]["bs2of"]["command"]


def test_the_command_line_writes_nothing_but_its_summary_and_progress(tmp_path):
    """A short study (no steady window) as a user runs it, stderr not a terminal: no warning, no traceback."""
    done = subprocess.run([sys.executable, "-W", "default", "-m", "hydrostudies", "robustness", "--samples", "3",
                           "--t-end", "1.5", "--scheduler", "none", "--out", "study"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert done.stdout.count("\n") == 1 and done.stdout.startswith("robustness: 3 plants, 24 runs")


def test_progress_without_a_terminal_is_a_line_every_few_seconds():
    stream = io.StringIO()
    show = cli.progress_bar(stream, unit="plants", every=0.0)
    for k in range(5):
        show(k, 4) if k < 4 else show(4, 4)
    lines = stream.getvalue().splitlines()
    assert lines and all(line.startswith("progress: ") for line in lines) and "4/4 plants" in lines[-1]
    quiet = io.StringIO()
    show = cli.progress_bar(quiet, unit="plants", every=60.0)
    for k in range(5):
        show(k, 4)
    assert quiet.getvalue() == ""  # a study shorter than a line's interval shows none


def test_the_local_cluster_serves_no_dashboard_and_leaves_malloc_its_thresholds():
    """No dashboard; and the workers' malloc keeps its dynamic thresholds (Dask's MALLOC_TRIM_THRESHOLD_ made every
    run's arrays above 128 kB be mapped anew: 13 ms of system CPU a run), Dask's other settings kept."""
    with Cluster("local", 1) as cluster:
        scheduler = cluster._cluster.scheduler
        assert "dashboard" not in scheduler.services
        server = getattr(scheduler, "http_server", None)
        assert server is None or all(s.fileno() == -1 for s in server._sockets.values())  # closed
        environ = list(cluster.client.run(lambda: dict(os.environ)).values())[0]
        assert environ.get("MALLOC_TRIM_THRESHOLD_") == os.environ.get("MALLOC_TRIM_THRESHOLD_")
        assert environ["OMP_NUM_THREADS"] == "1"
        # and keeps quiet: no profiler sampling the workers' stacks, Dask's periodic checks spaced out
        import dask
        settings = list(cluster.client.run(lambda: {k: dask.config.get(k) for k in QUIET}).values())[0]
        assert settings == QUIET


# SIGTERM on a local cluster of one worker process (its scheduler, nanny and worker shut down as with more)
@pytest.mark.parametrize("number,where", [(signal.SIGINT, ["--scheduler", "none"]), (signal.SIGTERM, ["--workers", "1"])])
def test_ctrl_c_or_sigterm_on_the_command_line_says_where_the_rows_are(tmp_path, number, where):
    process = subprocess.Popen([sys.executable, "-m", "hydrostudies", "robustness", "--samples", "400", *where,
                                "--batch", "1", "--out", "study"], cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    csv_path = tmp_path / "study" / "samples.csv"
    deadline = time.time() + 120
    while time.time() < deadline and (not csv_path.exists() or len(csv_path.read_text().splitlines()) < 2 * 2 * len(CONTROLLERS) + 1):
        time.sleep(0.05)
    process.send_signal(number)
    _, err = process.communicate(timeout=120)
    by = "the user" if number == signal.SIGINT else "SIGTERM"
    # one line, the same for both, after the progress lines a slow start prints; no warning of a process or
    # semaphore left behind (the local cluster shut down)
    said = [line for line in err.strip().splitlines() if not line.startswith("progress: ")]
    assert process.returncode == 128 + number and len(said) == 1, err
    assert f"interrupted by {by}" in err and "--resume" in err and "leaked" not in err
    assert len(_rows(tmp_path / "study")) >= 2 * 2 * len(CONTROLLERS)


def test_a_sobol_study_runs_on_a_real_dask_scheduler_and_worker_processes(tmp_path, dask_scheduler):
    kwargs = dict(spec=Spec.read(None), samples=2, seed=9, t_end=0.5, design="sobol", controllers=("bs1", "bs2of"))
    status = cli.main(["robustness", "--scheduler", dask_scheduler, "--samples", "2", "--seed", "9", "--t-end", "0.5",
                       "--design", "sobol", "--out", str(tmp_path / "cluster"), "--batch", "4"])
    assert status == 0
    summary = run_study(out=tmp_path / "serial", scheduler="none", figures=False, **kwargs)
    assert plants("sobol", 2, kwargs["spec"]) == 1 + 2 * (FACTORS + 2) == summary["plants"]
    cluster = [r for r in _rows(tmp_path / "cluster") if r["controller"] in ("bs1", "bs2of")]
    assert cluster == _rows(tmp_path / "serial")
    sobol = summary["controllers"]["bs1"]["sine"]["sobol"]
    assert set(sobol) == set(kwargs["spec"].names) and all(math.isfinite(v["ST"]) for v in sobol.values())
    assert "Sobol indices of MPA" in (tmp_path / "serial" / "report.md").read_text()


def test_a_study_survives_a_worker_killed_in_the_middle(tmp_path):
    from distributed import Client, LocalCluster
    spec = Spec.read(None)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0")
    try:
        with Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
        killed = []

        def kill_one(done, total):
            if done >= 2 and not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        summary = run_study(spec, tmp_path / "cluster", samples=12, seed=7, t_end=SHORT,
                        scheduler=cluster.scheduler_address, batch=1, progress=kill_one, figures=False)
    finally:
        cluster.close()
    assert killed and summary["runs"] == 12 * 2 * len(CONTROLLERS)
    run_study(spec, tmp_path / "serial", samples=12, seed=7, t_end=SHORT, scheduler="none", figures=False)
    assert (tmp_path / "cluster" / "samples.csv").read_bytes() == (tmp_path / "serial" / "samples.csv").read_bytes()


def test_parquet_is_an_optional_second_copy_of_the_rows_and_the_csv_stays_byte_for_byte(tmp_path):
    import pyarrow.parquet as pq
    spec = Spec.read(None)
    kwargs = dict(samples=3, seed=5, t_end=SHORT, scheduler="none", figures=False)
    run_study(spec, tmp_path / "csv", **kwargs)
    run_study(spec, tmp_path / "both", parquet=True, **kwargs)
    assert (tmp_path / "both" / "samples.csv").read_bytes() == (tmp_path / "csv" / "samples.csv").read_bytes()
    assert not (tmp_path / "csv" / "samples.parquet").exists()
    table = pq.read_table(tmp_path / "both" / "samples.parquet").to_pylist()
    rows = _rows(tmp_path / "both")
    assert len(table) == len(rows) == 3 * 2 * len(CONTROLLERS)
    for ours, theirs in zip(rows, table):
        assert theirs["sample"] == int(ours["sample"]) and theirs["controller"] == ours["controller"]
        for key, text in ours.items():
            if key not in ("sample", "controller", "reference", "status", "message"):
                if text == "":
                    assert theirs[key] is None, key
                else:
                    assert theirs[key] == float(text) or (math.isnan(theirs[key]) and math.isnan(float(text))), key
