"""Monte Carlo robustness: every controller on many plants drawn around Table 1, on Dask or in this process.

The controllers keep their design model (the uncertain model of section 5.1) and their gains;
the plant's parameters vary.  :class:`Spec` names the varied parameters of the Plant and the
distribution of each one's factor on its nominal value; :func:`draw` makes the plants (a
seeded Latin hypercube, sample 0 the nominal plant); :func:`run_batch` runs every controller
on both references for a batch of plants and returns one row per run, a failed run included
with its message.  :func:`study` spreads the batches over a Dask cluster (a local one by
default), writes each row to ``samples.csv`` as its batch completes (so an interrupted study
keeps them and ``--resume`` goes on from there), and ends with ``summary.json`` and
``report.md`` (:mod:`hydrostudies.robustness_report`).

A task is plain data (paths, names and numbers), never an FMU or a ctypes handle.  Each run
depends only on its plant, so the rows are the same to the bit whatever the number of
workers, the scheduler and the batch size; the final ``samples.csv`` is sorted.
"""
from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fmus.controller import CONTROLLERS
from fmus.plant import PLANT

from . import criteria
from .compare import WINDOWS
from .scenarios import DEFAULT_FMU_DIR, ENGINES, REFERENCES, STEP_SIZE, T_END, Scenario, spool_limit

#: The criteria of each run in the table, per window.
RUN_CRITERIA = tuple(c.name for c in criteria.of_kind("run"))
#: Section 5.1's uncertain parameters (±20 %), and the friction and leakage parameters (±50 %).
DEFAULT_SPEC = {
    **{name: {"distribution": "uniform", "low": 0.8, "high": 1.2}
       for name in ("M", "A", "k", "d", "C_d", "w", "V_t", "beta", "rho", "p_s")},
    **{name: {"distribution": "uniform", "low": 0.5, "high": 1.5}
       for name in ("F_c", "F_s", "sigma_0", "sigma_1", "sigma_2", "c_L")},
}
DISTRIBUTIONS = ("uniform", "loguniform", "triangular")
#: Plants per task: about 2 s of work on the core engine, so that Dask's overhead per task is small.
BATCH = 8


class StudyError(ValueError):
    """A study that cannot run as asked: the message names the culprit."""


@dataclass(frozen=True)
class Factor:
    """The factor on one Plant parameter's nominal value: ``uniform`` or ``loguniform`` in [low, high],
    or ``triangular`` in [low, high] with its peak at ``mode``."""

    name: str
    distribution: str
    low: float
    high: float
    mode: float | None = None

    def quantile(self, u: np.ndarray) -> np.ndarray:
        """The factor at probabilities ``u`` in [0, 1).

        Returns
        -------
        numpy.ndarray
        """
        lo, hi = self.low, self.high
        if self.distribution == "uniform":
            return lo + (hi - lo) * u
        if self.distribution == "loguniform":
            return np.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * u)
        c = (self.mode - lo) / (hi - lo)
        return np.where(u < c, lo + np.sqrt(u * (hi - lo) * (self.mode - lo)),
                        hi - np.sqrt((1 - u) * (hi - lo) * (hi - self.mode)))


@dataclass(frozen=True)
class Spec:
    """The varied Plant parameters, in order."""

    factors: tuple

    @classmethod
    def from_dict(cls, table: dict, source: str = "the spec") -> "Spec":
        """Check and read ``{name: {"distribution": ..., "low": ..., "high": ..., "mode": ...}}``.

        Returns
        -------
        Spec

        Raises
        ------
        StudyError
            Naming the parameter: unknown, not a Real parameter, nominal value zero, a bad
            distribution, reversed bounds, or a bound that makes the parameter non-physical.
        """
        if not isinstance(table, dict) or not table:
            raise StudyError(f"{source}: no parameters to vary")
        real = {v.name: v for v in PLANT.variables if v.causality == "parameter" and v.type == "Real"}
        factors = []
        for name, entry in table.items():
            where = f"{source}: Plant.{name}"
            if name not in real:
                raise StudyError(f"{where} is not a Real parameter of the Plant (its Real parameters: "
                                 f"{', '.join(sorted(real))})")
            if not isinstance(entry, dict):
                raise StudyError(f"{where}: give a table with distribution, low and high")
            unknown = set(entry) - {"distribution", "low", "high", "mode"}
            if unknown:
                raise StudyError(f"{where}: unknown key {sorted(unknown)[0]!r} (keys: distribution, low, high, mode)")
            distribution = entry.get("distribution", "uniform")
            if distribution not in DISTRIBUTIONS:
                raise StudyError(f"{where}: distribution {distribution!r} is not one of {', '.join(DISTRIBUTIONS)}")
            try:
                low, high = float(entry["low"]), float(entry["high"])
                mode = float(entry["mode"]) if "mode" in entry else None
            except KeyError as missing:
                raise StudyError(f"{where}: {missing.args[0]} is missing") from None
            except (TypeError, ValueError):
                raise StudyError(f"{where}: low, high and mode must be numbers") from None
            if not (math.isfinite(low) and math.isfinite(high)):
                raise StudyError(f"{where}: low and high must be finite")
            if not low < high:
                raise StudyError(f"{where}: the bounds are reversed or equal (low {low:g} >= high {high:g})")
            if distribution == "triangular" and (mode is None or not low <= mode <= high):
                raise StudyError(f"{where}: a triangular factor needs a mode within [low, high]")
            if distribution == "loguniform" and low <= 0:
                raise StudyError(f"{where}: a loguniform factor needs low > 0")
            v = real[name]
            if v.start == 0:
                raise StudyError(f"{where}: its nominal value is 0, which no factor changes")
            for bound, factor in (("low", low), ("high", high)):
                value = factor * v.start
                if not v.min <= value <= v.max:
                    raise StudyError(f"{where}: the factor {bound} = {factor:g} makes it {value:g} {v.unit}, "
                                     f"outside its physical range [{v.min:g}, {v.max:g}] {v.unit}")
            factors.append(Factor(name, distribution, low, high, mode))
        return cls(tuple(factors))

    @classmethod
    def read(cls, path: Path | None) -> "Spec":
        """The spec in a TOML or JSON file (a table ``parameters`` or the parameters at the top), or the default.

        Returns
        -------
        Spec
        """
        if path is None:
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
        if isinstance(table, dict) and isinstance(table.get("parameters"), dict):
            table = table["parameters"]
        return cls.from_dict(table, f"--spec {path}")

    def as_dict(self) -> dict:
        """The spec as plain data (what study.json records).

        Returns
        -------
        dict
        """
        return {f.name: {k: v for k, v in asdict(f).items() if k != "name" and v is not None} for f in self.factors}

    @property
    def names(self) -> list[str]:
        """The varied parameters, in order.

        Returns
        -------
        list of str
        """
        return [f.name for f in self.factors]


def draw(spec: Spec, samples: int, seed: int) -> np.ndarray:
    """The factors of each plant: row 0 the nominal plant (all 1), rows 1.. a seeded Latin hypercube.

    Returns
    -------
    numpy.ndarray
        ``(samples, len(spec.factors))``.
    """
    from scipy.stats import qmc
    if samples < 1:
        raise StudyError(f"--samples {samples}: a study needs at least 1 sample (sample 0 is the nominal plant)")
    factors = np.ones((samples, len(spec.factors)))
    if samples > 1:
        u = qmc.LatinHypercube(d=len(spec.factors), seed=seed).random(samples - 1)
        for j, f in enumerate(spec.factors):
            factors[1:, j] = f.quantile(u[:, j])
    return factors


def plant_values(spec: Spec, factors) -> dict:
    """The Plant's parameters of one sample: each varied parameter's nominal value times its factor.

    Returns
    -------
    dict
    """
    return {f.name: float(PLANT.variable(f.name).start * x) for f, x in zip(spec.factors, factors)}


# -- the work of a task ---------------------------------------------------------------------------

#: FMU participants of this process, instantiated once and reset between runs (engine "fmu").
_PARTICIPANTS: dict = {}


def _participants(scenario: Scenario) -> list:
    from cosim.participant import FmuParticipant
    sets = scenario.parameter_sets()
    out = []
    for name in scenario.names:
        path = scenario.fmu_path(name)
        key = (name, str(path.resolve()), path.stat().st_mtime_ns)
        participant = _PARTICIPANTS.get(key)
        if participant is None:
            participant = FmuParticipant(name, path, sets[name])
            participant.start(0.0, scenario.t_end)
            _PARTICIPANTS[key] = participant
        else:
            participant.restart(sets[name], 0.0, scenario.t_end)
        out.append((key, participant))
    return out


def run_one(task: dict, sample: int, values: dict, controller: dict, reference: str) -> dict:
    """One closed loop of one sample: its criteria per window, or its failure.

    Returns
    -------
    dict
        A row of samples.csv.
    """
    from cosim.master import CoSimulation
    from cosim.participant import CoSimulationError, Interrupted
    scenario = Scenario(controller["name"], reference, task["t_end"], task["step_size"], task["scheme"],
                        Path(task["fmu_dir"]), {"Plant": dict(values)}, task["engine"], controller["fmu"],
                        task.get("libraries"))
    row = {"sample": sample, "controller": controller["name"], "reference": reference, "status": "ok",
           "message": ""}
    record = ("y_r", "y", "x_v")
    used = []
    try:
        if task["engine"] == "fmu":
            used = _participants(scenario)
            recording = CoSimulation([s for _, s in used], scenario.step_size, scenario.scheme).run(
                scenario.t_end, record=record, start=False, free=False)
        else:
            recording = scenario.run(record=record)
    except Interrupted:
        raise KeyboardInterrupt from None  # Ctrl-C stops the study; it is not the plant's failure
    except (CoSimulationError, ValueError, OSError) as err:
        for key, participant in used:  # a participant that failed is not reused: the next run starts a fresh one
            _PARTICIPANTS.pop(key, None)
            participant.free_instance()
        row.update(status="failed", message=str(err))
        return row
    run = criteria.Run(recording.time, recording["y_r"] - recording["y"], recording["x_v"], spool_limit(recording))
    for window, t_s in WINDOWS.items():
        # a run shorter than a window's start has no value there (NaN: "—" in the report)
        values = criteria.run_criteria(run, t_s) if t_s < recording.time[-1] else dict.fromkeys(RUN_CRITERIA, math.nan)
        for name, value in values.items():
            row[f"{window}_{name}"] = value
    return row


def run_batch(task: dict) -> list[dict]:
    """Every controller on every reference for the samples of ``task`` (plain data).

    Returns
    -------
    list of dict
        One row per sample × controller × reference.
    """
    rows = []
    for sample, values in task["samples"]:
        for controller in task["controllers"]:
            for reference in task["references"]:
                rows.append(run_one(task, sample, values, controller, reference))
    return rows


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

    def __post_init__(self):
        if self.engine not in ENGINES:
            raise StudyError(f"--engine {self.engine!r} is not one of {', '.join(ENGINES)}")
        if not self.controllers:
            self.controllers = tuple(CONTROLLERS)
        for name in self.controllers:
            if name not in CONTROLLERS:
                raise StudyError(f"controller {name!r} is not one of {', '.join(sorted(CONTROLLERS))}")
        if self.samples < 1:
            raise StudyError(f"--samples {self.samples}: a study needs at least 1 sample "
                             "(sample 0 is the nominal plant)")

    def identity(self) -> dict:
        """The study as plain data; two studies with the same identity have the same rows.

        Returns
        -------
        dict
        """
        out = {"spec": self.spec.as_dict(), "samples": self.samples, "seed": self.seed, "engine": self.engine,
               "t_end": self.t_end, "step_size": self.step_size, "scheme": self.scheme,
               "controllers": {c: CONTROLLERS[c].fmu for c in self.controllers}, "references": list(self.references)}
        if self.engine == "fmu":
            out["fmus"] = {name: _guid(Path(self.fmu_dir) / f"{name}.fmu")
                           for name in ("Reference", "Plant", *(CONTROLLERS[c].fmu for c in self.controllers))}
        return out

    def libraries(self) -> dict | None:
        """Engine "core": the core library of every model of the study, model -> path (plain data for a worker).

        Returns
        -------
        dict or None
        """
        if self.engine != "core":
            return None
        import fmus
        from hydroservo.core import library_for
        names = ("Reference", "Plant", *(CONTROLLERS[c].fmu for c in self.controllers))
        return {name: str(library_for(fmus.spec(name)).path) for name in names}

    def columns(self) -> list[str]:
        """The columns of samples.csv.

        Returns
        -------
        list of str
        """
        return (["sample", "controller", "reference"] + [f"factor_{n}" for n in self.spec.names] +
                [f"{w}_{c}" for w in WINDOWS for c in RUN_CRITERIA] + ["status", "message"])

    def tasks(self, factors: np.ndarray, skip=(), batch: int = BATCH) -> list[dict]:
        """The work, ``batch`` samples per task, without the samples in ``skip``.

        Returns
        -------
        list of dict
        """
        todo = [k for k in range(self.samples) if k not in set(skip)]
        base = {"engine": self.engine, "fmu_dir": str(Path(self.fmu_dir).resolve()), "t_end": self.t_end,
                "step_size": self.step_size, "scheme": self.scheme, "references": list(self.references),
                "controllers": [{"name": c, "fmu": CONTROLLERS[c].fmu} for c in self.controllers],
                "libraries": self.libraries()}
        return [dict(base, samples=[(k, plant_values(self.spec, factors[k])) for k in todo[i:i + batch]])
                for i in range(0, len(todo), batch)]


def _guid(path: Path) -> str:
    from fmpy import read_model_description
    if not path.is_file():
        raise StudyError(f"{path} not found (build the FMUs with: python build_fmus.py)")
    try:
        return read_model_description(str(path)).guid
    except Exception as err:  # noqa: BLE001
        raise StudyError(f"{path} is not a readable FMU ({type(err).__name__}: {err})") from None


class SampleTable:
    """samples.csv: rows appended as their batch completes, sorted when the study ends."""

    def __init__(self, path: Path, study: Study, factors: np.ndarray):
        self.path = Path(path)
        self.study = study
        self.factors = factors
        self.columns = study.columns()
        self.runs_per_sample = len(study.controllers) * len(study.references)

    def done(self) -> dict[int, list[dict]]:
        """The samples with all their rows in the file (a sample cut short by an interruption is not done).

        Returns
        -------
        dict
            sample -> its rows.
        """
        if not self.path.exists():
            return {}
        by: dict[int, list[dict]] = {}
        with open(self.path, newline="") as f:
            for row in csv.DictReader(f):
                by.setdefault(int(row["sample"]), []).append(row)
        return {k: rows for k, rows in by.items() if len(rows) == self.runs_per_sample}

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
        """A result row as text: factors and criteria with repr (exact), failures with empty criteria.

        Returns
        -------
        dict
        """
        out = {"sample": row["sample"], "controller": row["controller"], "reference": row["reference"],
               "status": row["status"], "message": row["message"].replace("\n", " ")}
        for name, x in zip(self.study.spec.names, self.factors[row["sample"]]):
            out[f"factor_{name}"] = repr(float(x))
        for w in WINDOWS:
            for c in RUN_CRITERIA:
                key = f"{w}_{c}"
                out[key] = repr(float(row[key])) if key in row else ""
        return out

    def finish(self) -> list[dict]:
        """Sort the file by sample, controller and reference; return its rows.

        Returns
        -------
        list of dict
        """
        order = {c: i for i, c in enumerate(self.study.controllers)}
        refs = {r: i for i, r in enumerate(self.study.references)}
        with open(self.path, newline="") as f:
            rows = list(csv.DictReader(f))
        rows.sort(key=lambda r: (int(r["sample"]), order[r["controller"]], refs[r["reference"]]))
        with open(self.path, "w", newline="") as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writeheader()
            writer.writerows(rows)
        return rows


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
    table = SampleTable(out / "samples.csv", study, draw(study.spec, study.samples, study.seed))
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


class Cluster:
    """Where the tasks run: ``"none"`` in this process, ``"local"`` a LocalCluster, or a scheduler address."""

    def __init__(self, scheduler: str | None, workers: int | None):
        self.scheduler = scheduler or "local"
        self.workers = workers or os.cpu_count() or 1
        self.client = self._cluster = None

    def __enter__(self):
        if self.scheduler == "none":
            return self
        import logging

        from distributed import Client, LocalCluster
        if self.scheduler == "local":
            # processes, one thread each: a pythonfmu FMU holds the interpreter's lock while it steps
            self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self._cluster)
        else:
            _reachable(self.scheduler)
            try:
                self.client = Client(self.scheduler, timeout="5s")
            except (OSError, TimeoutError, ValueError) as err:
                raise StudyError(f"--scheduler {self.scheduler}: cannot reach the Dask scheduler "
                                 f"({type(err).__name__}: {err})") from None
        return self

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
        return False

    def results(self, tasks):
        """Each task's rows as it completes.

        Yields
        ------
        list of dict
        """
        if self.client is None:
            for task in tasks:
                yield run_batch(task)
            return
        from distributed import as_completed
        futures = [self.client.submit(run_batch, task, pure=False, key=f"robustness-batch-{_key(task)}")
                   for task in tasks]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            for future in futures:
                future.cancel()


def _reachable(address: str) -> None:
    """Refuse at once a tcp:// scheduler that nothing listens at (Dask would retry until its timeout)."""
    import socket
    from urllib.parse import urlsplit
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp" or not parts.hostname or parts.port is None:
        return  # another protocol or no port: Dask's own connection decides
    try:
        socket.create_connection((parts.hostname, parts.port), timeout=5).close()
    except OSError as err:
        raise StudyError(f"--scheduler {address}: cannot reach the Dask scheduler ({err.strerror or err})") from None


def _key(task: dict) -> str:
    first = task["samples"][0][0] if task["samples"] else 0
    digest = hashlib.sha1(json.dumps(task, sort_keys=True, default=repr).encode()).hexdigest()[:12]
    return f"{first}-{digest}"


def study(spec: Spec, out: Path, samples: int, seed: int = 0, engine: str = "core", fmu_dir: Path = DEFAULT_FMU_DIR,
          scheduler: str | None = None, workers: int | None = None, resume: bool = False, t_end: float = T_END,
          batch: int = BATCH, progress=None, controllers=()) -> dict:
    """Run the study, write samples.csv, summary.json and report.md into ``out``.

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
    s = Study(spec, samples, seed, engine, Path(fmu_dir), t_end, controllers=tuple(controllers))
    table, done, commit = prepare(s, out, resume)
    tasks = s.tasks(table.factors, skip=done, batch=batch)
    wall = time.perf_counter()
    finished = len(done)
    with Cluster(scheduler, workers) as cluster:
        commit()  # the folder is written only once the study can run
        if progress is not None:
            progress(finished, s.samples)
        for rows in cluster.results(tasks):
            table.append(rows)
            finished += len({r["sample"] for r in rows})
            if progress is not None:
                progress(finished, s.samples)
    rows = table.finish()
    summary = summarise(s, rows)
    summary["wall_time"] = time.perf_counter() - wall
    summary["resumed_samples"] = len(done)
    (Path(out) / "summary.json").write_text(json.dumps(_clean(summary), indent=2, allow_nan=False))
    report(s, rows, summary, Path(out))
    return summary


def _clean(x):
    """JSON-ready: NaN and infinities become null (JSON has no such numbers)."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x
