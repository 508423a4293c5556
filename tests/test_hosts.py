"""The pythonfmu FMUs in Python hosts other than this project's: a bare environment of fmpy and numpy on Python
3.11, 3.12 and 3.13, several FMUs and two builds in one process, fmpy's defaults; and in this process, our master
and libcosim mixing builds and packages."""
import hashlib
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fmus.controller import CONTROLLERS
from hydrostudies import criteria
from hydrostudies.scenarios import Scenario, spool_limit

HERE = Path(__file__).resolve().parent
VERSIONS = ("3.11", "3.12", "3.13")
CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hydroservo" / "hosts"
#: the other build's Plant differs from this build's in one default
from conftest import OTHER_MASS


def host_environment(version: str) -> Path:
    """The bare environment of ``version`` with fmpy and numpy only (tools/test-hosts.sh makes it, once)."""
    folder = CACHE / f"py{version}"
    if not (folder / ".ready").exists():
        subprocess.run([str(HERE.parent / "tools" / "test-hosts.sh")], check=True, timeout=900)
    return folder / "bin" / "python"


@pytest.fixture(scope="module")
def other_python(other_build):
    """The pythonfmu set of the second build (conftest.other_build)."""
    return other_build["python"]


def loop_digest(fmu_dir) -> dict:
    """The host script's digest of the 2 s BS2 loop (the Plant's outputs), from our master's run of the same loop."""
    rec = Scenario("bs2", "sine", t_end=2.0, fmu_dir=fmu_dir).run()
    names = sorted(s.name for s in rec.signals if s.fmu == "Plant")
    digest = hashlib.sha256()
    for k in range(1, len(rec.time)):
        digest.update(np.array([rec[n][k] for n in names]).tobytes())
    return {"digest": digest.hexdigest(), "y": float(rec["y"][-1])}


@pytest.mark.parametrize("version", VERSIONS)
def test_a_bare_python_host_runs_any_fmus_in_any_order_and_two_builds(fmu_dir, other_python, version):
    python = host_environment(version)
    names = ["Plant", "Reference", *(c.fmu for c in CONTROLLERS.values())]
    result = subprocess.run([str(python), str(HERE / "hosts" / "python_host.py"), str(fmu_dir), str(other_python),
                             ",".join(names)], capture_output=True, text=True, timeout=600, cwd=str(CACHE))
    assert result.returncode == 0, result.stderr[-3000:]
    out = json.loads(result.stdout.splitlines()[-1])
    assert out["python"].startswith(version) and not out["project_importable"]
    failures = {k: v["error"] for group in ("defaults", "pairs", "builds") for k, v in out[group].items()
                if not v["ok"]}
    assert not failures
    assert len(out["pairs"]) == len(names) * (len(names) - 1)
    ours, theirs, ours_again = out["builds"]["simulate_fmu"]["value"]
    assert ours == ours_again and ours != theirs  # each build ran its own defaults
    a, b = out["builds"]["fmu2slave"]["value"]
    assert a != b
    # the same binary core: the loop is bit for bit our master's, whatever the Python version
    assert out["loop"]["ok"], out["loop"]
    assert out["loop"]["value"] == loop_digest(fmu_dir)


def test_our_master_mixes_builds_and_fmus_in_one_process(fmu_dir, native_dir, other_python):
    def y(parameters=None, plant_dir=None, controller="pi"):
        scenario = Scenario(controller, "step", t_end=2.0, fmu_dir=fmu_dir, parameters=parameters or {})
        participants = scenario.participants()
        if plant_dir is not None:
            from cosim.participant import FmuParticipant
            participants[-1] = FmuParticipant("Plant", plant_dir / "Plant.fmu", scenario.parameter_sets()["Plant"])
        from cosim.master import CoSimulation
        return CoSimulation(participants, 1e-3).run(2.0)["y"]
    this = y()
    other = y(plant_dir=other_python)
    assert not np.array_equal(this, other)
    assert np.array_equal(y(plant_dir=other_python), other)
    assert np.array_equal(y(parameters={"Plant": {"M": OTHER_MASS}}), other)  # the other build is its default
    assert np.array_equal(y(plant_dir=native_dir), this)
    assert np.array_equal(y(), this)


def test_libcosim_runs_one_package_after_another_in_one_process(built, tmp_path):
    from cosim.peers import run_libcosim
    runs = {}
    for stem in ("PI", "BS1", "BS2", "PI"):
        runs.setdefault(stem, []).append(run_libcosim(built["ssp"] / f"HydraulicServo_{stem}.ssp", 1.0, 1e-3,
                                                      ["Plant.y"])["Plant.y"])
    assert np.array_equal(runs["PI"][0], runs["PI"][1])
    assert not np.array_equal(runs["PI"][0], runs["BS1"][0])


@pytest.mark.parametrize("controller,step", [("pi", 2e-3), ("pi", 5e-3), ("bs1", 2e-3), ("bs1", 5e-3), ("bs2", 2e-3)])
def test_a_loop_with_communication_steps_longer_than_the_sample_period_runs_and_tracks(fmu_dir, controller, step):
    fmu = controller.upper()
    rec = Scenario(controller, "step", step_size=step, fmu_dir=fmu_dir, parameters={fmu: {"T_s": 1e-3}}).run()
    e = rec["y_r"] - rec["y"]
    assert np.sqrt(np.mean(e ** 2)) < {"pi": 3e-3, "bs1": 2e-3, "bs2": 1e-3}[controller]
    assert np.all(np.abs(rec["i_v"]) <= 5e-3 + 1e-15)


def test_bs2_needs_its_measurements_faster_than_every_5_ms(fmu_dir):
    """BS2's valve loop (L4 = L5 = 350 /s behind the spool's 100 rad/s) does not hold with the measurements of every
    5 ms (with T_s = 5 ms too) (docs/derivation.md).  The loop that does not hold is chaotic, so whether its
    adaptation reaches a NaN before the end moves with the trajectories' last bits: it ends either with an error
    that names BS2, or at its end with control lost by the studies' own criteria (it runs away, oscillates or
    saturates); never a hang or a NaN."""
    from cosim.participant import CoSimulationError
    from hydrostudies import failures
    from hydrostudies.robustness import reference_period
    try:
        rec = Scenario("bs2", "step", step_size=5e-3, fmu_dir=fmu_dir, parameters={"BS2": {"T_s": 1e-3}}).run()
    except CoSimulationError as err:
        assert err.fmu == "BS2" and err.status == 3 and "diverged" in str(err)
        return
    assert all(np.all(np.isfinite(rec[name])) for name in ("y", "x_v", "i_v"))
    c = criteria.run_criteria(criteria.Run(rec.time, rec["y_r"] - rec["y"], rec["x_v"], spool_limit(rec)), 0.0)
    found = failures.oscillation(rec.time, rec["y_r"] - rec["y"], rec["y_r_d1"], failures.Criteria(),
                                 reference_period({}, "step"))
    status, _ = failures.judge({"APA": c["APA"], "SAT": c["SAT"], "oscillation": found.amplitude},
                               failures.Criteria())
    assert status in ("runaway", "limit_cycle", "saturated"), (status, c, found)


def test_a_sampled_controller_samples_at_its_own_clock_inside_a_long_step(fmu_dir):
    """Five samples of 1 ms inside one 5 ms step, on the inputs held at its start: the PI integrates five times."""
    from cosim.participant import FmuParticipant
    pi = FmuParticipant("PI", fmu_dir / "PI.fmu", {"K_p": 0.1, "K_i": 10.0})
    pi.start(0.0, 1.0)
    pi.set("y_r", 0.01)
    pi.do_step(0.0, 5e-3)
    vr = {p.name: p.value_reference for p in pi.output_signals()}
    i_v, e_int = pi.get_real([vr["i_v"], vr["e_int"]])
    pi.free_instance()
    assert e_int == pytest.approx(5 * 1e-3 * 0.01, rel=1e-12)
    assert i_v == pytest.approx(0.1 * 0.01 + 10.0 * 4 * 1e-3 * 0.01, rel=1e-12)  # the fifth sample's command


@pytest.mark.parametrize("kind", ["python", "native"])
def test_fmpy_simulate_with_no_options_runs_every_fmu(built, tmp_path, kind):
    """FMPy picks the communication step from the stop time (0.032 s for 20 s): every controller samples on."""
    import sys
    from fmus import specs as core_specs
    fmpy = Path(sys.executable).parent / "fmpy"
    for spec in core_specs():
        out = tmp_path / f"{spec.name}.csv"
        result = subprocess.run([str(fmpy), "simulate", str(built[kind] / f"{spec.name}.fmu"), "--output-file",
                                 str(out)], capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, (spec.name, result.stderr[-1000:])
        assert len(out.read_text().splitlines()) > 100


def test_a_bare_python_host_runs_the_fmi3_set_and_the_model_exchange_plant(built):
    """fmpy and numpy only: every FMI 3 FMU with fmpy's defaults, and the Plant as Model Exchange (FMI 2 and 3) under
    CVode with the example input, as fmpy in this process runs them."""
    from fmpy import simulate_fmu
    script = HERE / "hosts" / "python_host_fmi3.py"
    python = host_environment("3.12")
    result = subprocess.run([str(python), str(script), str(built["fmi3"]), str(built["native"]),
                             str(HERE.parent / "examples" / "plant_input.csv")],
                            capture_output=True, text=True, timeout=600, cwd=str(CACHE))
    assert result.returncode == 0, result.stderr[-3000:]
    out = json.loads(result.stdout.splitlines()[-1])
    assert not out["project_importable"]
    assert set(out["fmi3"]) == {"Plant", "Reference", *(c.fmu for c in CONTROLLERS.values())}
    ours = simulate_fmu(str(built["fmi3"] / "Plant.fmu"))
    assert out["fmi3"]["Plant"] == float(ours["y"][-1])
    assert out["me"]["fmi2"] == out["me"]["fmi3"] and out["me"]["fmi3"] > 0.05
