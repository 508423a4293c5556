"""Robustness over many plants: every controller on plants, sensors and references drawn around the nominal
ones, on Dask or in this process, with failures as a control engineer means them.

The controllers keep their design model (the uncertain model of section 5.1) and their gains; what varies is
what a real servo differs in.  A :class:`Spec` says what varies and how (a TOML or JSON file):

* ``[parameters.NAME]``: a factor on the nominal value of any Real parameter of the Plant (the valve's
  ``omega_v``, ``D``, ``K_v``, ``x_v_max``, the sensors' ``p_noise``, ... included), distributed
  ``uniform``, ``loguniform`` or ``triangular`` (with a ``mode``);
* ``[sensors] on = P``: the Plant's sensor models on for a share P of the plants (their noise seeded by the
  plant's number);
* ``[reference.amplitude]``, ``[reference.frequency]``, ``[reference.hold]``, ``[reference.transition]``:
  factors on the references' amplitude (the sine's, and the point-to-point levels'), the sine's frequency,
  the point-to-point holds' length and its transitions' duration;
* ``[failure]``: the thresholds of the performance failures (:mod:`hydrostudies.failures`).

:func:`draw` makes the plants: sample 0 the nominal one, then a seeded Latin hypercube (``design="lhs"``), or
Saltelli's design for Sobol indices (``design="sobol"``, SALib).  :func:`run_batch` runs every controller on
both references for a batch of plants and returns one row per run with its criteria, its oscillation figure
and its status (``ok`` or the failure kind, with the figure that tripped it).  :func:`study` spreads the
batches over a Dask cluster (a local one by default), writes each row to ``samples.csv`` as its batch
completes (so an interrupted study keeps them and ``--resume`` goes on from there, every kept row checked),
and ends with ``summary.json`` and ``report.md`` (:mod:`hydrostudies.robustness_report`).

A task is plain data (paths, names and numbers), never an FMU or a ctypes handle.  Each run depends only on
its plant, so the rows are the same to the bit whatever the number of workers, the scheduler and the batch
size; the final ``samples.csv`` is sorted.
"""
from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from fmus.controller import CONTROLLERS
from fmus.plant import PLANT
from fmus.reference import REFERENCE

from . import criteria, failures, statistics
from .cluster import Cluster, ClusterError
from .criteria import WINDOWS
from .verdict import STARTUP
from .scenarios import (DEFAULT_FMU_DIR, ENGINES, REFERENCE_FACTORS, REFERENCES, STEP_SIZE, T_END, Scenario,
                        spool_limit, spool_opening)

#: The criteria of each run in the table, per window.
RUN_CRITERIA = tuple(c.name for c in criteria.of_kind("run"))
#: What varies by default, and within what (docs/studies.md gives the sources): section 5.1's ten uncertain
#: parameters within +-20 %, friction and leakage within +-50 %, the valve's dynamics and gain within +-20 %
#: (a servo valve datasheet's spread), the sensor models on for half the plants, with their noise within a
#: factor 2 either way.
DEFAULT_SPEC = {
    "parameters": {
        **{name: {"distribution": "uniform", "low": 0.8, "high": 1.2}
           for name in ("M", "A", "k", "d", "C_d", "w", "V_t", "beta", "rho", "p_s")},
        **{name: {"distribution": "uniform", "low": 0.5, "high": 1.5}
           for name in ("F_c", "F_s", "sigma_0", "sigma_1", "sigma_2", "c_L")},
        **{name: {"distribution": "uniform", "low": 0.8, "high": 1.2} for name in ("omega_v", "D", "K_v")},
        "p_noise": {"distribution": "loguniform", "low": 0.5, "high": 2.0},
    },
    "sensors": {"on": 0.5},
}
DISTRIBUTIONS = ("uniform", "loguniform", "triangular")
DESIGNS = ("lhs", "sobol")
SECTIONS = ("parameters", "sensors", "reference", "failure", "spec")
#: A ``[spec]`` table's keys -> the verdict's columns (hydrostudies.verdict): a study's own accuracy spec [m].
SPEC_KEYS = {"APA": "settled_APA", "APA_with_startup": "entire_APA", "MPA": "entire_MPA"}
#: Plants per task: about 2 s of work on the core engine, so that Dask's overhead per task is small.
BATCH = 8
#: The numbers of a row of samples.csv, in its columns' order (``figure`` after the status): empty for a crash.
NUMBERS = (*(f"{w}_{c}" for w in WINDOWS for c in RUN_CRITERIA), "settled_APA", "oscillation",
           "oscillation_frequency", "figure")
#: The signals a run records: the criteria and the oscillation detector read them.
RECORDED = ("y_r", "y_r_d1", "y", "x_v")


class StudyError(ValueError):
    """A study that cannot run as asked: the message names the culprit."""


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise StudyError(f"{where} = {value!r} must be a number")
    value = float(value)
    if not math.isfinite(value):
        raise StudyError(f"{where} = {value!r} must be a finite number")
    return value


@dataclass(frozen=True)
class Factor:
    """What one column of the design varies, and how.

    ``name`` is a Plant parameter (its factor on the nominal value), ``sensors`` (a Bernoulli draw: the sensor
    models on, with probability ``p``) or ``reference.<what>`` (a factor on a reference's nominal value).
    """

    name: str
    distribution: str
    low: float = 0.0
    high: float = 1.0
    mode: float | None = None
    p: float | None = None

    @property
    def nominal(self) -> float:
        """Its value on the nominal plant (sample 0).

        Returns
        -------
        float
        """
        return 0.0 if self.distribution == "bernoulli" else 1.0

    def quantile(self, u: np.ndarray) -> np.ndarray:
        """The factor at probabilities ``u`` in [0, 1).

        Returns
        -------
        numpy.ndarray
        """
        u = np.asarray(u, dtype=float)
        lo, hi = self.low, self.high
        if self.distribution == "bernoulli":
            return (u < self.p).astype(float)
        if self.distribution == "uniform":
            return lo + (hi - lo) * u
        if self.distribution == "loguniform":
            return np.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * u)
        c = (self.mode - lo) / (hi - lo)
        return np.where(u < c, lo + np.sqrt(u * (hi - lo) * (self.mode - lo)),
                        hi - np.sqrt((1 - u) * (hi - lo) * (hi - self.mode)))


def _factor(name: str, entry, where: str) -> Factor:
    if not isinstance(entry, dict):
        raise StudyError(f"{where}: give a table with distribution, low and high")
    unknown = set(entry) - {"distribution", "low", "high", "mode"}
    if unknown:
        raise StudyError(f"{where}: unknown key {sorted(unknown)[0]!r} (keys: distribution, low, high, mode)")
    distribution = entry.get("distribution", "uniform")
    if distribution not in DISTRIBUTIONS:
        raise StudyError(f"{where}: distribution {distribution!r} is not one of {', '.join(DISTRIBUTIONS)}")
    for key in ("low", "high"):
        if key not in entry:
            raise StudyError(f"{where}: {key} is missing")
    low, high = _number(entry["low"], f"{where}: low"), _number(entry["high"], f"{where}: high")
    mode = _number(entry["mode"], f"{where}: mode") if "mode" in entry else None
    if not low < high:
        raise StudyError(f"{where}: the bounds are reversed or equal (low {low:g} >= high {high:g})")
    if distribution == "triangular" and (mode is None or not low <= mode <= high):
        raise StudyError(f"{where}: a triangular factor needs a mode within [low, high]")
    if distribution != "triangular" and mode is not None:
        raise StudyError(f"{where}: mode is for a triangular factor")
    if distribution == "loguniform" and low <= 0:
        raise StudyError(f"{where}: a loguniform factor needs low > 0")
    return Factor(name, distribution, low, high, mode)


@dataclass(frozen=True)
class Spec:
    """What a study varies (its factors, in order) and when a run has failed."""

    factors: tuple
    failure: failures.Criteria = field(default_factory=failures.Criteria)
    levels: tuple = ()  # a ``[spec]`` table's levels: (the verdict's column, level [m]) each
    #: the nominal value of each Plant parameter a factor scales, (name, start, unit) each: our Plant's or a foreign
    #: one's
    starts: tuple = ()

    @classmethod
    def from_dict(cls, table, source: str = "the spec", plant=None) -> "Spec":
        """Check and read a spec: its sections ``parameters``, ``sensors``, ``reference`` and ``failure``.

        Parameters
        ----------
        plant : hydrostudies.plants.ForeignPlant, optional
            A foreign plant: ``[parameters]`` names its own Real parameters, each a factor on its start value,
            and ``[sensors]`` (our Plant's sensor models) is refused.

        Returns
        -------
        Spec

        Raises
        ------
        StudyError
            Naming what is wrong: an unknown or misplaced key, a boolean or text where a number goes, a parameter
            the Plant does not have or has at 0, reversed bounds, a bound that makes a value non-physical.
        """
        if not isinstance(table, dict):
            raise StudyError(f"{source}: give a table of {', '.join(SECTIONS)}")
        for key in table:
            if key not in SECTIONS:
                hint = " (a parameter goes under [parameters.NAME])" if key in PLANT.defaults() else ""
                raise StudyError(f"{source}: unknown key {key!r} at its top{hint}; its sections are "
                                 f"{', '.join(SECTIONS)}")
        factors = []
        parameters = table.get("parameters", {})
        if not isinstance(parameters, dict):
            raise StudyError(f"{source}: [parameters] must be a table of parameters")
        if plant is None:
            real = {v.name: (v.start, v.min, v.max, v.unit) for v in PLANT.variables
                    if v.causality == "parameter" and v.type == "Real"}
            whose = "the Plant"
        else:
            real, whose = plant.real_parameters(), f"the plant {plant.name}"
        starts = []
        for name, entry in parameters.items():
            where = f"{source}: Plant.{name}"
            if name not in real:
                raise StudyError(f"{where} is not a Real parameter of {whose} (its Real parameters: "
                                 f"{', '.join(sorted(real)) or 'none'})")
            f = _factor(name, entry, where)
            start, low, high, unit = real[name]
            if start == 0:
                raise StudyError(f"{where}: its nominal value is 0, which no factor changes")
            for bound, value in (("low", f.low), ("high", f.high)):
                if not low <= value * start <= high:
                    raise StudyError(f"{where}: the factor {bound} = {value:g} makes it {value * start:g} "
                                     f"{unit}, outside its physical range [{low:g}, {high:g}] {unit}")
            factors.append(f)
            starts.append((name, float(start), unit))
        sensors = table.get("sensors", {})
        if not isinstance(sensors, dict):
            raise StudyError(f"{source}: [sensors] must be a table (on = the share of plants with sensor models)")
        if sensors and plant is not None:
            raise StudyError(f"{source}: [sensors] switches our Plant's sensor models; the plant {plant.name} has "
                             "none (vary its own parameters under [parameters.NAME])")
        for key in sensors:
            if key != "on":
                raise StudyError(f"{source}: [sensors] has no key {key!r} (only 'on': the share of plants with "
                                 "the sensor models on; their parameters go under [parameters.NAME])")
        if "on" in sensors:
            p = _number(sensors["on"], f"{source}: [sensors] on")
            if not 0.0 <= p <= 1.0:
                raise StudyError(f"{source}: [sensors] on = {p:g} must be a share, within [0, 1]")
            if p > 0:
                factors.append(Factor("sensors", "bernoulli", 0.0, 1.0, p=p))
        references = table.get("reference", {})
        if not isinstance(references, dict):
            raise StudyError(f"{source}: [reference] must be a table of {', '.join(REFERENCE_FACTORS)}")
        for name, entry in references.items():
            if name not in REFERENCE_FACTORS:
                raise StudyError(f"{source}: [reference] has no factor {name!r} (its factors: "
                                 f"{', '.join(REFERENCE_FACTORS)})")
            f = _factor(f"reference.{name}", entry, f"{source}: reference.{name}")
            if f.low <= 0:
                raise StudyError(f"{source}: reference.{name}: the factor low = {f.low:g} must be positive")
            factors.append(f)
        if not factors:
            raise StudyError(f"{source}: nothing to vary")
        try:
            criteria_ = failures.Criteria.from_dict(table.get("failure", {}), f"{source}: [failure]")
        except failures.CriteriaError as err:
            raise StudyError(str(err)) from None
        levels = table.get("spec", {})
        if not isinstance(levels, dict):
            raise StudyError(f"{source}: [spec] must be a table of {', '.join(SPEC_KEYS)} (levels in m)")
        for key, value in levels.items():
            if key not in SPEC_KEYS:
                raise StudyError(f"{source}: [spec] has no key {key!r} (its keys: {', '.join(SPEC_KEYS)}, in m)")
            if _number(value, f"{source}: [spec] {key}") <= 0:
                raise StudyError(f"{source}: [spec] {key} = {value!r} must be a positive level in m")
        return cls(tuple(factors), criteria_, tuple((SPEC_KEYS[k], float(v)) for k, v in levels.items()),
                   tuple(starts))

    @classmethod
    def read(cls, path: Path | None, plant=None) -> "Spec":
        """The spec in a TOML or JSON file, or the default (our Plant's parameters: not a foreign plant's).

        Parameters
        ----------
        plant : hydrostudies.plants.ForeignPlant, optional
            A foreign plant, whose own parameters the spec names.

        Returns
        -------
        Spec
        """
        if path is None:
            if plant is not None:
                listed = ", ".join(plant.parameters) or "none"
                raise StudyError(f"--plant {plant.name}: the default spec varies our Plant's parameters; give "
                                 f"--spec FILE with factors on the plant's own (its Real parameters: {listed})")
            return cls.from_dict(DEFAULT_SPEC, "the default spec")
        path = Path(path)
        try:
            text = path.read_bytes()
        except OSError as err:
            raise StudyError(f"--spec {path}: {err.strerror or err}") from None
        try:
            if path.suffix.lower() == ".json":
                table = json.loads(text)
            else:
                import tomllib
                table = tomllib.loads(text.decode("utf-8"))
        except Exception as err:  # noqa: BLE001 (a parse error of either format: one line naming the file)
            raise StudyError(f"--spec {path}: not valid {'JSON' if path.suffix.lower() == '.json' else 'TOML'} "
                             f"({err})") from None
        return cls.from_dict(table, f"--spec {path}", plant)

    def as_dict(self) -> dict:
        """The spec as plain data (what study.json records).

        Returns
        -------
        dict
        """
        out = {"factors": {f.name: {k: v for k, v in asdict(f).items() if k != "name" and v is not None}
                           for f in self.factors}, "failure": self.failure.as_dict()}
        if self.levels:
            out["spec"] = dict(self.levels)
        return out

    @property
    def names(self) -> list[str]:
        """The factors' names, in order.

        Returns
        -------
        list of str
        """
        return [f.name for f in self.factors]


def plants(design: str, samples: int, spec: Spec) -> int:
    """How many plants a design of ``samples`` makes: sample 0 and ``samples`` - 1 for a Latin hypercube; sample 0
    and the Saltelli design of base ``samples`` for Sobol.

    Returns
    -------
    int
    """
    return samples if design == "lhs" else 1 + statistics.design_size(spec.names, samples)


def draw(spec: Spec, samples: int, seed: int, design: str = "lhs") -> np.ndarray:
    """The factors of each plant: row 0 the nominal plant, then the design's points.

    Returns
    -------
    numpy.ndarray
        ``(plants, len(spec.factors))``.
    """
    if design not in DESIGNS:
        raise StudyError(f"--design {design!r} is not one of {', '.join(DESIGNS)}")
    if samples < 1:
        raise StudyError(f"--samples {samples}: a study needs at least 1 sample (sample 0 is the nominal plant)")
    if design == "lhs":
        from scipy.stats import qmc  # imported after the checks (scipy.stats takes most of a second)
        u = qmc.LatinHypercube(d=len(spec.factors), seed=seed).random(samples - 1) if samples > 1 else None
    else:
        try:
            statistics.check_sobol_base(samples)
            u = statistics.sobol_design(spec.names, samples, seed)
        except ValueError as err:
            raise StudyError(f"--samples {samples}: {err}") from None
    factors = np.array([[f.nominal for f in spec.factors]], dtype=float)
    if u is not None:
        factors = np.vstack([factors, np.column_stack([f.quantile(u[:, j]) for j, f in enumerate(spec.factors)])])
    return factors


def _levels(amplitude: float, count: int) -> str:
    pattern = (0.0, 1.0, 0.0, -1.0)
    return " ".join(repr(pattern[k % 4] * amplitude) for k in range(count))


def sample_parameters(spec: Spec, factors, sample: int, reference: str, t_end: float, tables=None) -> dict:
    """The parameters of one sample's loop on ``reference``: the Plant's, and the Reference's where they differ
    from its defaults, ``{"Plant": {...}, "Reference": {...}}``.  A reference from a file (``tables`` holds its
    table) takes the amplitude factor on its positions; hold, transition and frequency are not its.

    Returns
    -------
    dict
    """
    plant, ref = {}, {}
    values = dict(zip(spec.names, (float(x) for x in factors)))
    for name, start, _ in spec.starts:
        plant[name] = float(start * values[name])
    if values.get("sensors", 0.0) == 1.0:
        plant.update(sensors=1, noise_seed=sample + 1)
    amplitude = values.get("reference.amplitude", 1.0)
    nominal = REFERENCE.defaults()
    if tables and reference in tables:
        if amplitude != 1.0:
            positions = [float(y) * amplitude for y in tables[reference]["table_values"].split()]
            ref["table_values"] = " ".join(repr(y) for y in positions)
    elif reference == "sine":
        if amplitude != 1.0:
            ref["amplitude"] = nominal["amplitude"] * amplitude
        if values.get("reference.frequency", 1.0) != 1.0:
            ref["frequency"] = nominal["frequency"] * values["reference.frequency"]
    elif any(values.get(f"reference.{k}", 1.0) != 1.0 for k in ("amplitude", "hold", "transition")):
        hold, transition = values.get("reference.hold", 1.0), values.get("reference.transition", 1.0)
        first, spacing = hold * 1.0, hold * 2.0  # the nominal switching times are 1, 3, 5, ... s
        times = [first + k * spacing for k in range(int((t_end - first) / spacing) + 1) if first + k * spacing < t_end]
        ref.update(levels=_levels(0.05 * amplitude, len(times) + 1), times=" ".join(repr(t) for t in times),
                   transition=nominal["transition"] * transition)
    return {"Plant": plant, "Reference": ref}


def reference_period(parameters: dict, reference: str) -> float | None:
    """The period of a periodic reference (the sine's), for the oscillation detector; None otherwise.

    Returns
    -------
    float or None
    """
    if reference != "sine":
        return None
    return 1.0 / parameters.get("Reference", {}).get("frequency", REFERENCE.defaults()["frequency"])


# -- the work of a task ---------------------------------------------------------------------------

#: The participants of this process's runs, instantiated once and reset between runs: core instances and FMUs
#: (ours in engine "fmu", a foreign controller's or plant's in any engine).
_PARTICIPANTS: dict = {}


def _participants(scenario: Scenario, lane: int = 0) -> list:
    """The loop's participants, started: (cache key, participant) each.  Each is instantiated once per process and
    reset between runs (a fresh FMU where one refuses fmi2Reset); a core instance whose start fails fails the run
    as a fresh one would (its parameters are the run's).  Loops that run at once (:func:`run_lanes`) take
    instances of their own, one set per ``lane``."""
    from cosim.participant import CoSimulationError
    sets = scenario.parameter_sets()
    out = []
    try:
        for name in scenario.names:
            foreign = scenario.foreign_file(name)
            if scenario.engine == "core" and foreign is None:
                key = (name, "core", scenario.libraries[name], lane)
            else:
                path = foreign or scenario.fmu_path(name)
                ports = scenario.plant.get("ports") if scenario.plant and name == "Plant" else scenario.ports
                key = (name, str(path.resolve()), path.stat().st_mtime_ns, repr(ports), lane)
            participant = _PARTICIPANTS.pop(key, None)
            fresh = participant is None
            if fresh:
                participant = scenario.participant(name)
            out.append((key, participant))
            try:
                if fresh:
                    participant.start(0.0, scenario.t_end)
                else:
                    participant.restart(sets[name], 0.0, scenario.t_end)
            except CoSimulationError:
                if fresh or key[1] == "core":
                    raise
                # an FMU that cannot be reset: a fresh instance
                out.pop()
                participant.free_instance()
                participant = scenario.participant(name)
                out.append((key, participant))
                participant.start(0.0, scenario.t_end)
            except Exception as err:  # noqa: BLE001 (the core's own error type: the master's report)
                if key[1] != "core":
                    raise
                raise CoSimulationError(name, 0.0, str(getattr(err, "message", err)),
                                        status=getattr(err, "status", 3)) from None
    except BaseException:
        _release(out, failed=True)
        raise
    return out


def _release(used, failed: bool) -> None:
    """After a run: its participants back into the cache; those of a run that failed are freed (the next run
    starts fresh ones)."""
    for key, participant in used:
        if not failed:
            _PARTICIPANTS[key] = participant
        else:
            participant.free_instance()


def failed_row(sample: int, controller: dict, reference: str, status: str, message: str) -> dict:
    """The row of a run that did not reach its end.

    Returns
    -------
    dict
    """
    return {"sample": sample, "controller": controller["name"], "reference": reference, "status": status,
            "figure": math.nan, "message": message}


def crashed_row(sample: int, controller: dict, reference: str, error: Exception) -> dict:
    """The row of a run that a participant's error ended, its status the kind of that error.

    Returns
    -------
    dict
    """
    return failed_row(sample, controller, reference, failures.crash_kind(str(error), controller["fmu"]), str(error))


def run_one(task: dict, sample: int, parameters: dict, controller: dict, reference: str) -> dict:
    """One closed loop of one sample: its criteria per window, its oscillation figure and its status.

    A foreign controller's loop runs in this process's sandbox (:mod:`hydrostudies.isolation`), its FMU file
    written from the task's bytes where this machine does not have it: a crash or hang of its binary is the
    run's failure (``fmu_crashed``, ``fmu_hung``), and this worker goes on.  The sandbox returns the recorded
    signals; the criteria and the detector are computed here, as for every controller.

    Returns
    -------
    dict
        A row of samples.csv.
    """
    contender = controller.get("contender")
    if contender is not None or task.get("plant"):
        from . import isolation
        path, inner = _sandboxed(controller) if contender is not None else (None, controller)
        # the loop's own data only: not the batch's other samples, nor the FMUs' bytes again
        loop = {k: v for k, v in task.items() if k not in ("samples", "controllers")}
        plant = _shipped_plant(task["plant"]) if task.get("plant") else None
        if plant is not None:
            loop["plant"] = plant
        who = " with ".join(Path(p).name for p in (path, plant and plant["path"]) if p)
        try:
            outcome = isolation.call(simulate, loop, sample, parameters, inner, reference, who=who,
                                     timeout=task.get("run_timeout"))
        except isolation.RunFailed as err:
            return failed_row(sample, controller, reference, err.status, str(err))
    else:
        outcome = simulate(task, sample, parameters, controller, reference)
    if "row" in outcome:
        return outcome["row"]
    return judged(task, sample, outcome["parameters"], controller, reference, outcome["recording"],
                  outcome["monitor"])


#: The foreign controllers this process has run: sha256 -> (its file here, the controller entry without its bytes).
_SANDBOXED: dict = {}


def _sandboxed(controller: dict) -> tuple[Path, dict]:
    """A foreign controller's FMU file on this machine (written from the task's bytes the first time) and its entry
    as the sandbox takes it, once per process."""
    from .contenders import Contender
    digest = controller["contender"]["sha256"]
    known = _SANDBOXED.get(digest)
    if known is None or known[1]["name"] != controller["name"] or not known[0].is_file():
        c = Contender.from_plain(controller["contender"])
        known = _SANDBOXED[digest] = (Path(c.path), dict(controller, contender=c.plain()))
    return known[0], dict(known[1], parameters=controller.get("parameters", {}))


#: The foreign plants this process has run: sha256 -> the plant as plain data, its FMU a file here.
_SHIPPED_PLANTS: dict = {}


def _shipped_plant(entry: dict) -> dict:
    """A foreign plant's entry with its FMU a file of this machine (written from the task's bytes the first time),
    without the bytes, once per process."""
    from .plants import ForeignPlant
    known = _SHIPPED_PLANTS.get(entry["sha256"])
    if known is None or not Path(known["path"]).is_file():
        known = _SHIPPED_PLANTS[entry["sha256"]] = ForeignPlant.from_plain(entry).plain()
    return known


def _scenario(task: dict, parameters: dict, controller: dict, reference: str) -> tuple:
    """The loop of one sample as a :class:`Scenario`, and its parameters (the controller's included).

    Returns
    -------
    tuple
    """
    parameters = dict(parameters)
    if controller.get("parameters"):
        parameters[controller["fmu"]] = dict(controller["parameters"], **parameters.get(controller["fmu"], {}))
    contender = controller.get("contender") or {}
    scenario = Scenario(controller["name"], reference, task["t_end"], task["step_size"], task["scheme"],
                        Path(task["fmu_dir"]), {k: dict(v) for k, v in parameters.items() if v}, task["engine"],
                        controller["fmu"], task.get("libraries"), controller_file=contender.get("path"),
                        ports=contender.get("ports") or None,
                        sample_period=contender.get("sample_period", "T_s") if contender else "T_s",
                        reference_table=(task.get("reference_tables") or {}).get(reference),
                        plant=task.get("plant"))
    return scenario, parameters


def simulate(task: dict, sample: int, parameters: dict, controller: dict, reference: str) -> dict:
    """The loop of one sample, recording :data:`RECORDED`.

    Returns
    -------
    dict
        ``row`` (a failed run's row), or ``recording``, ``parameters`` (the loop's, the controller's included)
        and ``monitor`` (what the tracking monitor saw: None, or (worst error, when)).
    """
    from cosim.master import CoSimulation
    from cosim.participant import CoSimulationError, Interrupted
    criteria_ = failures.Criteria(**task["failure"])
    scenario, parameters = _scenario(task, parameters, controller, reference)
    used = []
    # a search (the tuning) ends a run once it has lost tracking: a failed run counts only as failed there
    monitor = failures.TrackingMonitor(criteria_.divergence) if task.get("stop_when_lost") else None
    sinks = [monitor] if monitor else []
    try:
        used = _participants(scenario)
        # a foreign plant may give no spool position: SAT is then not measured
        record = [n for n in RECORDED if n != "x_v" or not scenario.plant or "x_v" in scenario.plant["outputs"]]
        recording = CoSimulation([s for _, s in used], scenario.step_size, scenario.scheme).run(
            scenario.t_end, record=record, start=False, free=False, sinks=sinks)
        _release(used, failed=False)
    except Interrupted:
        _release(used, failed=True)
        raise KeyboardInterrupt from None  # Ctrl-C stops the study; it is not the plant's failure
    except (CoSimulationError, ValueError, OSError) as err:
        _release(used, failed=True)  # a participant that failed is not reused: the next run starts a fresh one
        return {"row": crashed_row(sample, controller, reference, err)}
    return {"recording": recording, "parameters": parameters,
            "monitor": None if monitor is None else (monitor.worst, monitor.at)}


def judged(task: dict, sample: int, parameters: dict, controller: dict, reference: str, recording,
           monitor) -> dict:
    """The row of a run that reached its end (or that the tracking monitor ended): criteria and status.

    Returns
    -------
    dict
    """
    criteria_ = failures.Criteria(**task["failure"])
    row = {"sample": sample, "controller": controller["name"], "reference": reference, "status": "ok",
           "figure": math.nan, "message": ""}
    if recording.metadata.get("stopped"):
        worst, at = monitor
        row.update(status="runaway", figure=worst,
                   message=f"ran away at t = {at:g} s (ended there): |y_r - y| = {worst:g} m")
        return row
    t = recording.time
    run = criteria.Run(t, recording["y_r"] - recording["y"], spool_opening(recording), spool_limit(recording))
    for window, t_s in WINDOWS.items():
        # a run shorter than a window's start has no value there (NaN: "—" in the report)
        values = criteria.run_criteria(run, t_s) if t_s < t[-1] else dict.fromkeys(RUN_CRITERIA, math.nan)
        for name, value in values.items():
            row[f"{window}_{name}"] = value
    # the APA after the start-up, the verdict's headline APA (hydrostudies.verdict says why)
    row["settled_APA"] = criteria.CRITERIA["APA"].compute(run, STARTUP) if STARTUP < t[-1] else math.nan
    found = failures.oscillation(t, run.e, recording["y_r_d1"], criteria_, reference_period(parameters, reference))
    row["oscillation"], row["oscillation_frequency"] = found.amplitude, found.frequency
    row["status"], row["figure"] = failures.judge({"APA": row["entire_APA"], "SAT": row["entire_SAT"],
                                                   "oscillation": found.amplitude}, criteria_)
    if row["status"] == "limit_cycle":
        row["message"] = f"limit cycle: {found.describe()}"
    return row


def run_batch(task: dict) -> list[dict]:
    """Every controller on every reference for the samples of ``task`` (plain data).

    Our controllers on the core engine run their samples at once (:func:`run_lanes`); the others, and a search's
    runs, one by one (:func:`run_one`).  The rows are the same either way, to the bit.

    Returns
    -------
    list of dict
        One row per sample x controller x reference.
    """
    together = (task["engine"] == "core" and not task.get("plant") and not task.get("stop_when_lost")
                and len(task["samples"]) > 1)
    rows = {}
    for controller in task["controllers"]:
        for reference in task["references"]:
            if together and controller.get("contender") is None:
                for sample, row in zip((s for s, _ in task["samples"]), run_lanes(task, [
                        (sample, by_reference[reference]) for sample, by_reference in task["samples"]],
                        controller, reference)):
                    rows[sample, controller["name"], reference] = row
            else:
                for sample, by_reference in task["samples"]:
                    rows[sample, controller["name"], reference] = run_one(task, sample, by_reference[reference],
                                                                          controller, reference)
    return [rows[sample, controller["name"], reference] for sample, _ in task["samples"]
            for controller in task["controllers"] for reference in task["references"]]


def run_lanes(task: dict, samples: list, controller: dict, reference: str) -> list[dict]:
    """The loops of several samples with one controller on one reference, at once: the master's
    :meth:`~cosim.master.CoSimulation.run_lanes` on each sample's core instances (each lane its own, kept and
    reset between runs), the Plant stepping 4 samples at a time in AVX2's lanes.  A run's row is
    :func:`run_one`'s, to the bit (tests/test_lanes.py); a run that fails ends alone.

    Parameters
    ----------
    samples : list of (int, dict)
        Each sample and its parameters (:func:`sample_parameters`).

    Returns
    -------
    list of dict
        The samples' rows, in their order.
    """
    from cosim.master import CoSimulation
    from cosim.participant import CoSimulationError
    out: dict = {}
    running = []  # (sample, parameters, participants)
    try:
        for lane, (sample, parameters) in enumerate(samples):
            scenario, parameters = _scenario(task, parameters, controller, reference)
            try:
                running.append((sample, parameters, _participants(scenario, lane)))
            except (CoSimulationError, ValueError, OSError) as err:
                out[sample] = crashed_row(sample, controller, reference, err)
        if running:
            lanes = [[p for _, p in used] for _, _, used in running]
            results = CoSimulation(lanes[0], task["step_size"], task["scheme"]).run_lanes(
                lanes, task["t_end"], record=list(RECORDED))
            for (sample, parameters, used), result in zip(running, results):
                failed = isinstance(result, CoSimulationError)
                _release(used, failed=failed)
                out[sample] = (crashed_row(sample, controller, reference, result) if failed
                               else judged(task, sample, parameters, controller, reference, result, None))
            running = []
    except BaseException:
        for _, _, used in running:
            _release(used, failed=True)
        raise
    return [out[sample] for sample, _ in samples]


# -- the study ------------------------------------------------------------------------------------

@dataclass
class Study:
    """What a study is: its identity decides whether ``--resume`` may continue a folder."""

    spec: Spec
    samples: int
    seed: int
    engine: str = "core"
    fmu_dir: Path = DEFAULT_FMU_DIR
    t_end: float = T_END
    step_size: float = STEP_SIZE
    scheme: str = "gauss-seidel"
    controllers: tuple = ()
    references: tuple = tuple(REFERENCES)
    design: str = "lhs"
    parameters: dict = field(default_factory=dict)  # the controllers' FMU -> name -> value (``--params``)
    #: references from files (hydrostudies.duty_cycle): name -> the Reference's table parameters
    reference_tables: dict = field(default_factory=dict)
    #: and what the reports name of each file (its path, sha256, points, length, peaks)
    reference_files: dict = field(default_factory=dict)
    run_timeout: float | None = None  # s: a foreign controller's run beyond it is hung (hydrostudies.isolation)
    #: a foreign plant (hydrostudies.plants.ForeignPlant) in place of ours, in every loop; None: ours
    plant: object = None

    def __post_init__(self):
        from .contenders import Contender, registered
        if self.engine not in ENGINES:
            raise StudyError(f"--engine {self.engine!r} is not one of {', '.join(ENGINES)}")
        if self.design not in DESIGNS:
            raise StudyError(f"--design {self.design!r} is not one of {', '.join(DESIGNS)}")
        self.fmu_dir, self.references, self.parameters = Path(self.fmu_dir), tuple(self.references), dict(self.parameters)
        if not self.controllers:
            self.controllers = tuple(CONTROLLERS)
        contenders = []
        for entry in self.controllers:
            if isinstance(entry, Contender):
                contenders.append(entry)
            elif entry in CONTROLLERS:
                contenders.append(registered(entry))
            else:
                raise StudyError(f"controller {entry!r} is not one of {', '.join(sorted(CONTROLLERS))}")
        #: every controller of the study, registered or foreign (hydrostudies.contenders); ``controllers`` their keys
        self.contenders = tuple(contenders)
        self.controllers = tuple(c.key for c in contenders)
        if self.samples < 1:
            raise StudyError(f"--samples {self.samples}: a study needs at least 1 sample "
                             "(sample 0 is the nominal plant)")
        for reference in self.references:
            if reference not in REFERENCES and reference not in self.reference_tables:
                raise StudyError(f"reference {reference!r} is not one of {', '.join(REFERENCES)} nor a file's")

    def contender(self, key: str):
        """The controller of a row's key.

        Returns
        -------
        hydrostudies.contenders.Contender
        """
        return next(c for c in self.contenders if c.key == key)

    def label(self, key: str) -> str:
        """A controller's name in tables and figures.

        Returns
        -------
        str
        """
        return self.contender(key).label

    @property
    def plants(self) -> int:
        """How many plants the study runs (sample 0 the nominal one).

        Returns
        -------
        int
        """
        return plants(self.design, self.samples, self.spec)

    def identity(self) -> dict:
        """The study as plain data; two studies with the same identity have the same rows.

        Returns
        -------
        dict
        """
        out = {"spec": self.spec.as_dict(), "design": self.design, "samples": self.samples, "seed": self.seed,
               "engine": self.engine, "t_end": self.t_end, "step_size": self.step_size, "scheme": self.scheme,
               "controllers": {c.key: (f"{c.fmu} ({Path(c.path).name}, sha256 {c.sha256[:16]})" if c.foreign
                                       else c.fmu) for c in self.contenders}, "references": list(self.references)}
        if self.parameters:
            out["parameters"] = self.parameters
        if self.reference_tables:
            out["reference_tables"] = self.reference_tables
        if self.plant is not None:
            out["plant"] = f"{self.plant.model} ({self.plant.name}, sha256 {self.plant.sha256[:16]})"
        if self.engine == "fmu":
            out["fmus"] = {name: _guid(Path(self.fmu_dir) / f"{name}.fmu") for name in self._ours()}
        return out

    def _ours(self) -> tuple:
        """The models of the study that are ours (not a foreign FMU)."""
        return ("Reference", *(("Plant",) if self.plant is None else ()),
                *(c.fmu for c in self.contenders if not c.foreign))

    def provenance(self) -> dict:
        """What ran as each controller (:meth:`hydrostudies.contenders.Contender.provenance`).

        Returns
        -------
        dict
        """
        return {c.key: c.provenance(self.engine, self.fmu_dir) for c in self.contenders}

    def plant_provenance(self) -> dict:
        """What ran as the plant: a foreign FMU's file, sha256, FMI version and tool, or ours.

        Returns
        -------
        dict
        """
        from .plants import our_provenance
        return self.plant.provenance() if self.plant is not None else our_provenance(self.engine, self.fmu_dir)

    def libraries(self) -> dict | None:
        """Engine "core": the core library of every model of the study, model -> path (plain data for a worker).

        Returns
        -------
        dict or None
        """
        if self.engine != "core":
            return None
        import fmus
        from hydroservo.ondemand import library_for
        return {name: str(library_for(fmus.spec(name)).path) for name in self._ours()}

    def columns(self) -> list[str]:
        """The columns of samples.csv.

        Returns
        -------
        list of str
        """
        return (["sample", "controller", "reference"] + [f"factor_{n}" for n in self.spec.names] +
                list(NUMBERS[:-1]) + ["status", "figure", "message"])

    def tasks(self, factors: np.ndarray, skip=(), batch: int = BATCH) -> list[dict]:
        """The work, ``batch`` samples per task, without the samples in ``skip``.

        Returns
        -------
        list of dict
        """
        todo = [k for k in range(self.plants) if k not in set(skip)]
        base = {"engine": self.engine, "fmu_dir": str(Path(self.fmu_dir).resolve()), "t_end": self.t_end,
                "step_size": self.step_size, "scheme": self.scheme, "references": list(self.references),
                "controllers": [controller_entry(c, self.parameters.get(c.fmu, {})) for c in self.contenders],
                "libraries": self.libraries(), "failure": self.spec.failure.as_dict(),
                "run_timeout": self.run_timeout, "reference_tables": self.reference_tables,
                "plant": self.plant.plain(ship=True) if self.plant is not None else None}
        tables = self.reference_tables
        return [dict(base, samples=[(k, {ref: sample_parameters(self.spec, factors[k], k, ref, self.t_end, tables)
                                          for ref in self.references}) for k in todo[i:i + batch]])
                for i in range(0, len(todo), batch)]

    def command(self, row: dict) -> str:
        """The ``cosim run`` command that reproduces a row's run.

        Returns
        -------
        str
        """
        import shlex
        sample = int(row["sample"])
        factors = [float(row[f"factor_{n}"]) for n in self.spec.names]
        parameters = sample_parameters(self.spec, factors, sample, row["reference"], self.t_end,
                                       self.reference_tables)
        contender = self.contender(row["controller"])
        reference = self.reference_files[row["reference"]]["file"] if row["reference"] in self.reference_files \
            else row["reference"]
        argv = ["cosim", "run", "--controller", contender.path if contender.foreign else row["controller"],
                "--reference", reference]
        if contender.map_file:
            argv += ["--map", contender.map_file]
        if self.plant is not None:
            argv += ["--plant", self.plant.path] + (["--plant-map", self.plant.map_file] if self.plant.map_file else [])
        if self.t_end != T_END:
            argv += ["--t-end", repr(self.t_end)]
        if self.engine == "core":
            argv += ["--engine", "core"]
        elif Path(self.fmu_dir) != DEFAULT_FMU_DIR:
            argv += ["--fmu-dir", str(self.fmu_dir)]
        parameters[contender.fmu] = self.parameters.get(contender.fmu, {})
        for fmu in ("Plant", "Reference", contender.fmu):
            for name, value in parameters[fmu].items():
                argv += ["--set", f"{fmu}.{name}={value!r}" if isinstance(value, float) else f"{fmu}.{name}={value}"]
        return " ".join(shlex.quote(a) for a in argv)


def controller_entry(contender, parameters: dict | None = None) -> dict:
    """A controller as a task carries it: its key, its instance name, its parameters, and a foreign one's
    contender with its FMU's bytes (the workers need not share this disk).

    Returns
    -------
    dict
    """
    out = {"name": contender.key, "fmu": contender.fmu, "parameters": dict(parameters or {})}
    if contender.foreign:
        out["contender"] = contender.plain(ship=True)
    return out


def _guid(path: Path) -> str:
    from fmpy import read_model_description
    if not path.is_file():
        raise StudyError(f"{path} not found (build the FMUs with: python build_fmus.py)")
    try:
        return read_model_description(str(path)).guid
    except Exception as err:  # noqa: BLE001
        raise StudyError(f"{path} is not a readable FMU ({type(err).__name__}: {err})") from None


class SampleTable:
    """samples.csv: rows appended as their batch completes, every kept row checked on resume, sorted at the end."""

    def __init__(self, path: Path, study: Study, factors: np.ndarray):
        self.path = Path(path)
        self.study = study
        self.factors = factors
        self.columns = study.columns()
        self.runs_per_sample = len(study.controllers) * len(study.references)

    def valid(self, row: dict) -> bool:
        """Whether a row read back is one this study wrote, whole: its sample, controller and reference, its
        factors to the bit, a known status, and criteria that a run of that status has.

        Returns
        -------
        bool
        """
        if None in row or any(row.get(c) is None for c in self.columns):  # too many or too few fields
            return False
        try:
            sample = int(row["sample"])
        except ValueError:
            return False
        if not (0 <= sample < len(self.factors) and row["controller"] in self.study.controllers
                and row["reference"] in self.study.references and row["status"] in failures.STATUSES):
            return False
        if any(row[f"factor_{n}"] != repr(float(x)) for n, x in zip(self.study.spec.names, self.factors[sample])):
            return False
        numbers = NUMBERS
        crashed = row["status"] in failures.KINDS and failures.KINDS[row["status"]].crash
        try:
            values = [float(row[k]) if row[k] != "" else None for k in numbers]
        except ValueError:
            return False
        if crashed:
            return all(v is None for v in values) and row["message"] != ""
        return all(v is not None for v in values)

    def read(self) -> list[dict]:
        """The rows in the file, without a last line cut short (an interrupted write) and without any row that is
        not :meth:`valid`.

        Returns
        -------
        list of dict
        """
        if not self.path.exists():
            return []
        text = self.path.read_bytes().decode("utf-8", "replace")
        if text and not text.endswith("\n"):
            text = text[:text.rfind("\n") + 1]  # the torn last line
        rows = list(csv.DictReader(io.StringIO(text, newline="")))
        return [r for r in rows if self.valid(r)]

    def done(self) -> dict[int, list[dict]]:
        """The samples with all their rows in the file, each row whole and this study's.

        Returns
        -------
        dict
            sample -> its rows.
        """
        by: dict[int, dict] = {}
        for row in self.read():
            by.setdefault(int(row["sample"]), {})[(row["controller"], row["reference"])] = row
        return {k: list(rows.values()) for k, rows in by.items() if len(rows) == self.runs_per_sample}

    def start(self, kept: dict) -> None:
        """Rewrite the file with the rows ``kept`` (from :meth:`done`), ready to append."""
        with open(self.path, "w", newline="") as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writeheader()
            for k in sorted(kept):
                writer.writerows(kept[k])

    def append(self, rows: list[dict]) -> None:
        """Add finished rows (flushed: an interruption keeps them)."""
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, self.columns)
            for row in rows:
                writer.writerow(self.format(row))

    def format(self, row: dict) -> dict:
        """A result row as text: numbers with repr (exact), a crashed run's criteria empty.

        Returns
        -------
        dict
        """
        out = {"sample": row["sample"], "controller": row["controller"], "reference": row["reference"],
               "status": row["status"], "message": row["message"].replace("\n", " ")}
        for name, x in zip(self.study.spec.names, self.factors[row["sample"]]):
            out[f"factor_{name}"] = repr(float(x))
        for key in NUMBERS:
            out[key] = repr(float(row[key])) if key in row else ""
        if failures.KINDS.get(row["status"]) is not None and failures.KINDS[row["status"]].crash:
            out["figure"] = ""
        return out

    def finish(self) -> list[dict]:
        """Sort the file by sample, controller and reference; return its rows.

        Returns
        -------
        list of dict
        """
        order = {c: i for i, c in enumerate(self.study.controllers)}
        refs = {r: i for i, r in enumerate(self.study.references)}
        rows = self.read()
        rows.sort(key=lambda r: (int(r["sample"]), order[r["controller"]], refs[r["reference"]]))
        with open(self.path, "w", newline="") as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writeheader()
            writer.writerows(rows)
        return rows


def write_parquet(rows: list[dict], columns: list[str], path: Path) -> Path:
    """samples.csv's rows as a Parquet table at ``path``: the sample an int64, the names and statuses strings, every
    number a float64 (an empty cell, a crashed run's criterion, is null).  For studies of 100,000 runs and more,
    whose CSV is slow to read; samples.csv is written as always.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    StudyError
        pyarrow is not installed.
    """
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise StudyError("--parquet needs pyarrow (pip install 'hydroservo[parquet]')") from None
    texts = {"controller", "reference", "status", "message"}
    arrays = {}
    for name in columns:
        cells = [row.get(name, "") for row in rows]
        if name == "sample":
            arrays[name] = pa.array([int(x) for x in cells], type=pa.int64())
        elif name in texts:
            arrays[name] = pa.array(cells, type=pa.string())
        else:
            arrays[name] = pa.array([float(x) if x != "" else None for x in cells], type=pa.float64())
    pq.write_table(pa.table(arrays), path)
    return path


def prepare(study: Study, out: Path, resume: bool):
    """Check the output folder and what it holds, writing nothing yet.

    Returns
    -------
    table : SampleTable
    done : dict
        The samples already finished (``--resume``).
    commit : callable
        Writes study.json and the table's finished rows: call it once the study can start.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise StudyError(f"--out {out} is a file, not a folder")
    identity = study.identity()
    stamp = out / "study.json"
    table = SampleTable(out / "samples.csv", study, draw(study.spec, study.samples, study.seed, study.design))
    done = {}
    if stamp.exists():
        try:
            previous = json.loads(stamp.read_text())
        except (OSError, ValueError):
            raise StudyError(f"--out {out}: its study.json is unreadable; use another folder") from None
        if not resume:
            raise StudyError(f"--out {out} already holds a study ({len(table.done())} samples done): give --resume "
                             f"to continue it, or another folder")
        if previous != identity:
            key = next(k for k in sorted(set(previous) | set(identity)) if previous.get(k) != identity.get(k))
            raise StudyError(f"--resume: {out} holds a different study ({key}: {_short(previous.get(key))} there, "
                             f"{_short(identity.get(key))} here)")
        done = table.done()
    elif resume and (out / "samples.csv").exists():
        raise StudyError(f"--resume: {out} holds no study.json, so nothing says what its samples are")
    elif resume:
        raise StudyError(f"--resume: {out} holds no study to continue (no study.json); leave out --resume to start "
                         "one there")

    def commit():
        try:
            out.mkdir(parents=True, exist_ok=True)
            stamp.write_text(json.dumps(identity, indent=2))
            table.start(done)
        except OSError as err:
            raise StudyError(f"--out {out}: cannot write ({err.strerror or err})") from None

    return table, done, commit


def _short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def study(plan: Study, out: Path, *, resume: bool = False, scheduler: str | None = None, workers: int | None = None,
          batch: int = BATCH, progress=None, figures: bool = True, parquet: bool = False) -> dict:
    """Run the study ``plan``, write samples.csv, summary.json and report.md into ``out`` (with its figures in
    ``out/figures`` unless ``figures`` is false: some 2 s of matplotlib, which the tests of rows and
    tables skip).

    Parameters
    ----------
    plan : Study
        What the study is (its spec, plants, controllers, references, engine, ...): what ``--resume`` checks.
    resume : bool
        Continue the study in ``out`` (its finished rows checked and kept).
    scheduler, workers : optional
        Where it runs (:class:`hydrostudies.cluster.Cluster`): a scheduler's address, ``"none"`` (in this
        process), or a local cluster of ``workers``.
    batch : int
        Plants per task.
    progress : callable, optional
        ``progress(done, total)`` as plants finish.
    parquet : bool
        Write samples.parquet beside samples.csv (:func:`write_parquet`).

    Returns
    -------
    dict
        The summary (:func:`hydrostudies.robustness_report.summarise`), with ``wall_time``.

    Raises
    ------
    StudyError
        Bad input, before anything runs.
    KeyboardInterrupt
        Ctrl-C: the rows of every finished batch are in samples.csv.
    """
    from .robustness_report import report, summarise
    s = plan
    if parquet:  # told before the study runs, not after it
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise StudyError("--parquet needs pyarrow (pip install 'hydroservo[parquet]')") from None
    table, done, commit = prepare(s, out, resume)
    tasks = s.tasks(table.factors, skip=done, batch=batch)
    wall = time.perf_counter()
    finished = len(done)
    try:
        with Cluster(scheduler, workers) as cluster:
            commit()  # the folder is written only once the study can run
            if progress is not None:
                progress(finished, s.plants)
            for rows in cluster.completed(run_batch, tasks, "robustness-batch"):
                table.append(rows)
                finished += len({r["sample"] for r in rows})
                if progress is not None:
                    progress(finished, s.plants)
    except ClusterError as err:
        raise StudyError(str(err)) from None
    rows = table.finish()
    if parquet:
        write_parquet(rows, table.columns, Path(out) / "samples.parquet")
    summary = summarise(s, rows)
    summary["wall_time"] = time.perf_counter() - wall
    summary["resumed_samples"] = len(done)
    (Path(out) / "summary.json").write_text(json.dumps(jsonable(summary), indent=2, allow_nan=False))
    report(s, rows, summary, Path(out), draw=figures)
    return summary


def jsonable(x):
    """JSON-ready: NaN and infinities become null (JSON has no such numbers)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x
