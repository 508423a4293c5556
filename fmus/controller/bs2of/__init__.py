"""BS2OF: output-feedback adaptive backstepping with valve dynamics (beyond the paper; docs/bs2of.md).

It measures the position and the load pressure only.  Its law is BS2's design re-derived by
sympy (:mod:`.derivation`, generated as ``bs2of_law.[ch]``); ``bs2of.c`` runs it on its
estimators' estimates each sample.
"""
from pathlib import Path

from hydroservo.spec import ModelSpec, real

from .. import backstepping
from ..blocks import diagnostic
from ..bs2 import BS2_ADAPT, BS2_GAINS, BS2_GAMMA, BS2_GAMMA_B, BS2_SPOOL_SCALE
from ..registry import Controller, Tunable

HERE = Path(__file__).resolve().parent
#: BS2's gains, its observer's bandwidth, the width of its smooth branch of f as a spool opening, the dead zone
#: and the projection of its adaptation (docs/bs2of.md).
BS2OF_GAINS = BS2_GAINS
#: BS2's adaptation gains, but the valve's: theta5 = -omega_v^2 adapts ten times faster and theta6 = -2 D omega_v
#: a hundred times, so that a valve other than the design's is learnt within a second (docs/bs2of.md)
BS2OF_ADAPT = (*BS2_ADAPT[:4], 10 * BS2_ADAPT[4], 100 * BS2_ADAPT[5])
#: The design model's valve: the fast, lightly damped end of a servo valve's spread (docs/bs2of.md): a valve slower
#: or better damped than its model is benign, a faster or less damped one excites the valve loop
BS2OF_VALVE = {"omega_v": (125.0, "1.25 x Table 1: the fast end of a servo valve's spread, docs/bs2of.md"),
               "D": (0.75, "0.75 x Table 1: the lightly damped end of a servo valve's spread, docs/bs2of.md")}
BS2OF_OBSERVER_BANDWIDTH = 1000.0
BS2OF_VALVE_OBSERVER_BANDWIDTH = 500.0
BS2OF_SPOOL_CORRECTION = 125.0
BS2OF_BRANCH_WIDTH = 1e-5
BS2OF_DEAD_ZONE = 5e-5
BS2OF_PROJECTION = 0.5

CONTROLLER = Controller(
    name="bs2of",
    # the backstepping gains as BS2's, and its own: the observer's bandwidth, the branch width, the dead zone and
    # the projection
    tunable=(*backstepping.tunables(BS2OF_GAINS, BS2OF_ADAPT, BS2_GAMMA, BS2_GAMMA_B),
             Tunable("omega_o", 200.0, 3000.0, "log"), Tunable("omega_p", 100.0, 2000.0, "log"),
             Tunable("x_w", 1e-6, 1e-4, "log"),
             Tunable("e_0", 1e-6, 5e-4, "log"), Tunable("projection", 0.05, 0.95)),
    spec=ModelSpec(
        name="BS2OF",
        description=("Output-feedback adaptive backstepping position controller with valve dynamics: BS2's design "
                     "on an observer's estimates of the piston velocity and the spool, measuring only the position "
                     "and the load pressure; sampled; output the valve current"),
        variables=backstepping.variables(
            BS2OF_GAINS, BS2OF_ADAPT, BS2_GAMMA, backstepping.VALVE_MODEL, ("y", "p_L"), 6,
            ("m", "m/s", "m/s2", "1", "1/s"), "s3.Pa^0.5/m",
            extra_parameters=(
                *backstepping.valve_design_parameters(BS2_GAMMA_B, BS2_SPOOL_SCALE),
                real("omega_o", "parameter", "rad/s", "bandwidth of the observer of position, velocity and "
                     "disturbance (its three poles at exp(-omega_o T_s))", BS2OF_OBSERVER_BANDWIDTH, 1.0, 1e5),
                real("omega_p", "parameter", "rad/s", "bandwidth of the observer of the spool and of the flow the model "
                     "does not explain, corrected by the measured load pressure (its four poles at exp(-omega_p T_s))",
                     BS2OF_VALVE_OBSERVER_BANDWIDTH, 1.0, 1e5),
                real("omega_s", "parameter", "rad/s", "bandwidth of the spool's correction by the measured load "
                     "pressure (two poles of the valve observer at exp(-omega_s T_s); the valve's own poles, "
                     "omega_v and D of the design model, leave the spool uncorrected)", BS2OF_SPOOL_CORRECTION, 1.0,
                     1e5),
                real("x_w", "parameter", "m", "width of the smooth branch of f, as a spool opening: "
                     "S = tanh(w / (spool_scale x_w sqrt(p_s)))", BS2OF_BRANCH_WIDTH, 1e-9, 0.1),
                real("e_0", "parameter", "m", "dead zone of the adaptation: the estimates rest while |z1| <= e_0",
                     BS2OF_DEAD_ZONE, 0.0, 1.0),
                real("projection", "parameter", "1", "each estimate is kept within this fraction of its initial "
                     "value (0: no adaptation)", BS2OF_PROJECTION, 0.0, 0.99),
            ),
            chosen=BS2OF_VALVE,
            v_description="the error part of the design's Lyapunov function, z'z/2 (design coordinates): the part "
                          "whose rate the law makes -sum L_k z_k^2 (the estimate terms are left out: the realistic "
                          "plant has no true parameter vector)",
            extra_outputs=(
                backstepping.b_hat(),
                diagnostic("v_hat", "m/s", "observer's estimate of the piston velocity", -1e3, 1e3),
                diagnostic("x_v_hat", "m", "estimate of the spool position (the valve model driven by the command, "
                           "corrected by the measured load pressure)", -0.1, 0.1),
                diagnostic("v_v_hat", "m/s", "estimate of the spool velocity", -1e3, 1e3),
                diagnostic("delta_hat", "m/s2", "observer's estimate of the acceleration the model does not explain "
                           "(friction above all)", -1e6, 1e6),
                diagnostic("delta_p_hat", "m/s3", "valve observer's estimate of the rate of the scaled load pressure "
                           "A p_L / M that the model does not explain (leakage, supply, valve gain)", -1e9, 1e9),
            )),
        sources=(HERE / "bs2of.c", *backstepping.SOURCES, HERE / "bs2of_law.c"),
    ),
    label="BS2OF",
    description=("output-feedback BS2: position and load pressure measured, velocity and spool observed; smooth "
                 "branch of f, adaptation with dead zone and projection (beyond the paper)"),
    derivation=f"{__name__}.derivation",
    order=3,
)
