"""The Monte Carlo robustness study: plants, rows, determinism on Dask, resume, failures, bad input."""
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim import recording as rec_io
from hydrostudies import cli, criteria
from hydrostudies.robustness import DEFAULT_SPEC, Spec, StudyError, draw, plant_values, study
from hydrostudies.robustness_report import RANKING
from fmus.controller import CONTROLLERS

SHORT = 2.0  # s per run in the tests: the steady window (from 10 s) is then empty, "—"
LOW_SUPPLY = Spec.from_dict({"p_s": {"low": 0.25, "high": 0.4}})  # BS2 diverges on every such plant


def _rows(out):
    with open(Path(out) / "samples.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_plants_are_a_seeded_latin_hypercube_with_the_nominal_plant_first():
    spec = Spec.read(None)
    factors = draw(spec, 41, seed=5)
    assert factors.shape == (41, 16) and np.all(factors[0] == 1.0)
    assert np.array_equal(factors, draw(spec, 41, seed=5)) and not np.array_equal(factors, draw(spec, 41, seed=6))
    for j, f in enumerate(spec.factors):  # one value in each of the 40 strata of every factor
        strata = np.floor((factors[1:, j] - f.low) / (f.high - f.low) * 40)
        assert sorted(strata) == list(range(40))
    values = plant_values(spec, factors[3])
    assert values["M"] == 41.0 * factors[3, 0]
    assert set(values) == set(DEFAULT_SPEC)


def test_every_distribution_stays_within_its_bounds():
    spec = Spec.from_dict({"M": {"distribution": "loguniform", "low": 0.5, "high": 2.0},
                           "k": {"distribution": "triangular", "low": 0.7, "high": 1.1, "mode": 1.0},
                           "d": {"low": 0.9, "high": 1.1}})
    f = draw(spec, 2001, seed=1)[1:]
    assert f[:, 0].min() >= 0.5 and f[:, 0].max() <= 2.0 and abs(np.median(f[:, 0]) - 1.0) < 0.01
    assert f[:, 1].min() >= 0.7 and f[:, 1].max() <= 1.1
    from scipy.stats import loguniform, triang
    u = np.linspace(0.0, 0.999, 50)
    assert np.allclose(spec.factors[1].quantile(u), triang.ppf(u, 0.75, loc=0.7, scale=0.4), rtol=1e-12)
    assert np.allclose(spec.factors[0].quantile(u), loguniform.ppf(u, 0.5, 2.0), rtol=1e-12)


@pytest.mark.parametrize("table, culprit", [
    ({"Mx": {"low": 0.8, "high": 1.2}}, "Plant.Mx is not a Real parameter"),
    ({"M": {"low": 1.2, "high": 0.8}}, "Plant.M: the bounds are reversed"),
    ({"M": {"low": 0.5, "high": 1000}}, "Plant.M: the factor high = 1000 makes it 41000 kg, outside its physical"),
    ({"p_T": {"low": 0.5, "high": 2}}, "Plant.p_T: its nominal value is 0"),
    ({"M": {"distribution": "gauss", "low": 0.9, "high": 1.1}}, "Plant.M: distribution 'gauss'"),
    ({"M": {"low": 0.9}}, "Plant.M: high is missing"),
    ({"M": {"low": 0.9, "high": 1.1, "sigma": 2}}, "Plant.M: unknown key 'sigma'"),
    ({"friction": {"low": 0.9, "high": 1.1}}, "Plant.friction is not a Real parameter"),
    ({}, "no parameters to vary"),
])
def test_a_bad_spec_is_refused_naming_the_parameter(table, culprit):
    with pytest.raises(StudyError, match=culprit):
        Spec.from_dict(table)


@pytest.mark.parametrize("args, culprit", [
    (["--samples", "0"], "--samples"),
    (["--samples", "-3"], "--samples"),
    (["--samples", "2", "--spec", "missing.toml"], "missing.toml"),
    (["--samples", "2", "--spec", "bad.toml"], "bad.toml"),
    (["--samples", "2", "--spec", "reversed.json"], "Plant.M: the bounds are reversed"),
    (["--samples", "2", "--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9"),
    (["--samples", "2", "--engine", "fmu", "--fmu-dir", "nowhere"], "nowhere/"),
])
def test_bad_command_lines_get_one_line_and_a_non_zero_status(tmp_path, capsys, monkeypatch, args, culprit):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text("M = [")
    (tmp_path / "reversed.json").write_text(json.dumps({"parameters": {"M": {"low": 2, "high": 1}}}))
    status = cli.main(["robustness", "--out", "study", "--t-end", "1", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert status != 0 and len(err) == 1 and err[0].startswith("error: ") and culprit in err[0], err
    assert not (tmp_path / "study" / "samples.csv").exists()  # nothing written for a study that did not start


def test_rows_are_the_same_to_the_bit_serially_on_two_workers_and_in_any_batch(tmp_path):
    kwargs = dict(spec=Spec.read(None), samples=7, seed=3, t_end=SHORT)
    study(out=tmp_path / "serial", scheduler="none", batch=3, **kwargs)
    study(out=tmp_path / "dask", workers=2, batch=2, **kwargs)
    study(out=tmp_path / "one", scheduler="none", batch=1, **kwargs)
    serial = (tmp_path / "serial" / "samples.csv").read_bytes()
    assert serial == (tmp_path / "dask" / "samples.csv").read_bytes() == (tmp_path / "one" / "samples.csv").read_bytes()
    rows = _rows(tmp_path / "serial")
    assert len(rows) == 7 * len(CONTROLLERS) * 2 and len({r["entire_MPA"] for r in rows}) == len(rows)  # every run is its own
    assert all(r["steady_MPA"] == "nan" for r in rows)  # 2 s runs: no steady window


def test_the_fmu_engine_gives_the_core_engines_rows_resetting_its_fmus_between_plants(native_dir, fmu_dir, tmp_path):
    kwargs = dict(spec=Spec.read(None), samples=3, seed=1, t_end=SHORT, scheduler="none")
    study(out=tmp_path / "core", **kwargs)
    study(out=tmp_path / "native", engine="fmu", fmu_dir=native_dir, **kwargs)
    study(out=tmp_path / "python", engine="fmu", fmu_dir=fmu_dir, controllers=("bs2",), **kwargs)
    core = _rows(tmp_path / "core")
    assert _rows(tmp_path / "native") == core
    assert _rows(tmp_path / "python") == [r for r in core if r["controller"] == "bs2"]


def test_failures_are_rows_with_their_message_and_count_in_the_summary(tmp_path):
    summary = study(LOW_SUPPLY, tmp_path, samples=4, seed=3, t_end=6.0, scheduler="none")
    rows = _rows(tmp_path)
    failed = [r for r in rows if r["status"] == "failed"]
    assert {r["controller"] for r in failed} == {"bs2"} and len(failed) == 6  # samples 1-3, both references
    assert all("BS2 at t = " in r["message"] and r["entire_MPA"] == "" for r in failed)
    assert summary["controllers"]["bs2"]["step"]["failure_rate"] == 0.75
    assert summary["controllers"]["pi"]["step"]["failure_rate"] == 0.0
    assert summary["worst"]["bs2"]["failed"] and summary["worst"]["bs2"]["sample"] == 1
    best = summary["best_fraction"]
    assert sum(best[c]["step"]["entire"]["MPA"] for c in best) >= 1.0 - 1e-12  # every plant has a best
    assert best["bs2"]["step"]["entire"]["MPA"] <= 0.25  # a failed run is never best
    loaded = json.loads((tmp_path / "summary.json").read_text())  # strict JSON: NaN written as null
    assert loaded["controllers"]["bs2"]["step"]["windows"]["steady"]["MPA"]["median"] is None
    report = (tmp_path / "report.md").read_text()
    assert "not retuned per plant" in report and "75.0 % (3)" in report
    for figure in ("criteria_boxplots", "failure_rate", "sensitivity", "most_influential"):
        assert (tmp_path / "figures" / f"{figure}.png").stat().st_size > 5000


def test_the_worst_case_command_reproduces_the_worst_run(tmp_path, monkeypatch, capsys):
    summary = study(Spec.read(None), tmp_path / "study", samples=5, seed=2, t_end=12.0, scheduler="none",
                    controllers=("bs1",))
    worst = summary["worst"]["bs1"]
    assert not worst["failed"] and worst["command"].startswith("cosim run --controller bs1 --reference")
    row = next(r for r in _rows(tmp_path / "study") if int(r["sample"]) == worst["sample"]
               and r["controller"] == "bs1" and r["reference"] == worst["reference"])
    assert float(row[RANKING]) == worst[RANKING] == max(float(r[RANKING]) for r in _rows(tmp_path / "study"))
    monkeypatch.chdir(tmp_path)
    argv = worst["command"].split()[1:] + ["--out", "again"]
    assert cli.main(argv) == 0
    capsys.readouterr()
    again = rec_io.read(tmp_path / "again" / f"bs1_{worst['reference']}.csv")
    run = criteria.Run(again.time, again["y_r"] - again["y"], again["x_v"], 5e-3)
    assert criteria.run_criteria(run, 0.0)["MPA"] == worst[RANKING]  # to the bit


def test_an_interrupted_study_keeps_its_rows_and_resume_finishes_it(tmp_path):
    spec = Spec.read(None)
    whole = study(spec, tmp_path / "whole", samples=6, seed=4, t_end=SHORT, scheduler="none", batch=2)

    def interrupt(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        study(spec, tmp_path / "cut", samples=6, seed=4, t_end=SHORT, scheduler="none", batch=2, progress=interrupt)
    kept = _rows(tmp_path / "cut")
    assert len(kept) == 2 * 2 * len(CONTROLLERS) and {int(r["sample"]) for r in kept} == {0, 1}
    with pytest.raises(StudyError, match="already holds a study .2 samples done.: give --resume"):
        study(spec, tmp_path / "cut", samples=6, seed=4, t_end=SHORT, scheduler="none")
    with pytest.raises(StudyError, match="holds a different study .seed: 4 there, 5 here"):
        study(spec, tmp_path / "cut", samples=6, seed=5, t_end=SHORT, scheduler="none", resume=True)
    assert _rows(tmp_path / "cut") == kept  # refusing loses nothing
    resumed = study(spec, tmp_path / "cut", samples=6, seed=4, t_end=SHORT, scheduler="none", resume=True)
    assert resumed["resumed_samples"] == 2
    assert (tmp_path / "cut" / "samples.csv").read_bytes() == (tmp_path / "whole" / "samples.csv").read_bytes()
    assert json.dumps(resumed["controllers"]) == json.dumps(whole["controllers"])  # NaN != NaN: compare text


def test_ctrl_c_on_the_command_line_says_where_the_rows_are(tmp_path):
    process = subprocess.Popen([sys.executable, "-m", "hydrostudies", "robustness", "--samples", "400",
                                "--scheduler", "none", "--batch", "1", "--out", "study"], cwd=tmp_path,
                               stderr=subprocess.PIPE, text=True)
    csv_path = tmp_path / "study" / "samples.csv"
    deadline = time.time() + 120
    while time.time() < deadline and (not csv_path.exists() or len(csv_path.read_text().splitlines()) < 2 * 2 * len(CONTROLLERS) + 1):
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and err.strip().count("\n") == 0 and "--resume" in err
    assert len(_rows(tmp_path / "study")) >= 2 * 2 * len(CONTROLLERS)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_study_runs_on_real_dask_scheduler_and_worker_processes(tmp_path):
    dask = Path(sys.executable).parent / "dask"
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline:  # the scheduler listens once it has started
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            time.sleep(0.1)
    workers = [subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--no-dashboard",
                                 "--name", f"w{k}"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                cwd=tmp_path) for k in range(2)]
    try:
        kwargs = dict(spec=Spec.read(None), samples=4, seed=9, t_end=SHORT)
        status = cli.main(["robustness", "--scheduler", address, "--samples", "4", "--seed", "9", "--t-end",
                           str(SHORT), "--out", str(tmp_path / "cluster"), "--batch", "1"])
        assert status == 0
        study(out=tmp_path / "serial", scheduler="none", **kwargs)
        assert (tmp_path / "cluster" / "samples.csv").read_bytes() == (tmp_path / "serial" / "samples.csv").read_bytes()
    finally:
        for p in (*workers, scheduler):
            p.terminate()
        for p in (*workers, scheduler):
            p.wait(timeout=30)


def test_a_study_survives_a_worker_killed_in_the_middle(tmp_path):
    from distributed import Client, LocalCluster
    spec = Spec.read(None)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        with Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
        killed = []

        def kill_one(done, total):
            if done >= 2 and not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        summary = study(spec, tmp_path / "cluster", samples=12, seed=7, t_end=SHORT,
                        scheduler=cluster.scheduler_address, batch=1, progress=kill_one)
    finally:
        cluster.close()
    assert killed and summary["runs"] == 12 * 2 * len(CONTROLLERS)
    study(spec, tmp_path / "serial", samples=12, seed=7, t_end=SHORT, scheduler="none")
    assert (tmp_path / "cluster" / "samples.csv").read_bytes() == (tmp_path / "serial" / "samples.csv").read_bytes()
