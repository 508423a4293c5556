"""The reference results in the FMI cross-check layout: FMPy's validator accepts the tree, and both FMU sets,
simulated by FMPy from each model's inputs and options, reproduce its reference results."""
import subprocess
import sys

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv, read_ref_opt_file

from hydrostudies.packages import cross_check_folder
from fmus import specs as core_specs

FMU_NAMES = [s.name for s in core_specs()]


def test_fmpy_accepts_the_vendor_tree(built):
    result = subprocess.run([sys.executable, "-m", "fmpy.cross_check.validate_vendor_repo", str(built["cross-check"])],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:]
    assert f"Validated {len(FMU_NAMES)} FMUs" in result.stdout and "0 problems found" in result.stdout


@pytest.mark.parametrize("kind", ["python", "native"])
@pytest.mark.parametrize("name", FMU_NAMES)
def test_the_fmu_reproduces_its_reference_result_as_fmpy_s_runner_simulates_it(built, kind, name):
    folder = cross_check_folder(built["cross-check"], name)
    options = read_ref_opt_file(str(folder / f"{name}_ref.opt"))
    inputs = read_csv(str(folder / f"{name}_in.csv")) if (folder / f"{name}_in.csv").exists() else None
    reference = read_csv(str(folder / f"{name}_ref.csv"))
    assert len(reference) <= 1001  # the runner's at most 1000 output intervals
    # what fmpy.cross_check's runner calls: the step size and stop time of the options, and no output interval
    # (fmpy takes the FMU's default step, doubled until at most 1000 intervals fit)
    result = simulate_fmu(str(built[kind] / f"{name}.fmu"), validate=False, stop_time=options["StopTime"],
                          step_size=options["StepSize"], input=inputs, output=list(reference.dtype.names[1:]))
    assert np.array_equal(result["time"], reference["time"])
    moving = 0
    for column in reference.dtype.names[1:]:
        np.testing.assert_allclose(result[column], reference[column], rtol=1e-12, atol=0.0, err_msg=column)
        moving += np.ptp(reference[column]) > 0
    assert moving >= 1  # a result that shows something: the Plant's and the Reference's several, a controller's command
