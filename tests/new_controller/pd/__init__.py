"""PD: a proportional-derivative position controller, i_v = sat(K_p (y_r - y) + K_d (y_r' - v)), sampled.

The folder that tests/test_new_controller.py drops into fmus/controller/ of a copy of the tree, to show
that a new controller is this folder and nothing else: its entry here, its C file ``pd.c``.  Its
derivative gain has the unit A.s/m, which hydroservo.units composes from known ones.
"""
from pathlib import Path

from hydroservo.spec import ModelSpec, real

from ..blocks import command_output, current_limit, measurement_inputs, reference_inputs, sample_period
from ..registry import Controller, Tunable

HERE = Path(__file__).resolve().parent

CONTROLLER = Controller(
    name="pd",
    tunable=(Tunable("K_p", 0.01, 1.0, "log"), Tunable("K_d", 1e-5, 1e-2, "log")),
    spec=ModelSpec(
        name="PD",
        description="PD position controller i_v = K_p e + K_d de/dt, e = y_r - y, sampled, limited to +-i_max",
        variables=(
            sample_period(),
            real("K_p", "parameter", "A/m", "proportional gain", 0.1, 0.0, 1e3),
            real("K_d", "parameter", "A.s/m", "derivative gain", 5e-4, 0.0, 1.0),
            current_limit(),
            *measurement_inputs(("y", "v")),
            *reference_inputs(2),
            command_output(),
        ),
        sources=(HERE / "pd.c",),
    ),
    label="PD",
    description="PD on the measured velocity, for the test that a new controller is one folder",
)
