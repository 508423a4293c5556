"""BS2: adaptive backstepping with valve dynamics (section 4 of the paper).

Its law is derived by sympy (:mod:`.derivation`) and generated as ``bs2_law.[ch]``; ``bs2.c``
runs it each sample with the shared run-time parts of :mod:`fmus.controller.backstepping`.
:mod:`.cost` counts its operations (Table 3).
"""
from pathlib import Path

from hydroservo.spec import ModelSpec

from .. import backstepping
from ..registry import Controller

HERE = Path(__file__).resolve().parent
#: The paper's gains L (figures 8 to 10).
BS2_GAINS = (180.0, 180.0, 180.0, 350.0, 350.0)
#: Adaptation gains found by ``python -m hydrostudies.adaptation bs2`` (docs/derivation.md).
BS2_ADAPT = (1.8e-5, 2.4e-13, 1.6e-6, 1.3e-12, 2.3e-2, 2.3e-8)
BS2_GAMMA = 2.2e-5
BS2_GAMMA_B = 4.3e-19
#: The design's spool coordinates are spool_scale times the spool position and velocity (docs/derivation.md).
BS2_SPOOL_SCALE = 3e5

CONTROLLER = Controller(
    name="bs2",
    tunable=backstepping.tunables(BS2_GAINS, BS2_ADAPT, BS2_GAMMA, BS2_GAMMA_B),
    spec=ModelSpec(
        name="BS2",
        description=("Adaptive backstepping position controller with valve dynamics (section 4 of the paper), "
                     "sampled; output the valve current u / (omega_v^2 K_v)"),
        variables=backstepping.variables(
            BS2_GAINS, BS2_ADAPT, BS2_GAMMA, backstepping.VALVE_MODEL, ("y", "v", "p_L", "x_v", "v_v"), 6,
            ("m", "m/s", "m/s2", "1", "1/s"), "s3.Pa^0.5/m",
            extra_parameters=backstepping.valve_design_parameters(BS2_GAMMA_B, BS2_SPOOL_SCALE),
            extra_outputs=(backstepping.b_hat(),)),
        sources=(HERE / "bs2.c", *backstepping.SOURCES, HERE / "bs2_law.c"),
    ),
    label="BS2",
    description="adaptive backstepping with valve dynamics (section 4 of the paper)",
    derivation=f"{__name__}.derivation",
    order=2,
)
