"""The closed loops of this system: Reference -> controller -> Plant, connected by signal name.

A :class:`Scenario` names a registered controller, a reference and the
parameters to change; it builds the three participants either from FMU files
(``engine="fmu"``: the pythonfmu set by default, or any folder of FMUs such as
the native set) or as instances of the compiled core in this process
(``engine="core"``: the same code as the FMUs, without the FMU files).  The
generic master (:mod:`cosim.master`) runs them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.master import CoSimulation
from cosim.participant import FmuParticipant
from cosim.recording import Recording
from fmus.controller import CONTROLLERS, controller as registered

#: Reference name on the command line -> parameters of the Reference.
REFERENCES = {"sine": {"shape": 0}, "step": {"shape": 1}}
REFERENCE_LABELS = {"sine": "sinusoidal", "step": "point-to-point"}
#: References that a tuning's search never sees (its held-out checks): Reference parameters on the two shapes.
HELD_OUT = {
    "sine_1Hz_30mm": ("sine", {"amplitude": 0.03, "frequency": 1.0}),
    "sine_0.2Hz_80mm": ("sine", {"amplitude": 0.08, "frequency": 0.2}),
    "steps_other": ("step", {"levels": "0 0.03 -0.06 0.07 -0.02 0.04 0", "times": "1.5 4 6.5 9 12.5 15.5",
                             "transition": 0.4}),
}
#: The reference's factors of a robustness study: what each scales.
REFERENCE_FACTORS = {"amplitude": "the amplitude of the sine and of the point-to-point levels",
                     "frequency": "the sine's frequency", "hold": "the length of the point-to-point holds",
                     "transition": "the duration of the point-to-point transitions"}
#: The FMUs the commands run by default: the native FMI 2.0 set (what users drop into other tools, and some 14x
#: faster in our loop than the pythonfmu set, which stays for Python hosts: PYTHON_FMU_DIR).
DEFAULT_FMU_DIR = NATIVE_FMU_DIR = Path("build") / "fmus-native"
PYTHON_FMU_DIR = Path("build") / "fmus"
ENGINES = ("fmu", "core")
T_END = 20.0
STEP_SIZE = 1e-3
#: The packages whose versions a recording's sidecar records.
PACKAGES = ("hydroservo", "fmpy", "pythonfmu", "numpy", "scipy", "matplotlib")


@dataclass
class Scenario:
    """One closed-loop run.

    Parameters
    ----------
    controller : str
        A registered controller (``pi``, ``bs1``, ``bs2``, ...).
    reference : {"sine", "step"}
    t_end, step_size : float
        Duration and communication step [s]; the controller samples at its ``T_s``, which is
        the step size unless ``parameters`` set it.
    scheme : {"gauss-seidel", "jacobi"}
    fmu_dir : path
        Folder of the FMUs (engine "fmu").
    parameters : dict
        ``{"Plant": {"p_s": 4e6}, "BS2": {...}, ...}``.
    engine : {"fmu", "core"}
    controller_fmu : str, optional
        The controller's FMU (model) name; looked up in the registry if not given, so a scenario
        built from plain data runs in a process where the controller is not registered.
    libraries : dict, optional
        Engine "core": the core library of each participant, model -> path
        (:func:`hydroservo.ondemand.library_for`); found from the models' declarations if not given,
        so that a scenario handed to another process carries them as plain data.
    controller_file : str, optional
        A foreign controller's FMU (:mod:`hydrostudies.contenders`): it runs as that FMU whatever the
        engine, beside the Reference and the Plant of the engine.
    ports : list, optional
        A foreign controller's renamed ports, (FMU's name, loop's name, scale, loop's unit) each.
    sample_period : str, optional
        The controller's parameter set to the step size (``T_s``; None: it has none).
    plant : dict, optional
        A foreign plant (:class:`hydrostudies.plants.ForeignPlant`, as plain data): it runs as that FMU whatever
        the engine, in place of our Plant.
    """

    controller: str
    reference: str
    t_end: float = T_END
    step_size: float = STEP_SIZE
    scheme: str = "gauss-seidel"
    fmu_dir: Path = DEFAULT_FMU_DIR
    parameters: dict = field(default_factory=dict)
    engine: str = "fmu"
    controller_fmu: str | None = None
    libraries: dict | None = None
    controller_file: str | None = None
    ports: list | None = None
    sample_period: str | None = "T_s"
    #: a reference from a file (hydrostudies.duty_cycle): the Reference's table parameters, ``reference`` its name
    reference_table: dict | None = None
    #: what the recording's sidecar records of that file (its path, sha256, length, peaks)
    reference_file: dict | None = None
    plant: dict | None = None

    @classmethod
    def of(cls, contender, reference: str, **kwargs) -> "Scenario":
        """The loop of a contender (:class:`hydrostudies.contenders.Contender`) on ``reference``.

        Returns
        -------
        Scenario
        """
        return cls(contender.key, reference, controller_fmu=contender.fmu, controller_file=contender.path,
                   ports=[list(p) for p in contender.ports] or None, sample_period=contender.sample_period,
                   **kwargs)

    def __post_init__(self):
        if self.controller_fmu is None:
            if self.controller not in CONTROLLERS:
                raise ValueError(f"controller {self.controller!r} is not one of {sorted(CONTROLLERS)}")
            self.controller_fmu = registered(self.controller).fmu
        if self.reference_table is None and self.reference not in REFERENCES:
            raise ValueError(f"reference {self.reference!r} is not one of {sorted(REFERENCES)}")
        if self.engine not in ENGINES:
            raise ValueError(f"engine {self.engine!r} is not one of {ENGINES}")
        if self.engine == "core" and self.libraries is None:
            import fmus
            from hydroservo.ondemand import library_for
            self.libraries = {name: str(library_for(fmus.spec(name)).path) for name in self.names
                              if self.foreign_file(name) is None}

    @property
    def label(self) -> str:
        """``<controller>_<reference>``, the file stem of the run's recording.

        Returns
        -------
        str
        """
        return f"{self.controller}_{self.reference}"

    @property
    def names(self) -> tuple[str, str, str]:
        """The participants' names, in stepping order.

        Returns
        -------
        tuple of str
        """
        return ("Reference", self.controller_fmu, "Plant")

    def parameter_sets(self) -> dict:
        """Every participant's parameters for this run.

        Returns
        -------
        dict
        """
        names = self.names
        sets = {"Reference": dict(self.reference_table if self.reference_table is not None
                                  else REFERENCES[self.reference]),
                names[1]: {self.sample_period: self.step_size} if self.sample_period else {}, "Plant": {}}
        for fmu, values in self.parameters.items():
            if fmu not in sets:
                raise ValueError(f"no FMU named {fmu!r} in the loop ({', '.join(names)})")
            sets[fmu].update(values)
        return sets

    def fmu_path(self, stem: str) -> Path:
        """The FMU file of ``stem`` in :attr:`fmu_dir`, which must exist.

        Returns
        -------
        pathlib.Path
        """
        path = Path(self.fmu_dir) / f"{stem}.fmu"
        if not path.is_file():
            raise FileNotFoundError(f"{path} not found (build the FMUs with: python build_fmus.py)")
        return path

    def participants(self) -> list:
        """The participants, in stepping order.

        Returns
        -------
        list
            :class:`cosim.participant.FmuParticipant` (engine "fmu") or :class:`hydroservo.core.Instance`
            (engine "core").
        """
        return [self.participant(name) for name in self.names]

    def participant(self, name: str):
        """One participant of the loop, not yet started.

        Returns
        -------
        object
        """
        sets = self.parameter_sets()
        if self.controller_file and name == self.controller_fmu:
            return FmuParticipant(name, Path(self.controller_file), sets[name], ports=self.renames())
        if self.plant and name == "Plant":
            from cosim.participant import Rename
            ports = {p[0]: Rename(p[1], p[2], p[3]) for p in self.plant.get("ports", ())}
            return FmuParticipant(name, Path(self.plant["path"]), sets[name], ports=ports)
        if self.engine == "core":
            from hydroservo.core import Instance, load
            return Instance(name, parameters=sets[name], lib=load(self.libraries[name]))
        s = FmuParticipant(name, self.fmu_path(name), sets[name])
        if s.md.modelName != s.name:
            raise ValueError(f"{s.path} holds the model {s.md.modelName}, not {s.name}")
        return s

    def renames(self) -> dict:
        """A foreign controller's renamed ports, as :class:`cosim.participant.FmuParticipant` takes them.

        Returns
        -------
        dict
        """
        from cosim.participant import Rename
        return {p[0]: Rename(p[1], p[2], p[3]) for p in self.ports or ()}

    @property
    def foreign(self) -> bool:
        """Whether the controller or the plant is a foreign FMU (its runs belong in a sandbox).

        Returns
        -------
        bool
        """
        return bool(self.controller_file or self.plant)

    def foreign_file(self, name: str) -> Path | None:
        """The FMU file of participant ``name`` where it is foreign (the controller's or the plant's), else None.

        Returns
        -------
        pathlib.Path or None
        """
        if self.controller_file and name == self.controller_fmu:
            return Path(self.controller_file)
        if self.plant and name == "Plant":
            return Path(self.plant["path"])
        return None

    @property
    def who(self) -> str:
        """The foreign FMUs' file names, as the sandbox names a crash or a hang.

        Returns
        -------
        str
        """
        return " with ".join(str(p.name) for p in map(self.foreign_file, self.names) if p is not None)

    def write_ssp(self, path: Path) -> Path:
        """This loop as an SSP 1.0 package (the FMUs, connections by name, parameters, step size).

        Returns
        -------
        pathlib.Path
        """
        from cosim.ssp import write_ssp
        sets = self.parameter_sets()
        files = {n: self.foreign_file(n) or self.fmu_path(n) for n in self.names}
        return write_ssp(path, f"HydraulicServo_{self.controller}", files,
                         sets, self.step_size, self.t_end)

    def describe(self) -> dict:
        """The scenario as the recording's sidecar records it.

        Returns
        -------
        dict
        """
        out = {"controller": self.controller, "reference": self.reference, "t_end": self.t_end,
               "step_size": self.step_size, "scheme": self.scheme, "parameters": self.parameters,
               "engine": self.engine}
        if self.controller_file:
            out["controller_file"] = self.controller_file
        if self.reference_file:
            out["reference_file"] = self.reference_file
        if self.plant:
            out["plant_file"] = {k: self.plant[k] for k in ("path", "sha256", "fmi_version", "generation_tool",
                                                            "model")}
        return out

    def plain(self) -> dict:
        """The scenario as plain data, ``Scenario(**plain)`` in any process.

        Returns
        -------
        dict
        """
        from dataclasses import asdict
        out = asdict(self)
        out["fmu_dir"] = str(self.fmu_dir)
        return out

    def simulation(self) -> CoSimulation:
        """The co-simulation of this loop, ready to run.

        Returns
        -------
        CoSimulation
        """
        return CoSimulation(self.participants(), self.step_size, self.scheme)

    def run(self, progress=None, record=None, sinks=()) -> Recording:
        """Run the loop.

        Returns
        -------
        Recording
        """
        return self.simulation().run(self.t_end, progress=progress, record=record, sinks=sinks)


def spool_limit(recording: Recording) -> float:
    """The Plant's spool limit x_v_max as the run used it [m].

    Returns
    -------
    float
    """
    return _spool_limit(recording.metadata)


def _spool_limit(meta: dict) -> float:
    """x_v_max as the run used it; NaN for a plant without one (a foreign plant's SAT is then not measured)."""
    plant = meta["fmus"]["Plant"]
    value = plant["parameters"].get("x_v_max", plant.get("defaults", {}).get("x_v_max"))
    return float("nan") if value is None else float(value)


def spool_opening(recording: Recording) -> np.ndarray:
    """The spool's position x_v of a run; NaN throughout for a plant that gives none (SAT not measured).

    Returns
    -------
    numpy.ndarray
    """
    names = [s.name for s in recording.signals]
    return recording["x_v"] if "x_v" in names else np.full(len(recording.time), np.nan)


#: The signals the summary of a run reads.
SUMMARY_SIGNALS = ("y_r", "y", "x_v", "y_r_d1")
#: The summary keeps the last this many seconds of the error and the reference's velocity for the oscillation
#: detector (a run of 20 s all of it; 10^8 steps would otherwise hold 1.6 GB).
DETECTOR_SECONDS = 120.0


class SummarySink:
    """The summary of a run, taken from its rows as they come: its memory does not grow with the run.

    A sink of :meth:`cosim.master.CoSimulation.run`; :meth:`result` gives the RMS and maximum
    tracking error, the spool's largest opening and how long it sat at its limit, and the wall time;
    :meth:`status` the run's failure status (:mod:`hydrostudies.failures`) from the same rows.
    """

    #: what it reads of the rows (the master reads nothing else for it)
    reads = SUMMARY_SIGNALS

    def open(self, signals, meta) -> None:
        """Find the columns of y_r, y and x_v and the spool limit the run uses."""
        names = [s.name for s in signals]
        # a foreign plant without x_v: its column is the position's, and the limit NaN (SAT not measured)
        self._columns = [names.index(n) if n in names else names.index("y") for n in SUMMARY_SIGNALS]
        self._limit = _spool_limit(meta) if "x_v" in names else float("nan")
        self._rows, self._square, self._max_error, self._max_opening, self._saturated = 0, 0.0, 0.0, 0.0, 0
        self._first = self._last = None
        self._integral, self._last_error = 0.0, 0.0  # the trapezoidal integral of |e| (MPA), across blocks
        self._wall = float("nan")
        self._kept = []  # (t, e, y_r') blocks of the last DETECTOR_SECONDS, for the oscillation detector

    def write(self, times, rows) -> None:
        """Take a block of rows into the running sums and maxima."""
        if len(times) == 0:
            return
        y_r, y, x_v, v_r = (np.asarray(rows)[:, j] for j in self._columns)
        e, opening = y_r - y, np.abs(x_v)
        self._kept.append((np.array(times, dtype=float), e, v_r.copy()))
        while len(self._kept) > 1 and self._kept[-1][0][-1] - self._kept[1][0][0] >= DETECTOR_SECONDS:
            self._kept.pop(0)
        self._rows += len(e)
        self._square += float(np.dot(e, e))
        self._max_error = max(self._max_error, float(np.max(np.abs(e))))
        self._max_opening = max(self._max_opening, float(np.max(opening)))
        self._saturated += int(np.count_nonzero(opening >= self._limit * (1.0 - 1e-6)))
        t, magnitude = np.asarray(times, dtype=float), np.abs(e)
        if self._first is not None:  # the interval from the last block's final row
            t, magnitude = np.concatenate(([self._last], t)), np.concatenate(([self._last_error], magnitude))
        self._integral += float(np.trapezoid(magnitude, t)) if len(t) > 1 else 0.0
        self._last_error = float(magnitude[-1])
        self._first = float(times[0]) if self._first is None else self._first
        self._last = float(times[-1])

    def close(self, meta, error) -> None:
        """Note the run's wall time."""
        self._wall = meta.get("wall_time", float("nan"))

    def result(self) -> dict:
        """The summary.

        Returns
        -------
        dict
            ``rms_error``, ``max_error`` [m] (the APA of the entire run), ``mean_error`` [m] (its MPA),
            ``max_spool_opening`` [m], ``spool_saturated``, ``saturated_fraction``, ``wall_time`` [s] and
            ``real_time_factor``.
        """
        n = max(self._rows, 1)
        measured = not math.isnan(self._limit)  # a foreign plant without x_v or x_v_max: SAT not measured
        duration = (self._last - self._first) if self._rows else 0.0
        wall = self._wall
        return {
            "rms_error": float(np.sqrt(self._square / n)),
            "max_error": self._max_error,
            "mean_error": self._integral / duration if duration > 0 else float("nan"),
            "max_spool_opening": self._max_opening if measured else float("nan"),
            "spool_saturated": bool(self._max_opening >= self._limit * (1.0 - 1e-6)),
            "saturated_fraction": self._saturated / n if measured else float("nan"),
            "wall_time": wall,
            "real_time_factor": float(duration / wall) if wall > 0 else float("nan"),
        }


    def status(self, period: float | None = None, criteria=None) -> tuple[str, str]:
        """The run's status and what decided it: ``("ok", "")``, ``("limit_cycle", "10.9 Hz, 0.33 mm peak to peak
        in the holds")``, ``("runaway", "|y_r - y| up to 38.4 mm")``, ``("saturated", "...")``.

        Parameters
        ----------
        period : float, optional
            A periodic reference's period (the sine's), for the detector.
        criteria : hydrostudies.failures.Criteria, optional

        Returns
        -------
        tuple of str
        """
        from .failures import Criteria, judge, oscillation
        criteria = criteria or Criteria()
        result = self.result()
        if self._kept:
            t, e, v_r = (np.concatenate([k[j] for k in self._kept]) for j in range(3))
            found = oscillation(t, e, v_r, criteria, period)
        else:
            found = None
        kind, figure = judge({"APA": result["max_error"], "SAT": result["saturated_fraction"],
                              "oscillation": found.amplitude if found else float("nan")}, criteria)
        text = {"ok": "", "runaway": f"|y_r - y| up to {1e3 * figure:.3g} mm",
                "saturated": f"the spool at its limit {100 * figure:.3g} % of the run",
                "limit_cycle": found.describe() if found else ""}[kind]
        return kind, text


def summary(recording: Recording) -> dict:
    """The summary of a run held in memory (:class:`SummarySink` over all its rows).

    Returns
    -------
    dict
    """
    sink = SummarySink()
    sink.open(recording.signals, recording.metadata)
    sink.write(recording.time, recording.data)
    sink.close(recording.metadata, None)
    return sink.result()
