"""Equal-budget tuning: the registry's space, the defaults evaluated first and never beaten by the result, the same
bytes on any number of workers, a controller of a test tuned with nothing else touched, parameter files that
every command applies and checks, and the comparison of published and tuned gains."""
import dataclasses
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fmus.controller import CONTROLLERS, Controller, Tunable, register, unregister
from fmus.controller.blocks import command_output, current_limit, measurement_inputs, reference_inputs, \
    sample_period
from hydroservo.spec import ModelSpec, real
from hydrostudies import cli
from hydrostudies.parameter_files import read_values
from hydrostudies.tune import Space, Tuning, TuneError, score, tune

ROOT = Path(__file__).resolve().parents[1]
SHORT = 2.0  # s per run


def test_every_controller_declares_its_space_and_the_unit_cube_maps_both_ways():
    for name, c in CONTROLLERS.items():
        space = Space.of(name)
        assert c.tunable, name
        defaults = space.defaults()
        u = space.unit(defaults)
        assert np.all((0 <= u) & (u <= 1)) and space.values(u) == pytest.approx(defaults, rel=1e-12)
    bs2of = {t.name for t in CONTROLLERS["bs2of"].tunable}
    assert {"L1", "L5", "Gamma1", "gamma", "omega_o", "x_w", "e_0", "projection"} <= bs2of
    assert {t.name: t.scale for t in CONTROLLERS["pi"].tunable} == {"K_p": "log", "K_i": "log"}


def test_a_failed_run_makes_a_candidate_infeasible_and_worse_than_any_feasible_one():
    ok = [{"label": "sine", "status": "ok", "value": 2e-4}, {"label": "step", "status": "ok", "value": 1e-4}]
    assert score(ok, robust=False) == pytest.approx({"objective": 1.5e-4, "feasible": True, "failed": 0.0,
                                                     "severity": 0.0, "penalised": 1.5e-4})
    bad = [ok[0], {"label": "step", "status": "limit_cycle", "value": 1e-5}]
    s = score(bad, robust=False)
    assert s["objective"] == math.inf and not s["feasible"] and s["penalised"] == 1.5
    plants = [{"label": "sine", "status": "ok", "value": v} for v in np.linspace(1e-4, 1e-3, 10)]
    assert score(plants, robust=True)["objective"] == pytest.approx(9e-4)  # the 90th percentile of 10
    plants[-1] = dict(plants[-1], status="diverged")
    assert score(plants, robust=True)["objective"] == pytest.approx(9e-4)  # 1 of 10 failed: still feasible
    plants[-2] = dict(plants[-2], status="runaway")
    assert score(plants, robust=True)["objective"] == math.inf  # the 90th percentile falls among the failures


@pytest.mark.parametrize("kwargs, culprit", [
    (dict(controller="nope"), "--controller 'nope'"),
    (dict(controller="pi", objective="RMS"), "--objective 'RMS'"),
    (dict(controller="pi", budget=3), "--budget 3"),
    (dict(controller="pi", budget_per_dim=0), "--budget-per-dim"),
    (dict(controller="pi", seeds=0), "--seeds"),
    (dict(controller="pi", plants=-1), "--plants"),
])
def test_a_bad_tuning_is_refused_naming_the_option(kwargs, culprit):
    with pytest.raises(TuneError, match=culprit):
        Tuning(**kwargs)


def test_the_same_seed_and_budget_give_the_same_bytes_on_any_number_of_workers(tmp_path, dask_scheduler):
    tuning = Tuning("pi", budget_per_dim=10, plants=2, seed=4, seeds=2, t_end=SHORT)
    serial = tune(tuning, tmp_path / "serial", scheduler="none")
    tune(tuning, tmp_path / "dask", scheduler=dask_scheduler)
    for name in ("pi.toml", "pi.json", "pi_convergence.png"):
        assert (tmp_path / "serial" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes(), name
    for s in serial["seeds"]:
        assert s["history"][0]["values"] == Space.of("pi").defaults()  # the defaults first, for every seed
        assert len(s["history"]) == 20 == s["evaluations"]  # 10 per dimension
        assert {h["phase"] for h in s["history"]} == {"global", "local"}
    assert serial["evaluations"] == 40 and [s["seed"] for s in serial["seeds"]] == [4, 5]
    assert serial["objective_tuned"] <= serial["objective_default"] or not math.isfinite(serial["objective_default"])
    assert set(serial["checks"]) == {"held_out_plants", "held_out_references"}
    assert read_values(tmp_path / "serial" / "pi.toml") == {"PI": serial["tuned"]}
    stored = json.loads((tmp_path / "serial" / "pi.json").read_text())
    assert {"seed", "budget", "space", "seeds", "objective_default", "objective_tuned", "spread"} <= set(stored)
    # the plants come from their own seed: the same whatever the optimiser's, disjoint
    search = [p["sample"] for p in stored["search_plants"]]
    held = [p["sample"] for p in stored["held_out_plants"]]
    assert len(search) == len(held) == 2 and not set(search) & set(held)
    other = tune(dataclasses.replace(tuning, seed=9, seeds=1, budget=8), tmp_path / "other", scheduler="none")
    assert other["search_plants"] == stored["search_plants"] and other["held_out_plants"] == stored["held_out_plants"]


def test_an_infeasible_plateau_has_a_slope_and_the_racing_saves_the_runs_of_a_lost_candidate():
    from hydrostudies.failures import Criteria
    from hydrostudies.tune import severity
    limits = Criteria()
    early = severity({"status": "diverged", "message": "BS2 at t = 0.4 s: diverged"}, 20.0, limits)
    late = severity({"status": "diverged", "message": "BS2 at t = 18 s: diverged"}, 20.0, limits)
    assert 0.97 < early < 1.0 and 0 < late < 0.11
    assert severity({"status": "limit_cycle", "figure": 2e-5}, 20.0, limits) == pytest.approx(0.5)
    one_failed = [{"label": "sine", "status": "ok", "value": 1e-4}, {"label": "step", "status": "diverged",
                                                                      "value": math.nan, "severity": early}]
    milder = [one_failed[0], dict(one_failed[1], severity=late)]
    both = [dict(one_failed[1], label="sine"), one_failed[1]]
    ranked = sorted([score(both, False), score(one_failed, False), score(milder, False)], key=lambda s: s["penalised"])
    assert [r["failed"] for r in ranked] == [0.5, 0.5, 1.0]  # fewer failures first
    assert ranked[0]["severity"] == late  # then the milder
    # racing: PI with a tenth of the valve's gain runs away on the first plant, and its other plants are not run
    from hydrostudies.tune import _loops, evaluate, evaluation_plants
    tuning = Tuning("pi", plants=4, seeds=1, t_end=SHORT)
    loops = _loops(evaluation_plants(4)[0], {"sine": ("sine", {}), "step": ("step", {})}, SHORT)
    for loop in loops:
        loop["parameters"]["Plant"]["K_v"] = 0.02
    result = evaluate(tuning.task({"K_p": 0.01, "K_i": 0.001}, loops))
    assert not result["feasible"] and result["skipped"] > 0 and len(result["runs"]) + result["skipped"] == 8





P_LAW = r'''/* A proportional position controller: i_v = sat(K_p (y_r - y)). */
#include "hs_component.h"
#include "p_vars.h"

static int initialize(hs_instance *c)
{
    hs_real(c)[HS_P_i_v] = 0.0;
    return HS_OK;
}

static int sample(hs_instance *c)
{
    double *r = hs_real(c);
    const double u = r[HS_P_K_p] * (r[HS_P_y_r] - r[HS_P_y_m]);
    r[HS_P_i_v] = u > r[HS_P_i_max] ? r[HS_P_i_max] : (u < -r[HS_P_i_max] ? -r[HS_P_i_max] : u);
    return HS_OK;
}

const hs_model hs_model_p = {
    .name = "P", .n_variables = HS_P_N_VARIABLES, .variables = hs_p_variables, .n_real = HS_P_N_REAL,
    .n_integer = HS_P_N_INTEGER, .n_string = HS_P_N_STRING, .initialize = initialize, .step = hs_sampled_step,
    .sample = sample,
};
'''


def p_controller(folder: Path) -> Controller:
    """The recipe: a C file in the controller's folder and one registry entry."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "p.c").write_text(P_LAW)
    spec = ModelSpec(name="P", description="proportional position controller i_v = K_p (y_r - y), sampled",
                     variables=(sample_period(), real("K_p", "parameter", "A/m", "proportional gain", 0.1, 0.0, 1e3),
                                current_limit(), *measurement_inputs(("y",)), *reference_inputs(1),
                                command_output()),
                     sources=(folder / "p.c",))
    return Controller("p", spec, "P", "a proportional controller, for the registry's test")


def git_status() -> str:
    return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT, capture_output=True,
                          text=True).stdout


def test_a_controller_defined_in_a_test_is_tuned_with_nothing_else_touched(tmp_path):
    before = git_status()
    entry = register(dataclasses.replace(p_controller(tmp_path / "p"), tunable=(Tunable("K_p", 0.02, 2.0, "log"),)))
    try:
        result = tune(Tuning("p", budget=16, plants=0, seeds=1, t_end=SHORT), tmp_path / "out", scheduler="none")
    finally:
        unregister(entry.name)
    history = result["seeds"][0]["history"]
    assert history[0]["values"] == {"K_p": 0.1} and len(history) == 16
    finite = [h["objective"] for h in history if h["feasible"]]
    assert finite and result["objective_tuned"] == min(finite)
    assert read_values(tmp_path / "out" / "p.toml") == {"P": result["tuned"]}
    assert git_status() == before


def test_parameter_files_are_applied_and_checked_by_every_command(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "gains.toml").write_text("[PI]\nK_p = 0.2\nK_i = 0.5\n")
    assert cli.main(["run", "--controller", "pi", "--reference", "step", "--t-end", "1", "--engine", "core",
                     "--params", "gains.toml", "--out", "run"]) == 0
    meta = json.loads((tmp_path / "run" / "pi_step.json").read_text())
    assert meta["scenario"]["parameters"]["PI"] == {"K_p": 0.2, "K_i": 0.5}
    capsys.readouterr()
    for text, culprit in (("[PI]\nK_p = 5000.0\n", "--params bad.toml: PI.K_p = 5000.0: 5000.0 A/m lies outside"),
                          ("[PI]\nK_p = true\n", "--params bad.toml: PI.K_p = True must be a finite number"),
                          ("[PI]\nKp = 0.1\n", "PI has no parameter 'Kp'"),
                          ("[Valve]\nK = 1.0\n", "Valve"),
                          ("[PI\n", "not valid TOML")):
        (tmp_path / "bad.toml").write_text(text)
        for command in (["run", "--controller", "pi", "--reference", "sine", "--engine", "core"],
                        ["compare", "--engine", "core"], ["robustness", "--samples", "2"]):
            status = cli.main(command + ["--params", "bad.toml"])
            err = capsys.readouterr().err.strip().splitlines()
            assert status == 2 and len(err) == 1 and culprit in err[0], (command, err)
    (tmp_path / "plant.toml").write_text("[Plant]\np_s = 4e6\n")
    assert cli.main(["robustness", "--samples", "2", "--params", "plant.toml"]) == 2
    assert "[Plant] cannot be set here" in capsys.readouterr().err


def test_a_robustness_study_runs_the_controllers_of_a_parameter_file(tmp_path):
    from hydrostudies.robustness import Spec
    from studies import run_study
    spec = Spec.from_dict({"parameters": {"M": {"low": 0.9, "high": 1.1}}})
    kwargs = dict(samples=2, seed=1, t_end=SHORT, scheduler="none", controllers=("pi",), figures=False)
    plain = run_study(spec, tmp_path / "plain", **kwargs)
    tuned = run_study(spec, tmp_path / "tuned", parameters={"PI": {"K_p": 0.2, "K_i": 0.5}}, **kwargs)
    assert plain["controllers"]["pi"]["step"]["windows"]["entire"]["MPA"]["median"] != \
        tuned["controllers"]["pi"]["step"]["windows"]["entire"]["MPA"]["median"]
    assert "--set PI.K_p=0.2" in tuned["worst"]["pi"]["command"]


def test_compare_tuned_runs_published_and_tuned_and_says_what_changes(tmp_path):
    from hydrostudies.compare import TUNED, compare
    from hydrostudies.tune import HELD_OUT
    t, results = compare(tmp_path, jobs_count=2, controllers=["pi", "bs1", "bs2"], engine="core",
                         tuned={"pi": {"K_p": 0.154, "K_i": 2.8}}, figures=False)
    assert f"pi{TUNED}" in t and not any(r["error"] for r in results)
    assert t[f"pi{TUNED}"]["step"]["entire"]["APA"] < t["pi"]["step"]["entire"]["APA"]
    held = json.loads((tmp_path / "held_out.json").read_text())
    assert set(held) == {"pi", f"pi{TUNED}", "bs1", "bs2"} and set(held["pi"]) == set(HELD_OUT)
    report = (tmp_path / "report.md").read_text()
    section = report[report.index("## Tuned with an equal budget"):]
    assert "| PI |" in section and "Ranking by MPA (entire run)" in section
    assert section.count("published gains → tuned gains") == 1
    assert sum(line.startswith("* BS") and "→" in line for line in section.splitlines()) == 7  # the seven claims
    assert "On references the tuning never saw" in section
