"""Declarations of models: their variables, with units, ranges, display units and descriptions.

A :class:`ModelSpec` is the one place where a model's interface is written.
From it :mod:`hydroservo.tables` writes the model's variable table for the C
core at build time (``<model>_vars.[ch]``: names, types, start values, ranges),
which the core's one validator checks every value against, and the FMU
builder writes both FMU sets' modelDescription.xml.  The C file that
implements the model reads its variables through the generated index
constants, so a variable is named in exactly one place.

Value references are the positions in :attr:`ModelSpec.variables`, the same
in both FMU sets.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from . import units

CAUSALITIES = ("parameter", "input", "output", "local")
TYPES = ("Real", "Integer", "Enumeration", "String")


@dataclass(frozen=True)
class Enumeration:
    """An FMI enumeration type: ``items`` are (name, description), valued 0, 1, ..."""

    name: str
    description: str
    items: tuple[tuple[str, str], ...]

    def value(self, item: str) -> int:
        """The integer value of ``item``.

        Returns
        -------
        int
        """
        return [name for name, _ in self.items].index(item)


@dataclass(frozen=True)
class Variable:
    """One variable of a model.

    Parameters
    ----------
    name : str
        Name, the same on both sides of every connection.
    causality : {"parameter", "input", "output", "local"}
        Parameters are FMI ``fixed``: they can be set only before initialisation ends.  A local is
        computed by the model and read on demand, never connected (the Plant's continuous states
        and their derivatives, for Model Exchange).
    unit : str
        SI unit (``"1"`` for dimensionless, ``""`` for strings and enumerations).
    description : str
        What the variable is, for users of the FMUs.
    start : float, int or str, optional
        Start value (parameters and inputs).
    min, max : float
        The physical range, inclusive.  The core refuses a value outside it with an
        error naming the variable; outputs outside it end the run with such an error.
        An output, local or input that no physics bounds (a reference's derivatives, an
        adaptive estimate) takes -inf or inf on that side: it declares no min or max there,
        and only a value that is not finite is refused.  A parameter's range is finite.
    type : {"Real", "Integer", "Enumeration", "String"}
    enumeration : Enumeration, optional
        The enumeration type of an ``"Enumeration"`` variable.
    discrete : bool
        An output that changes only at sample instants (a sampled controller's held value).
    nominal : float, optional
        The magnitude of a Real in normal operation (a continuous state's: what a solver scales its error by).
    """

    name: str
    causality: str
    unit: str
    description: str
    start: float | int | str | None = None
    min: float | None = None
    max: float | None = None
    type: str = "Real"
    enumeration: Enumeration | None = None
    discrete: bool = False
    nominal: float | None = None

    def __post_init__(self):
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{self.name}: causality {self.causality!r} is not one of {CAUSALITIES}")
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: type {self.type!r} is not one of {TYPES}")
        if self.type == "Real" and not units.is_known(self.unit):
            raise ValueError(f"{self.name}: unit {self.unit!r} has no definition in hydroservo.units")
        if self.type == "Enumeration":
            if self.enumeration is None:
                raise ValueError(f"{self.name}: an Enumeration variable needs its enumeration type")
            object.__setattr__(self, "min", 0)
            object.__setattr__(self, "max", len(self.enumeration.items) - 1)
        if self.type in ("Real", "Integer", "Enumeration"):
            if self.min is None or self.max is None or not self.min <= self.max:
                raise ValueError(f"{self.name}: needs a physical range min <= max")
            finite = math.isfinite(self.min) and math.isfinite(self.max)
            if not finite and (self.causality == "parameter" or self.type != "Real"):
                raise ValueError(f"{self.name}: a {self.causality} {self.type} needs a finite physical range")
            if self.causality not in ("output", "local") and self.start is not None and not \
                    self.min <= self.start <= self.max:
                raise ValueError(f"{self.name}: start {self.start} lies outside [{self.min}, {self.max}]")
        if self.causality not in ("output", "local") and self.start is None:
            raise ValueError(f"{self.name}: a {self.causality} needs a start value")

    @property
    def display_unit(self) -> str | None:
        """The unit users read (mm, bar, mA, ...), or None where the SI unit is shown as it is.

        Returns
        -------
        str or None
        """
        shown = units.DISPLAY_UNITS.get(self.unit)
        return shown[0] if shown else None

    def with_start(self, start) -> "Variable":
        """This variable with another start value.

        Returns
        -------
        Variable
        """
        return replace(self, start=start)


@dataclass(frozen=True)
class Exchange:
    """What the Model Exchange interface of a model declares (its C file implements it).

    Parameters
    ----------
    states : tuple of (str, str)
        Each continuous state's local variable and the local variable of its derivative, in the order of
        the state vector.
    n_event_indicators : int
    dependencies : dict
        Each derivative's and each output's variable name -> the names of the states (their local
        variables) and inputs it depends on.
    indicator_descriptions : tuple of str
        What each event indicator is (the switch it crosses zero at), in their order.
    """

    states: tuple[tuple[str, str], ...]
    n_event_indicators: int
    dependencies: dict
    indicator_descriptions: tuple[str, ...] = ()


@dataclass(frozen=True)
class ModelSpec:
    """The interface of one model of the core, which is one FMU in each FMU set.

    Parameters
    ----------
    name : str
        Model name and FMU name (``Plant``, ``PI``, ...).
    description : str
        One line for the modelDescription and the README.
    variables : tuple of Variable
        In value-reference order.
    sources : tuple of pathlib.Path
        The model's own C files (its folder's, the model's file first), beyond the component
        layer that every model uses; the headers they include are found beside them and in
        the shared core.
    stop_time, step_size : float
        The default experiment's stop time and communication step [s].
    exchange : Exchange, optional
        What Model Exchange declares of a model that offers it (the Plant).
    """

    name: str
    description: str
    variables: tuple[Variable, ...]
    sources: tuple[Path, ...]
    stop_time: float = 20.0
    step_size: float = 1e-3
    exchange: "Exchange | None" = None

    def __post_init__(self):
        names = [v.name for v in self.variables]
        duplicates = {n for n in names if names.count(n) > 1}
        if duplicates:
            raise ValueError(f"{self.name}: variables declared twice: {sorted(duplicates)}")
        object.__setattr__(self, "sources", tuple(Path(s).resolve() for s in self.sources))
        missing = [str(s) for s in self.sources if not s.is_file()]
        if missing:
            raise ValueError(f"{self.name}: source files not found: {', '.join(missing)}")

    @property
    def symbol(self) -> str:
        """The C name of the model's descriptor in the core (``hs_model_plant``).

        Returns
        -------
        str
        """
        return f"hs_model_{self.name.lower()}"

    @property
    def stem(self) -> str:
        """The file stem of the model's generated variable table (``plant_vars``).

        Returns
        -------
        str
        """
        return f"{self.name.lower()}_vars"

    def variable(self, name: str) -> Variable:
        """The variable called ``name``.

        Returns
        -------
        Variable
        """
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(f"{self.name} has no variable {name!r}")

    def of(self, causality: str) -> list[Variable]:
        """The variables of one causality, in order.

        Returns
        -------
        list of Variable
        """
        return [v for v in self.variables if v.causality == causality]

    def defaults(self) -> dict:
        """Start values of the parameters, by name.

        Returns
        -------
        dict
        """
        return {v.name: v.start for v in self.of("parameter")}

    def enumerations(self) -> list[Enumeration]:
        """The enumeration types the variables use, each once, in order of use.

        Returns
        -------
        list of Enumeration
        """
        seen = []
        for v in self.variables:
            if v.enumeration is not None and v.enumeration not in seen:
                seen.append(v.enumeration)
        return seen


def real(name, causality, unit, description, start, lo, hi, discrete=False) -> Variable:
    """A Real variable with its physical range [lo, hi] (shorthand for the model declarations).

    Returns
    -------
    Variable
    """
    return Variable(name, causality, unit, description, start, lo, hi, discrete=discrete)


def enumeration(name, description, enum: Enumeration, start: str) -> Variable:
    """An Enumeration parameter starting at the item ``start``.

    Returns
    -------
    Variable
    """
    return Variable(name, "parameter", "", description, enum.value(start), type="Enumeration", enumeration=enum)


def string(name, description, start: str) -> Variable:
    """A String parameter.

    Returns
    -------
    Variable
    """
    return Variable(name, "parameter", "", description, start, type="String")


def integer(name, description, start: int, lo: int, hi: int) -> Variable:
    """An Integer parameter with its range [lo, hi].

    Returns
    -------
    Variable
    """
    return Variable(name, "parameter", "", description, start, lo, hi, type="Integer")
