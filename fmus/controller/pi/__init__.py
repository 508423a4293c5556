"""PI: the PI position controller with anti-windup, its gains tuned on the design model (docs/pi_tuning.md).

Its C file is ``pi.c``; :mod:`.tuning` is the procedure that chose its published gains.
"""
from pathlib import Path

from hydroservo.spec import ModelSpec, real

from ..blocks import I_MAX, command_output, diagnostic, measurement_inputs, reference_inputs, sample_period
from ..registry import Controller, Tunable

HERE = Path(__file__).resolve().parent
#: Gains found by ``python -m fmus.controller.pi.tuning`` (docs/pi_tuning.md); tests/test_tuning.py reruns it.
PI_GAINS = {"K_p": 0.095849, "K_i": 0.0453148}

CONTROLLER = Controller(
    name="pi",
    tunable=(Tunable("K_p", 0.01, 1.0, "log"), Tunable("K_i", 1e-3, 10.0, "log")),
    spec=ModelSpec(
        name="PI",
        description="PI position controller i_v = K_p e + K_i int(e), e = y_r - y, sampled, with anti-windup",
        variables=(
            sample_period(),
            real("K_p", "parameter", "A/m", "proportional gain", PI_GAINS["K_p"], 0.0, 1e3),
            real("K_i", "parameter", "A/(m.s)", "integral gain", PI_GAINS["K_i"], 0.0, 1e4),
            real("i_max", "parameter", "A", "current limit (anti-windup): the current of the 5 mm spool limit",
                 I_MAX, 1e-6, 1.0),
            *measurement_inputs(("y",)),
            *reference_inputs(1),
            command_output(),
            diagnostic("e", "m", "tracking error y_r - y at the last sample", -20.0, 20.0),
            diagnostic("e_int", "m.s", "integral of the tracking error", -1e6, 1e6),
        ),
        sources=(HERE / "pi.c",),
    ),
    label="PI",
    description="PI with anti-windup, gains tuned on the uncertain design model (docs/pi_tuning.md)",
    order=0,
)
