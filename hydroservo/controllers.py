"""The controller registry: every controller of the project, declared once.

A :class:`Controller` says what the rest of the project needs to know:
its name on the command line, its FMU (a :class:`~hydroservo.spec.ModelSpec`
whose C file in the core implements the law), the plant outputs it measures,
how many reference derivatives it reads, and the text the reports print.
The FMU builder, the co-simulation scenarios, the comparison and the
robustness study all iterate over :data:`CONTROLLERS`; adding a controller
is one call to :func:`register` (and its C file).

Every controller is sampled the same way (``hs_sampled_step`` in ``csrc/src/component.c``): every
``T_s`` seconds it reads its measurements and references and writes its
command (the valve current ``i_v``, first output) and diagnostics.
"""
from __future__ import annotations

from dataclasses import dataclass

from . import models
from .parameters import UNCERTAINTY_FACTORS, controller_model_parameters, table_1_si
from .spec import ModelSpec, Variable, real

_T1 = table_1_si()
#: The current that puts the spool at its 5 mm limit: every controller's output limit.
I_MAX = _T1["x_v_max"] / _T1["K_v"]

#: Gains found by ``python -m hydroservo.tuning`` (docs/pi_tuning.md); tests/test_tuning.py reruns it.
PI_GAINS = {"K_p": 0.095849, "K_i": 0.0453148}
BS1_GAINS = (180.0, 180.0, 180.0)
BS2_GAINS = (180.0, 180.0, 180.0, 350.0, 350.0)
#: Adaptation gains found by ``python -m hydroservo.adaptation bs1|bs2`` (docs/derivation.md).
BS1_ADAPT = (3.9, 0.0034, 9.0e3, 0.0031)
BS1_GAMMA = 8.5e-12
BS2_ADAPT = (1.8e-5, 2.4e-13, 1.6e-6, 1.3e-12, 2.3e-2, 2.3e-8)
BS2_GAMMA = 2.2e-5
BS2_GAMMA_B = 4.3e-19
#: The design's spool coordinates are spool_scale times the spool position and velocity (docs/derivation.md).
BS2_SPOOL_SCALE = 3e5
#: BS2 keeps its branch of f while |alpha3_bar + yr3| is below this [m/s3] (docs/derivation.md).
BRANCH_BAND = 1e-6
#: BS2OF (docs/derivation.md, "BS2OF"): BS2's gains, its observer's bandwidth, the width of its smooth branch of f
#: as a spool opening, the dead zone and the projection of its adaptation.
BS2OF_GAINS = BS2_GAINS
BS2OF_ADAPT = BS2_ADAPT
BS2OF_OBSERVER_BANDWIDTH = 1000.0
BS2OF_BRANCH_WIDTH = 1e-5
BS2OF_DEAD_ZONE = 5e-5
BS2OF_PROJECTION = 0.5

THETA = (("1/s2", "-k/M"), ("1/s", "-(d + sigma_2)/M"), ("1/s2", "-4 beta A^2/(M V_t)"), ("1/s", "-4 beta c_L/V_t"),
         ("1/s2", "-omega_v^2"), ("1/s", "-2 D omega_v"))
#: Plant outputs a controller may measure, with the text of the input.
MEASURED = {"y": "measured piston position", "v": "measured piston velocity", "p_L": "measured load pressure",
            "x_v": "measured spool position", "v_v": "measured spool velocity", "p_A": "measured pressure in A",
            "p_B": "measured pressure in B"}
#: Wide enough for any estimate that has not diverged; beyond it the run ends naming the estimate.
ESTIMATE_RANGE = (-1e30, 1e30)


@dataclass(frozen=True)
class Controller:
    """One controller of the registry.

    Parameters
    ----------
    name : str
        Name on the command line (``cosim run --controller NAME``).
    spec : ModelSpec
        Its FMU: variables and the C files of the law.
    label : str
        Name in tables and figures.
    description : str
        What it is, one sentence for the reports.
    measurements : tuple of str
        The measured signals it reads: inputs ``<name>_m``, connected to the Plant's sensor outputs.
    references : int
        How many of y_r, y_r_d1, ... it reads.
    """

    name: str
    spec: ModelSpec
    label: str
    description: str
    measurements: tuple[str, ...]
    references: int

    @property
    def fmu(self) -> str:
        """The FMU's name (``PI``, ``BS2``, ...).

        Returns
        -------
        str
        """
        return self.spec.name


CONTROLLERS: dict[str, Controller] = {}


def register(controller: Controller) -> Controller:
    """Add ``controller`` to :data:`CONTROLLERS` (its name must be new).

    Returns
    -------
    Controller
        The controller, so that a module can write ``X = register(Controller(...))``.
    """
    if controller.name in CONTROLLERS:
        raise ValueError(f"a controller named {controller.name!r} is registered already")
    CONTROLLERS[controller.name] = controller
    return controller


def unregister(name: str) -> None:
    """Remove a controller (for tests that register their own)."""
    del CONTROLLERS[name]


def controller(name: str) -> Controller:
    """The registered controller called ``name``.

    Returns
    -------
    Controller
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise KeyError(f"no controller named {name!r} (registered: {', '.join(CONTROLLERS)})") from None


# -- building blocks of a controller's variables ------------------------------------

def sample_period() -> Variable:
    """The ``T_s`` parameter every sampled controller has (first variable, by convention).

    Returns
    -------
    Variable
    """
    return real("T_s", "parameter", "s", "sample period of the controller: it samples its inputs at k T_s, "
                "held across a longer communication step", 1e-3, 1e-6, 1.0)


def measurement_inputs(names) -> list[Variable]:
    """Inputs ``<name>_m`` for the measured signals ``names`` (the Plant's sensor outputs of those names).

    Returns
    -------
    list of Variable
    """
    out = []
    for name in names:
        source = models.PLANT.variable(f"{name}_m")
        out.append(real(f"{name}_m", "input", source.unit, MEASURED[name], 0.0, source.min, source.max))
    return out


def reference_inputs(count: int) -> list[Variable]:
    """Inputs y_r, y_r_d1, ... (``count`` of them), with the Reference's units and ranges.

    Returns
    -------
    list of Variable
    """
    out = []
    for source in models.REFERENCE.of("output")[:count]:
        k = source.name[-1]
        text = "reference position" if source.name == "y_r" else f"derivative {k} of the reference"
        out.append(real(source.name, "input", source.unit, text, 0.0, source.min, source.max))
    return out


def command_output() -> Variable:
    """The valve current ``i_v``, the first output of every controller.

    Returns
    -------
    Variable
    """
    return real("i_v", "output", "A", "valve current (held between samples, limited to +-i_max)", None, -1.0, 1.0,
                discrete=True)


def current_limit() -> Variable:
    """The output limit ``i_max``.

    Returns
    -------
    Variable
    """
    return real("i_max", "parameter", "A", "output limit: the current of the 5 mm spool limit", I_MAX, 1e-6, 1.0)


def design_model(names) -> list[Variable]:
    """The controller's model parameters ``names``: section 5.1's uncertain values, the plant's ranges.

    Returns
    -------
    list of Variable
    """
    star = controller_model_parameters()
    out = []
    for name in names:
        factor = UNCERTAINTY_FACTORS.get(name)
        note = f" ({factor:g} x Table 1, section 5.1)" if factor else " (Table 1)"
        out.append(models.physical(name, f"controller model: {models.PHYSICAL[name][3]}{note}", star[name]))
    return out


def diagnostic(name, unit, description, lo=ESTIMATE_RANGE[0], hi=ESTIMATE_RANGE[1]) -> Variable:
    """A held diagnostic output of a controller.

    Returns
    -------
    Variable
    """
    return real(name, "output", unit, description, None, lo, hi, discrete=True)


# -- the controllers -------------------------------------------------------------------

PI = register(Controller(
    name="pi",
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
        sources=("src/pi.c",),
    ),
    label="PI",
    description="PI with anti-windup, gains tuned on the uncertain design model (docs/pi_tuning.md)",
    measurements=("y",),
    references=1,
))

#: Model parameters of the backstepping designs (BS2 adds the valve's omega_v and D).
BS1_MODEL = ("M", "A", "k", "d", "sigma_2", "beta", "V_t", "c_L", "C_d", "w", "K_v", "rho", "p_s")
BS2_MODEL = BS1_MODEL + ("omega_v", "D")


def _backstepping_variables(n_steps, gains, adapt, gamma, model_names, measurements, references, z_units,
                            lambda_unit, extra_parameters=(), extra_outputs=()):
    return (
        sample_period(),
        *(real(f"L{j}", "parameter", "1/s", f"backstepping gain L{j}", g, 1e-3, 1e5)
          for j, g in enumerate(gains, start=1)),
        *(real(f"Gamma{j}", "parameter", "1", f"adaptation gain of theta_hat{j} (SI values; the design mixes units, "
               "see docs/derivation.md)", g, 0.0, 1e20) for j, g in enumerate(adapt, start=1)),
        real("gamma", "parameter", "1", "adaptation gain of lambda_hat (SI values)", gamma, 0.0, 1e20),
        *design_model(model_names),
        current_limit(),
        real("f_guard", "parameter", "1", "the argument of f = sqrt(p_s - s p_L) is kept >= f_guard p_s", 0.01,
             1e-6, 0.99),
        *extra_parameters,
        *measurement_inputs(measurements),
        *reference_inputs(references),
        command_output(),
        *(diagnostic(f"z{k}", unit, f"error coordinate z{k}") for k, unit in enumerate(z_units, start=1)),
        *(diagnostic(f"theta_hat{j}", THETA[j - 1][0], f"estimate of theta{j} = {THETA[j - 1][1]}")
          for j in range(1, len(adapt) + 1)),
        *extra_outputs,
        diagnostic("lambda_hat", lambda_unit, "estimate of lambda = 1/b"),
        diagnostic("V", "1", "Lyapunov function with Table 1's design model as the true parameters (SI values; the "
                   "design mixes units)", 0.0, 1e300),
    )


def _valve_design_parameters() -> tuple:
    """The parameters of the designs with valve dynamics (BS2, BS2OF) beyond BS1's."""
    return (real("gamma_b", "parameter", "1", "adaptation gain of b_hat (SI values; the paper's single gamma is "
                 "gamma_b = gamma)", BS2_GAMMA_B, 0.0, 1e20),
            real("spool_scale", "parameter", "1/m", "the design's spool coordinates are spool_scale times the spool "
                 "position and velocity (1e3 is the paper's mm)", BS2_SPOOL_SCALE, 1.0, 1e9))


def _b_hat() -> Variable:
    return diagnostic("b_hat", "m/(s3.Pa^0.5)", "estimate of b (for the design's scaled spool coordinate)")


BS1 = register(Controller(
    name="bs1",
    spec=ModelSpec(
        name="BS1",
        description=("Adaptive backstepping position controller without valve dynamics (section 3 of the paper), "
                     "sampled; output the valve current"),
        variables=_backstepping_variables(3, BS1_GAINS, BS1_ADAPT, BS1_GAMMA, BS1_MODEL, ("y", "v", "p_L"), 4,
                                          ("m", "m/s", "m/s2"), "s3.A.Pa^0.5/m"),
        sources=("src/bs1.c", "src/backstepping.c", "generated/bs1_law.c"),
    ),
    label="BS1",
    description="adaptive backstepping without valve dynamics (section 3 of the paper)",
    measurements=("y", "v", "p_L"),
    references=4,
))

BS2 = register(Controller(
    name="bs2",
    spec=ModelSpec(
        name="BS2",
        description=("Adaptive backstepping position controller with valve dynamics (section 4 of the paper), "
                     "sampled; output the valve current u / (omega_v^2 K_v)"),
        variables=_backstepping_variables(
            5, BS2_GAINS, BS2_ADAPT, BS2_GAMMA, BS2_MODEL, ("y", "v", "p_L", "x_v", "v_v"), 6,
            ("m", "m/s", "m/s2", "1", "1/s"), "s3.Pa^0.5/m",
            extra_parameters=_valve_design_parameters(),
            extra_outputs=(_b_hat(),)),
        sources=("src/bs2.c", "src/backstepping.c", "generated/bs2_law.c"),
    ),
    label="BS2",
    description="adaptive backstepping with valve dynamics (section 4 of the paper)",
    measurements=("y", "v", "p_L", "x_v", "v_v"),
    references=6,
))

BS2OF = register(Controller(
    name="bs2of",
    spec=ModelSpec(
        name="BS2OF",
        description=("Output-feedback adaptive backstepping position controller with valve dynamics: BS2's design "
                     "on an observer's estimates of the piston velocity and the spool, measuring only the position "
                     "and the load pressure; sampled; output the valve current"),
        variables=_backstepping_variables(
            5, BS2OF_GAINS, BS2OF_ADAPT, BS2_GAMMA, BS2_MODEL, ("y", "p_L"), 6,
            ("m", "m/s", "m/s2", "1", "1/s"), "s3.Pa^0.5/m",
            extra_parameters=(
                *_valve_design_parameters(),
                real("omega_o", "parameter", "rad/s", "bandwidth of the observer of position, velocity and "
                     "disturbance (its three poles at exp(-omega_o T_s))", BS2OF_OBSERVER_BANDWIDTH, 1.0, 1e5),
                real("x_w", "parameter", "m", "width of the smooth branch of f, as a spool opening: "
                     "S = tanh(w / (spool_scale x_w sqrt(p_s)))", BS2OF_BRANCH_WIDTH, 1e-9, 0.1),
                real("e_0", "parameter", "m", "dead zone of the adaptation: the estimates rest while |z1| <= e_0",
                     BS2OF_DEAD_ZONE, 0.0, 1.0),
                real("projection", "parameter", "1", "each estimate is kept within this fraction of its initial "
                     "value (0: no adaptation)", BS2OF_PROJECTION, 0.0, 0.99),
            ),
            extra_outputs=(
                _b_hat(),
                diagnostic("v_hat", "m/s", "observer's estimate of the piston velocity", -1e3, 1e3),
                diagnostic("x_v_hat", "m", "estimate of the spool position (the valve model driven by the command)",
                           -0.1, 0.1),
                diagnostic("v_v_hat", "m/s", "estimate of the spool velocity", -1e3, 1e3),
                diagnostic("delta_hat", "m/s2", "observer's estimate of the acceleration the model does not explain "
                           "(friction above all)", -1e6, 1e6),
            )),
        sources=("src/bs2of.c", "src/backstepping.c", "generated/bs2of_law.c"),
    ),
    label="BS2OF",
    description=("output-feedback BS2: position and load pressure measured, velocity and spool observed; smooth "
                 "branch of f, adaptation with dead zone and projection (beyond the paper)"),
    measurements=("y", "p_L"),
    references=6,
))
