"""The controller registry: every controller of the project, declared once.

A :class:`Controller` says what the rest of the project needs to know: its
name on the command line, its FMU (a :class:`~hydroservo.spec.ModelSpec`
whose C file implements it), where its generated law comes from, which of
its parameters a tuning may change, and the text the reports print.  What it
measures and which references it reads follow from its FMU's inputs.

Each controller is a folder of ``fmus/controller`` whose package defines
``CONTROLLER``; :func:`discover` registers them all, so a new controller is
one new folder (its entry, its C file, and its derivation if it has a law).
A controller defined elsewhere, in a test say, is one :func:`register` call.
The FMU builder, the co-simulation scenarios, the comparison, the robustness
study and the tuning all iterate over :data:`CONTROLLERS`.

Every controller is sampled the same way (``hs_sampled_step`` in
``hydroservo/csrc/src/component.c``): every ``T_s`` seconds it reads its
measurements and references and writes its command (the valve current
``i_v``, first output) and diagnostics.
"""
from __future__ import annotations

import importlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

from hydroservo.spec import ModelSpec

SCALES = ("linear", "log")


@dataclass(frozen=True)
class Tunable:
    """A parameter a tuning may change: its name, its bounds and the scale the search moves on.

    Parameters
    ----------
    name : str
        A Real parameter of the controller's FMU.
    low, high : float
        The search's bounds, inside the parameter's physical range.
    scale : {"linear", "log"}
        ``log`` for gains that matter by their order of magnitude.
    """

    name: str
    low: float
    high: float
    scale: str = "linear"

    def __post_init__(self):
        if self.scale not in SCALES:
            raise ValueError(f"tunable {self.name}: scale {self.scale!r} is not one of {SCALES}")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"tunable {self.name}: needs finite bounds low < high")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"tunable {self.name}: a log scale needs low > 0")


@dataclass(frozen=True)
class Controller:
    """One controller of the registry.

    Parameters
    ----------
    name : str
        Name on the command line (``cosim run --controller NAME``).
    spec : ModelSpec
        Its FMU: variables and C files.
    label : str
        Name in tables and figures.
    description : str
        What it is, one sentence for the reports.
    derivation : str, optional
        The module whose ``law()`` gives its generated law (:class:`hydroservo.codegen.Law`), written by
        ``python -m fmus.generate`` beside its C file; None for a controller without one.
    tunable : tuple of Tunable
        The parameters ``cosim tune`` searches, with their bounds and scales.
    order : int
        Its place in tables and reports (smaller first; then in order of registration).
    """

    name: str
    spec: ModelSpec
    label: str
    description: str
    derivation: str | None = None
    tunable: tuple[Tunable, ...] = ()
    order: int = 100

    def __post_init__(self):
        reals = {v.name: v for v in self.spec.of("parameter") if v.type == "Real"}
        for t in self.tunable:
            v = reals.get(t.name)
            if v is None:
                raise ValueError(f"{self.name}: tunable {t.name} is not a Real parameter of {self.spec.name}")
            if not (v.min <= t.low and t.high <= v.max):
                raise ValueError(f"{self.name}: tunable {t.name} searches [{t.low:g}, {t.high:g}], beyond its "
                                 f"physical range [{v.min:g}, {v.max:g}]")
            if not t.low <= v.start <= t.high:
                raise ValueError(f"{self.name}: tunable {t.name}'s default {v.start:g} lies outside its search "
                                 f"[{t.low:g}, {t.high:g}]")

    @property
    def fmu(self) -> str:
        """The FMU's name (``PI``, ``BS2``, ...).

        Returns
        -------
        str
        """
        return self.spec.name

    @property
    def folder(self) -> Path:
        """The folder of its own files (that of its C file).

        Returns
        -------
        pathlib.Path
        """
        return self.spec.sources[0].parent

    @property
    def measurements(self) -> tuple[str, ...]:
        """The measured signals it reads: its inputs ``<name>_m``, wired to the Plant's sensor outputs.

        Returns
        -------
        tuple of str
        """
        return tuple(v.name[:-2] for v in self.spec.of("input") if v.name.endswith("_m"))

    @property
    def references(self) -> int:
        """How many of y_r, y_r_d1, ... it reads.

        Returns
        -------
        int
        """
        return sum(1 for v in self.spec.of("input") if re.fullmatch(r"y_r(_d\d+)?", v.name))

    def law(self):
        """Its law to generate (sympy derives it: seconds to minutes).

        Returns
        -------
        hydroservo.codegen.Law or None
        """
        return importlib.import_module(self.derivation).law() if self.derivation else None

    def defaults(self) -> dict:
        """Its FMU's parameters as published (the start values).

        Returns
        -------
        dict
        """
        return self.spec.defaults()


CONTROLLERS: dict[str, Controller] = {}


def register(controller: Controller) -> Controller:
    """Add ``controller`` to :data:`CONTROLLERS` (its name and its FMU's must be new).

    Returns
    -------
    Controller
        The controller.
    """
    if controller.name in CONTROLLERS:
        raise ValueError(f"a controller named {controller.name!r} is registered already")
    if any(c.fmu == controller.fmu for c in CONTROLLERS.values()):
        raise ValueError(f"a controller with the FMU {controller.fmu!r} is registered already")
    ordered = sorted([*CONTROLLERS.values(), controller], key=lambda c: c.order)  # stable: registration order
    CONTROLLERS.clear()
    CONTROLLERS.update((c.name, c) for c in ordered)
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


def discover(folder: Path, package: str) -> list[Controller]:
    """Register the ``CONTROLLER`` of every subpackage of ``folder`` (the package ``package``).

    Returns
    -------
    list of Controller
        Those it registered, in folder order.
    """
    found = []
    for sub in sorted(p for p in Path(folder).iterdir() if (p / "__init__.py").is_file()):
        module = importlib.import_module(f"{package}.{sub.name}")
        entry = getattr(module, "CONTROLLER", None)
        if isinstance(entry, Controller):
            found.append(register(entry))
    return found
