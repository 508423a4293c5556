"""Plant FMU: the hydraulic-mechanical system of hydroservo.plant."""
from fmu_base import ServoSlave
from pythonfmu import DefaultExperiment

from hydroservo import parameters as P
from hydroservo import plant as model

OUTPUTS = {
    "y": ("m", "piston (load) position"),
    "v": ("m/s", "piston velocity"),
    "p_L": ("Pa", "load pressure p_A - p_B"),
    "x_v": ("m", "valve spool opening (limited to +-x_v_max)"),
    "v_v": ("m/s", "valve spool velocity (0 for the proportional valve)"),
    "p_A": ("Pa", "pressure in chamber A (load-pressure model: mean of supply and tank plus p_L/2)"),
    "p_B": ("Pa", "pressure in chamber B (load-pressure model: mean of supply and tank minus p_L/2)"),
    "F_fric": ("N", "friction force on the piston"),
    "Q_A": ("m3/s", "valve flow into chamber A (load-pressure model: load flow Q_L)"),
    "Q_B": ("m3/s", "valve flow out of chamber B (load-pressure model: load flow Q_L)"),
}
assert tuple(OUTPUTS) == model.OUTPUT_NAMES


class Plant(ServoSlave):
    """Mass-spring load driven by a servo-valve-controlled cylinder (realistic plant by default)."""

    description = ("Hydraulic-mechanical system of the adaptive backstepping paper: servo valve, "
                   "cylinder, spring-loaded mass; SI units")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=5.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for p in P.PLANT_PARAMETERS + P.PLANT_INITIAL:
            self.real(p.name, "parameter", p.unit, p.description, p.default, check=p.validate)
        self.real("rtol", "parameter", "1", "relative tolerance of the integrator (absolute tolerances scale with it)",
                  model.DEFAULT_RTOL)
        for name, choices in P.MODEL_CHOICES.items():
            codes = ", ".join(f"{code} = {label}" for label, code in choices.items())
            self.integer(name, f"{name} model: {codes}", P.REALISTIC[name])
        self.real("i_v", "input", "A", "valve current", 0.0)
        self.real("F_ext", "input", "N", "external force on the load", 0.0)
        for name, (unit, text) in OUTPUTS.items():
            self.output(name, unit, text)
        self.plant = None

    def initialize(self):
        values = {p.name: getattr(self, p.name) for p in P.PLANT_PARAMETERS + P.PLANT_INITIAL}
        self.plant = model.Plant(values, self.friction, self.hydraulics, self.valve, rtol=self.rtol)
        self.out = self.plant.outputs(self.i_v).tolist()

    def internal_state(self):
        return self.plant.state() if self.plant else None

    def restore_internal_state(self, state):
        if state is not None:
            self.plant.restore(state)

    def step(self, t, h):
        status = self.plant.step(h, self.i_v, self.F_ext)
        self.out = self.plant.out.tolist()
        if status != model.OK:
            return model.STATUS_TEXT[status]
        return None
