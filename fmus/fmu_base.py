"""FMI glue shared by every FMU of the project (bundled into each FMU).

:class:`ServoSlave` extends pythonfmu's ``Fmi2Slave`` with what the FMUs
need beyond it:

* variables declared with an SI unit and a description, written to the
  modelDescription together with the ``UnitDefinitions`` they use, and a
  complete ``ModelStructure`` (pythonfmu writes no ``InitialUnknowns``, and
  its outputs carry no dependency information: our outputs are computed in
  ``doStep`` only, so they have no direct feedthrough from the inputs);
* errors reported the FMI way: :meth:`ServoSlave.fail` logs a message that
  names the culprit with status ``fmi2Error``, and the FMU's binary (the
  status shim in ``status_shim.c``) then returns ``fmi2Error`` from the call;
* cheap ``get_real``/``set_real`` for the co-simulation hot path, with NaN
  inputs and out-of-range parameters rejected as they are set;
* a sample clock for the sampled controllers (:class:`SampledController`).
"""
from __future__ import annotations

import math
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

#: SI base-unit exponents (kg, m, s, A, rad) of every unit the FMUs use.
#: Units with a fractional exponent (the orifice coefficient b of the
#: backstepping design has Pa^-1/2) are declared by name only.
UNITS = {
    "1": {}, "s": {"s": 1}, "Hz": {"s": -1}, "kg": {"kg": 1}, "A": {"A": 1},
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "m/s3": {"m": 1, "s": -3},
    "m/s4": {"m": 1, "s": -4}, "m/s5": {"m": 1, "s": -5}, "m.s": {"m": 1, "s": 1},
    "m2": {"m": 2}, "m3": {"m": 3}, "m3/s": {"m": 3, "s": -1}, "kg/m3": {"kg": 1, "m": -3},
    "Pa": {"kg": 1, "m": -1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2}, "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1}, "m3/(s.Pa)": {"kg": -1, "m": 4, "s": 1}, "m/A": {"m": 1, "A": -1},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "1/s": {"s": -1}, "1/s2": {"s": -2}, "1/s3": {"s": -3},
    "A/m": {"A": 1, "m": -1}, "A/(m.s)": {"A": 1, "m": -1, "s": -1}, "1/m": {"m": -1},
}
NAMED_ONLY_UNITS = {"s3.A.Pa^0.5/m", "s3.Pa^0.5/m", "m/(s3.Pa^0.5)"}


class ServoSlave(Fmi2Slave):
    """Base class of the project's FMUs (see the module docstring)."""

    author = "hydroservo developers"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._units: dict[str, str] = {}
        self._real_getters: dict[int, object] = {}
        self._real_setters: dict[int, object] = {}
        self._checks: dict[int, object] = {}
        self._inputs: set[int] = set()
        self._output_vrs: list[int] = []
        self.out: list[float] = []
        self.failed = False
        self.initialized = False

    # -- declaration -------------------------------------------------------
    def real(self, name: str, causality: str, unit: str, description: str, start: float | None = None,
             check=None, getter=None, setter=None, discrete: bool = False) -> None:
        """Declare a Real variable; ``causality`` is parameter, input, output or local.

        ``discrete`` marks a sampled output that changes only at sample instants.
        ``check(value)`` (parameters and inputs) raises ``ValueError`` naming
        the culprit for an inadmissible value.  Without ``getter``/``setter``
        the variable is the attribute ``name`` of the instance.
        """
        if unit not in UNITS and unit not in NAMED_ONLY_UNITS:
            raise KeyError(f"unit {unit!r} of {name} has no definition")
        if start is not None and getter is None:
            setattr(self, name, float(start))
        kind = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
                "output": Fmi2Causality.output, "local": Fmi2Causality.local}[causality]
        if causality == "parameter":
            variability = Fmi2Variability.fixed
        else:
            variability = Fmi2Variability.discrete if discrete else Fmi2Variability.continuous
        var = Real(name, causality=kind, variability=variability, description=description,
                   getter=getter, setter=setter)
        self.register_variable(var)
        vr = var.value_reference
        self._units[name] = unit
        self._real_getters[vr] = var.getter
        self._real_setters[vr] = var.setter
        if causality == "input":
            self._inputs.add(vr)
        if check is not None:
            self._checks[vr] = check

    def integer(self, name: str, description: str, start: int) -> None:
        """Declare an Integer parameter (the model-choice switches)."""
        setattr(self, name, int(start))
        self.register_variable(Integer(name, causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed, description=description))

    def string(self, name: str, description: str, start: str) -> None:
        """Declare a String parameter."""
        setattr(self, name, str(start))
        self.register_variable(String(name, causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed, description=description))

    def output(self, name: str, unit: str, description: str, discrete: bool = False) -> None:
        """Declare an output; its value is ``self.out[j]``, j counting the outputs in order."""
        j = len(self._output_vrs)
        self.real(name, "output", unit, description, getter=lambda: self.out[j], discrete=discrete)
        self._output_vrs.append(self.vars[len(self.vars) - 1].value_reference)
        self.out.append(0.0)

    # -- life cycle ----------------------------------------------------------
    def initialize(self) -> str | None:
        """Build the layer-1 model from the parameters; raise ValueError or return an error text."""
        return None

    def step(self, t: float, h: float) -> str | None:
        """Advance from ``t`` by ``h`` and update ``self.out``; return an error text or None."""
        raise NotImplementedError

    def exit_initialization_mode(self):
        if self.failed:
            self.fail("cannot leave initialisation mode after an earlier error")
            return
        try:
            message = self.initialize()
        except ValueError as err:
            message = f"parameter {err}"
        except Exception as err:  # an exception reaching pythonfmu would be fmi2Fatal and end the instance
            message = f"{type(err).__name__}: {err}"
        if message is not None:
            self.fail(message)
            return
        self.initialized = True

    def do_step(self, current_time, step_size):
        if self.failed:
            return self.fail(f"cannot step at t = {current_time:.9g} s after an earlier error")
        if not self.initialized:
            return self.fail(f"cannot step at t = {current_time:.9g} s before initialisation")
        if not (step_size > 0.0 and math.isfinite(step_size)):
            return self.fail(f"communication step size {step_size} s must be a positive number")
        try:
            message = self.step(current_time, step_size)
        except Exception as err:
            message = f"{type(err).__name__}: {err}"
        if message is not None:
            return self.fail(f"step from t = {current_time:.9g} s: {message}")
        return True

    # -- errors ------------------------------------------------------------
    def fail(self, message: str) -> bool:
        """Report an error (fmi2Error through the status shim); returns False for do_step."""
        self.failed = True
        # the logger gets the instance name separately; '%' would be read as a format
        self.log(message.replace("%", " percent"), Fmi2Status.error)
        return False

    # -- fast variable access ---------------------------------------------
    def get_real(self, vrs):
        if vrs == self._output_vrs:  # what a master asks for at every step
            return self.out
        getters = self._real_getters
        return [float(getters[vr]()) for vr in vrs]

    def set_real(self, vrs, values):
        setters = self._real_setters
        checks = self._checks
        for vr, value in zip(vrs, values):
            if value - value != 0.0:  # NaN or infinite
                kind = "input" if vr in self._inputs else "parameter"
                self.fail(f"{kind} {self.vars[vr].name} = {value} is not a finite number")
                continue
            check = checks.get(vr)
            if check is not None:
                try:
                    check(value)
                except ValueError as err:
                    self.fail(f"parameter {err}")
                    continue
            setters[vr](value)

    # -- FMU state (fmi2GetFMUstate / fmi2SetFMUstate, serialisable) ---------
    def internal_state(self) -> dict:
        """What evolves beyond the variables (subclasses add their model's state)."""
        return {}

    def restore_internal_state(self, state: dict) -> None:
        pass

    def _get_fmu_state(self):
        values = {}
        for vr, getter in self._real_getters.items():
            values[self.vars[vr].name] = float(getter())
        for var in self.vars.values():
            if not isinstance(var, Real):
                values[var.name] = var.getter()
        return {"variables": values, "out": list(self.out), "failed": self.failed,
                "initialized": self.initialized, "internal": self.internal_state()}

    def _set_fmu_state(self, state):
        for var in self.vars.values():
            name = var.name
            if name in state["variables"] and var.setter is not None and var.causality != Fmi2Causality.output:
                var.setter(state["variables"][name])
        if state["initialized"] and not self.initialized:
            # a state deserialised into a fresh instance: build the model from the parameters first
            message = self.initialize()
            if message is not None:
                raise ValueError(message)
        self.out = list(state["out"])
        self.failed, self.initialized = state["failed"], state["initialized"]
        self.restore_internal_state(state["internal"])

    # -- model description ------------------------------------------------
    def to_xml(self, model_options=dict()) -> Element:
        root = super().to_xml(model_options)
        for sv in root.iter("ScalarVariable"):
            unit = self._units.get(sv.get("name"))
            if unit is not None:
                sv.find("Real").set("unit", unit)
        units = SubElement(root, "UnitDefinitions")
        for name in sorted(set(self._units.values())):
            unit = SubElement(units, "Unit", name=name)
            if name in UNITS and UNITS[name]:
                SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
        # FMI 2.0 orders the children: CoSimulation, UnitDefinitions, ...
        root.remove(units)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, units)

        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is not None:
            for unknown in outputs:
                unknown.set("dependencies", "")
            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                SubElement(initial, "Unknown", index=unknown.get("index"))
        return root


class SampledController(ServoSlave):
    """A controller that samples its inputs every ``T_s`` seconds.

    Subclasses implement :meth:`initialize` and :meth:`sample` (one sample
    at time ``t``: read the inputs, set ``self.out``).  Between samples the
    outputs are held.  The communication step may be shorter than ``T_s``
    (the controller then samples at the first communication point at or
    after each sample instant) but not longer, because samples would be lost.
    """

    def __init__(self, sample_period: float, **kwargs):
        super().__init__(**kwargs)
        self.real("T_s", "parameter", "s", "sample period of the controller", sample_period,
                  check=positive("T_s", "s"))
        self._start_time = 0.0
        self._samples = 0

    def sample(self, t: float) -> str | None:
        raise NotImplementedError

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = start_time

    def internal_state(self):
        law = getattr(self, "law", None)
        return {"samples": self._samples, "start": self._start_time, "law": law.state() if law else None}

    def restore_internal_state(self, state):
        self._samples, self._start_time = state["samples"], state["start"]
        if state["law"] is not None:
            self.law.restore(state["law"])

    def step(self, t, h):
        if h > self.T_s * (1.0 + 1e-9):
            return f"communication step size {h} s is longer than the sample period T_s = {self.T_s} s"
        # sample instants are counted, not accumulated, so they do not drift
        if t >= self._start_time + (self._samples - 1e-9) * self.T_s:
            message = self.sample(t)
            if message is not None:
                return message
            self._samples = math.floor((t - self._start_time) / self.T_s + 1e-9) + 1
        return None


def positive(name: str, unit: str):
    """A check for :meth:`ServoSlave.real`: the value must be > 0."""
    def check(value):
        if not value > 0.0:
            raise ValueError(f"{name} = {value} {unit} must be > 0")
    return check


def nonnegative(name: str, unit: str):
    """A check for :meth:`ServoSlave.real`: the value must be >= 0."""
    def check(value):
        if not value >= 0.0:
            raise ValueError(f"{name} = {value} {unit} must be >= 0")
    return check
