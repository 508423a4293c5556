"""One core, three ways to run it: the pythonfmu FMUs, the native FMUs and the in-process core give the same
trajectories, bit for bit, for every controller and reference of the comparison."""
import numpy as np
import pytest

from fmus.controller import CONTROLLERS
from hydrostudies.scenarios import Scenario

LOOPS = [(c, r) for c in CONTROLLERS for r in ("sine", "step")]


@pytest.mark.parametrize("controller,reference", LOOPS)
def test_pythonfmu_native_and_core_runs_are_identical(fmu_dir, native_dir, controller, reference):
    runs = {"pythonfmu": Scenario(controller, reference, fmu_dir=fmu_dir).run(),
            "native": Scenario(controller, reference, fmu_dir=native_dir).run(),
            "core": Scenario(controller, reference, engine="core").run()}
    reference_run = runs["core"]
    assert np.ptp(reference_run["y"]) > 0.05  # the loop tracks a 50 mm reference
    for name, run in runs.items():
        assert [s.name for s in run.signals] == [s.name for s in reference_run.signals], name
        assert np.array_equal(run.time, reference_run.time), name
        assert np.array_equal(run.data, reference_run.data), name
