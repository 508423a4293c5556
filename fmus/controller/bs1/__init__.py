"""BS1: adaptive backstepping without valve dynamics (section 3 of the paper).

Its law is derived by sympy (:mod:`.derivation`) and generated as ``bs1_law.[ch]``; ``bs1.c``
runs it each sample with the shared run-time parts of :mod:`fmus.controller.backstepping`.
"""
from pathlib import Path

from hydroservo.spec import ModelSpec

from .. import backstepping
from ..registry import Controller

HERE = Path(__file__).resolve().parent
#: The paper's gains L (figures 5 to 7).
BS1_GAINS = (180.0, 180.0, 180.0)
#: Adaptation gains found by ``python -m hydrostudies.adaptation bs1`` (docs/derivation.md).
BS1_ADAPT = (3.9, 0.0034, 9.0e3, 0.0031)
BS1_GAMMA = 8.5e-12

CONTROLLER = Controller(
    name="bs1",
    tunable=backstepping.tunables(BS1_GAINS, BS1_ADAPT, BS1_GAMMA),
    spec=ModelSpec(
        name="BS1",
        description=("Adaptive backstepping position controller without valve dynamics (section 3 of the paper), "
                     "sampled; output the valve current"),
        variables=backstepping.variables(BS1_GAINS, BS1_ADAPT, BS1_GAMMA, backstepping.MODEL, ("y", "v", "p_L"), 4,
                                         ("m", "m/s", "m/s2"), "s3.A.Pa^0.5/m"),
        sources=(HERE / "bs1.c", *backstepping.SOURCES, HERE / "bs1_law.c"),
    ),
    label="BS1",
    description="adaptive backstepping without valve dynamics (section 3 of the paper)",
    derivation=f"{__name__}.derivation",
    order=1,
)
