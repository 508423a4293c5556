"""A controller is one registry entry and its C file: a P controller defined here runs through the build, the
command line and the comparison, with no other file of the project touched."""
import json

import pytest

import build_fmus
from hydroservo import controllers
from hydroservo.controllers import Controller, command_output, current_limit, measurement_inputs, reference_inputs
from hydroservo.spec import ModelSpec, real
from hydrostudies import cli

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

const hs_model hs_model_p = {"P", HS_P_N_VARIABLES, hs_p_variables, HS_P_N_REAL, HS_P_N_INTEGER, HS_P_N_STRING, 0,
                             initialize, hs_sampled_step, sample};
'''


@pytest.fixture
def p_controller(tmp_path):
    source = tmp_path / "p.c"
    source.write_text(P_LAW)
    spec = ModelSpec(name="P", description="proportional position controller i_v = K_p (y_r - y), sampled",
                     variables=(controllers.sample_period(),
                                real("K_p", "parameter", "A/m", "proportional gain", 0.1, 0.0, 1e3),
                                current_limit(), *measurement_inputs(("y",)), *reference_inputs(1),
                                command_output()),
                     sources=(str(source),))
    entry = controllers.register(Controller("p", spec, "P", "a proportional controller, for the registry's test",
                                            ("y",), 1))
    yield entry
    controllers.unregister("p")


def test_a_registered_controller_builds_runs_and_compares(p_controller, built, tmp_path):
    # the session's build, copied: the registry's new entry builds its own FMUs, and only those
    import shutil
    shutil.copytree(built["python"].parent, tmp_path / "build")
    stamp = json.loads((tmp_path / "build" / ".source-digest").read_text())
    mtimes = {f.name: f.stat().st_mtime_ns for f in (tmp_path / "build" / "fmus-native").glob("*.fmu")}
    folders = build_fmus.build(tmp_path / "build", quiet=True)
    assert {f.name: f.stat().st_mtime_ns for f in folders["native"].glob("*.fmu") if f.name != "P.fmu"} == mtimes
    assert set(json.loads((tmp_path / "build" / ".source-digest").read_text())) == set(stamp) | {"P"}
    for kind in ("python", "native"):
        assert (folders[kind] / "P.fmu").exists()
    assert (folders["ssp-native"] / "HydraulicServo_P.ssp").exists()

    for fmu_dir in (folders["python"], folders["native"]):
        assert cli.main(["run", "--controller", "p", "--reference", "step", "--t-end", "3", "--out",
                         str(tmp_path / "run"), "--fmu-dir", str(fmu_dir)]) == 0
        sidecar = json.loads((tmp_path / "run" / "p_step.json").read_text())
        assert sidecar["complete"] and sidecar["summary"]["rms_error"] < 0.05

    assert cli.main(["compare", "--out", str(tmp_path / "compare"), "--jobs", "2", "--fmu-dir",
                     str(folders["native"])]) == 0
    values = json.loads((tmp_path / "compare" / "metrics.json").read_text())["values"]
    assert set(values) == set(controllers.CONTROLLERS)  # the built-in ones and "p"
    assert "p" in values
    assert 0 < values["p"]["step"]["entire"]["MPA"] < values["pi"]["step"]["entire"]["MPA"] * 20
    report = (tmp_path / "compare" / "report.md").read_text()
    assert "a proportional controller, for the registry's test" in report and "### P, point-to-point" in report
