"""Equal-budget tuning: every controller searched by the same optimiser with the same budget, on the same
plants and references, under the robustness study's failure criteria, then checked on what the search never saw.

``cosim tune --controller NAME [--objective MPA] [--budget N] [--plants K] [--seed S] [--scheduler ...]``

* **Space**: the controller's ``tunable`` entries in the registry (:class:`fmus.controller.Tunable`), each on
  its linear or log scale, mapped to the unit interval.
* **Optimiser**: ``scipy.optimize.differential_evolution`` (Storn and Price 1997), seeded, with deferred
  updating, so that a generation's candidates are evaluated together (on Dask) and the result does not depend
  on the number of workers.  Its population is :data:`POPULATION` candidates (a Latin hypercube, its first
  member replaced by the registered defaults, the first candidate evaluated), for ``budget // POPULATION``
  generations: every controller gets the same number of evaluations whatever its dimension.  Differential
  evolution needs no gradient, copes with the failures that cut the search space, and is already a dependency.
* **Objective**: a criterion of the registry (default MPA) over the entire run, on both benchmark references.
  Without ``--plants``, on the nominal plant: the mean over the references, and a failed run (any status but
  ``ok``, :mod:`hydrostudies.failures`) makes the candidate infeasible.  With ``--plants K``: on K plants
  drawn from the robustness study's default spec, per reference the 90th percentile over the plants with
  failures counted worst (:func:`hydrostudies.statistics.censored_quantile`), then the mean over the
  references; infeasible where that percentile is a failure.  The optimiser sees an infeasible candidate as
  :data:`PENALTY` plus its failed share, worse than every feasible one.
* **Held out**: the defaults and the result are then run on K other plants of the same spec and on three
  references the search never saw (:data:`HELD_OUT`), and both figures are reported.

Writes ``DIR/<controller>.toml`` (a ``[FMU]`` table of the tuned values, what ``--params`` reads),
``DIR/<controller>.json`` (seed, budget, space, the history of every evaluation, the objective of the defaults
and of the result, the held-out figures) and ``DIR/<controller>_convergence.png``.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus.controller import CONTROLLERS

from . import criteria, failures, statistics
from .cluster import Cluster, ClusterError
from .robustness import Spec, draw, run_one, sample_parameters
from .scenarios import HELD_OUT, REFERENCES, STEP_SIZE, T_END  # noqa: F401 (HELD_OUT: tune's)

#: Candidates per generation, the same for every controller.
POPULATION = 20
#: What the optimiser sees for an infeasible candidate (plus its failed share): above any MPA in metres.
PENALTY = 1.0
#: The percentile over the plants of a robust tuning.
QUANTILE = 0.9


class TuneError(ValueError):
    """A tuning that cannot run as asked: the message names the option."""


@dataclass(frozen=True)
class Space:
    """A controller's tunable parameters, mapped to and from the unit cube.

    Parameters
    ----------
    tunables : tuple of Tunable
        What is searched: the registry's entries, a foreign FMU's declared ranges or ``--space``
        (:attr:`hydrostudies.contenders.Contender.tunables`).
    start : dict
        The controller's parameters as published (its start values).
    """

    tunables: tuple
    start: dict

    @classmethod
    def of(cls, controller) -> "Space":
        """The space of a registered controller's name or a contender.

        Returns
        -------
        Space
        """
        from .contenders import Contender, registered
        c = controller if isinstance(controller, Contender) else registered(controller)
        return cls(tuple(c.tunables), dict(c.defaults))

    def values(self, u) -> dict:
        """The parameter values at a point of the unit cube.

        Returns
        -------
        dict
        """
        out = {}
        for t, x in zip(self.tunables, np.clip(np.asarray(u, dtype=float), 0.0, 1.0)):
            out[t.name] = (float(math.exp(math.log(t.low) + x * (math.log(t.high) - math.log(t.low))))
                           if t.scale == "log" else float(t.low + x * (t.high - t.low)))
        return out

    def unit(self, values: dict) -> np.ndarray:
        """The point of the unit cube of parameter values.

        Returns
        -------
        numpy.ndarray
        """
        out = []
        for t in self.tunables:
            x = values[t.name]
            out.append((math.log(x) - math.log(t.low)) / (math.log(t.high) - math.log(t.low)) if t.scale == "log"
                       else (x - t.low) / (t.high - t.low))
        return np.array(out)

    def defaults(self) -> dict:
        """The registered (published) values.

        Returns
        -------
        dict
        """
        return {t.name: float(self.start[t.name]) for t in self.tunables}

    def as_dict(self) -> list:
        """The space as plain data.

        Returns
        -------
        list of dict
        """
        return [{"name": t.name, "low": t.low, "high": t.high, "scale": t.scale} for t in self.tunables]


def evaluation_plants(plants: int, seed: int) -> tuple[list, list]:
    """The plants of the search and the held-out plants: each a list of (sample, factors) of the default spec.

    Without plants (0) the search runs on the nominal plant alone, and nothing is held out.

    Returns
    -------
    tuple of list
    """
    if plants == 0:
        return [(0, None)], []
    spec = Spec.read(None)
    factors = draw(spec, 2 * plants + 1, seed)
    return ([(k, factors[k]) for k in range(1, plants + 1)],
            [(k, factors[k]) for k in range(plants + 1, 2 * plants + 1)])


def _loops(plants, references: dict, t_end: float) -> list[dict]:
    """Plain data of each loop: sample, reference shape and label, and the Plant's and Reference's parameters."""
    spec = Spec.read(None)
    out = []
    for sample, factors in plants:
        for label, (shape, reference_parameters) in references.items():
            if factors is None:
                parameters = {"Plant": {}, "Reference": {}}
            else:
                parameters = sample_parameters(spec, factors, sample, shape, t_end)
            parameters["Reference"] = dict(parameters["Reference"], **reference_parameters)
            out.append({"sample": sample, "reference": shape, "label": label, "parameters": parameters})
    return out


def evaluate(task: dict) -> dict:
    """One candidate on every loop of ``task``: each run's status and criterion, and the objective.

    Returns
    -------
    dict
        ``objective`` (inf if infeasible), ``penalised`` (what the optimiser sees), ``feasible``, ``runs``
        (sample, label, status, value of the criterion).
    """
    controller = dict(task["entry"])
    runs = []
    for loop in task["loops"]:
        parameters = dict(loop["parameters"], **{task["fmu"]: task["values"]})
        row = run_one(task["run"], loop["sample"], parameters, controller, loop["reference"])
        value = row.get(f"entire_{task['objective']}", math.nan)
        runs.append({"sample": loop["sample"], "label": loop["label"], "status": row["status"],
                     "value": float(value)})
    return dict(score(runs, task["robust"]), runs=runs)


def score(runs: list[dict], robust: bool) -> dict:
    """The objective of a candidate's runs: the mean over the references of the criterion (nominal plant), or of
    its censored 90th percentile over the plants (``robust``).

    Returns
    -------
    dict
        ``objective``, ``penalised``, ``feasible``, ``failed`` (the share of failed runs).
    """
    labels = list(dict.fromkeys(r["label"] for r in runs))
    failed_share = sum(r["status"] != "ok" for r in runs) / len(runs)
    per = []
    for label in labels:
        mine = [r for r in runs if r["label"] == label]
        x = statistics.censored([r["value"] for r in mine], [r["status"] != "ok" for r in mine])
        per.append(statistics.censored_quantile(x, QUANTILE) if robust else float(np.max(x) if np.isinf(x).any()
                                                                                   else np.mean(x)))
    objective = float(np.mean(per))
    feasible = math.isfinite(objective)
    return {"objective": objective, "feasible": feasible, "failed": failed_share,
            "penalised": objective if feasible else PENALTY + failed_share}


@dataclass
class Tuning:
    """One controller's tuning, as asked.

    ``controller`` is a registered name or a contender (:mod:`hydrostudies.contenders`): a foreign FMU is tuned
    the same way, its runs in a sandbox.
    """

    controller: object
    objective: str = "MPA"
    budget: int = 200
    plants: int = 0
    seed: int = 0
    t_end: float = T_END
    run_timeout: float | None = None

    def __post_init__(self):
        from .contenders import Contender, registered
        if not isinstance(self.controller, Contender):
            if self.controller not in CONTROLLERS:
                raise TuneError(f"--controller {self.controller!r} is not one of {', '.join(sorted(CONTROLLERS))}")
            self.controller = registered(self.controller)
        if not self.controller.tunables:
            raise TuneError(f"--controller {self.controller.key}: nothing to tune ("
                            + ("its registry entry declares nothing tunable" if not self.controller.foreign else
                               "no Real parameter with a finite min and max; give --space FILE") + ")")
        names = [c.name for c in criteria.of_kind("run")]
        if self.objective not in names:
            raise TuneError(f"--objective {self.objective!r} is not one of {', '.join(names)}")
        if self.budget < POPULATION:
            raise TuneError(f"--budget {self.budget}: at least one generation of {POPULATION} candidates")
        if self.plants < 0:
            raise TuneError(f"--plants {self.plants} must be 0 (the nominal plant) or more")

    @property
    def generations(self) -> int:
        """Generations of the search (the first included).

        Returns
        -------
        int
        """
        return self.budget // POPULATION

    def task(self, values: dict, loops: list) -> dict:
        """Plain data of one evaluation.

        Returns
        -------
        dict
        """
        from hydroservo.core import library_for
        import fmus
        from .robustness import controller_entry
        c = self.controller
        names = ("Reference", "Plant") if c.foreign else ("Reference", "Plant", c.fmu)
        run = {"engine": "core", "fmu_dir": "", "t_end": self.t_end, "step_size": STEP_SIZE,
               "scheme": "gauss-seidel", "failure": failures.Criteria().as_dict(), "stop_when_lost": True,
               "libraries": {name: str(library_for(fmus.spec(name)).path) for name in names},
               "run_timeout": self.run_timeout}
        return {"controller": c.key, "fmu": c.fmu, "entry": controller_entry(c), "values": values, "loops": loops,
                "run": run, "objective": self.objective, "robust": self.plants > 0}


def tune(tuning: Tuning, out: Path, scheduler: str | None = None, workers: int | None = None,
         progress=None) -> dict:
    """Search, check on what was held out, write the TOML, the JSON and the convergence figure.

    Returns
    -------
    dict
        What ``<controller>.json`` holds.
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise TuneError(f"--out {out} is a file, not a folder")
    space = Space(tuning.controller.tunables, tuning.controller.defaults)
    search, held_out = evaluation_plants(tuning.plants, tuning.seed)
    benchmark = {ref: (ref, {}) for ref in REFERENCES}
    loops = _loops(search, benchmark, tuning.t_end)
    history: list[dict] = []
    wall = time.perf_counter()
    try:
        cluster = Cluster(scheduler, workers)
        cluster.__enter__()
    except ClusterError as err:
        raise TuneError(str(err)) from None
    try:
        def values_at(u):
            # the registered defaults exactly (the optimiser's scaling may move them by an ulp), else the point's
            return dict(defaults) if np.allclose(u, x0, rtol=0.0, atol=1e-12) else space.values(u)

        def mapper(_, candidates):
            points = [np.asarray(u, dtype=float) for u in candidates]
            results = cluster.map(evaluate, [tuning.task(values_at(u), loops) for u in points], "tune")
            for u, result in zip(points, results):
                history.append({"values": values_at(u), "objective": result["objective"],
                                "feasible": result["feasible"], "failed": result["failed"]})
                if progress is not None:
                    progress(len(history), tuning.generations * POPULATION)
            return [r["penalised"] for r in results]

        dimension = len(space.tunables)
        init = qmc.LatinHypercube(d=dimension, seed=tuning.seed).random(POPULATION)
        defaults = space.defaults()
        x0 = space.unit(defaults)
        init[0] = x0  # evaluated first; scipy puts x0 first as well
        differential_evolution(lambda u: 0.0, [(0.0, 1.0)] * dimension, maxiter=tuning.generations - 1,
                               popsize=POPULATION, init=init, x0=x0, seed=tuning.seed, polish=False,
                               updating="deferred", workers=mapper, tol=0.0, atol=0.0, mutation=(0.5, 1.0),
                               recombination=0.7)
        history = history[:tuning.generations * POPULATION]
        best = min(range(len(history)), key=lambda k: (not history[k]["feasible"], history[k]["objective"]
                                                      if history[k]["feasible"] else history[k]["failed"], k))
        tuned = history[best]["values"]
        checks = {}
        for name, (plants_, references) in {"held_out_plants": (held_out, benchmark),
                                            "held_out_references": ([(0, None)], HELD_OUT)}.items():
            if not plants_:
                continue
            check_loops = _loops(plants_, references, tuning.t_end)
            results = cluster.map(evaluate, [tuning.task(v, check_loops) for v in (defaults, tuned)], "check")
            checks[name] = {"default": _summary(results[0]), "tuned": _summary(results[1])}
    finally:
        cluster.__exit__(None, None, None)
    result = {"controller": tuning.controller.key, "fmu": tuning.controller.fmu, "label": tuning.controller.label,
              "provenance": tuning.controller.provenance("core"),
              "objective": tuning.objective, "statistic": (f"mean over the references of the {100 * QUANTILE:g}th "
                                                           "percentile over the plants, failures counted worst"
                                                           if tuning.plants else "mean over the references, "
                                                           "nominal plant; any failed run infeasible"),
              "budget": tuning.budget, "evaluations": len(history), "population": POPULATION,
              "generations": tuning.generations, "plants": tuning.plants, "seed": tuning.seed,
              "t_end": tuning.t_end, "optimiser": "scipy.optimize.differential_evolution (deferred updating)",
              "failure": failures.Criteria().as_dict(), "space": space.as_dict(), "defaults": defaults,
              "tuned": tuned, "objective_default": history[0]["objective"],
              "objective_tuned": history[best]["objective"], "best_evaluation": best, "checks": checks,
              "history": history}
    write(result, out)  # no wall time in the files: the same seed and budget give the same bytes
    result["wall_time"] = time.perf_counter() - wall
    return result


def _summary(result: dict) -> dict:
    by = {}
    for r in result["runs"]:
        by.setdefault(r["label"], []).append(r)
    return {"objective": result["objective"], "feasible": result["feasible"], "failed": result["failed"],
            "by_reference": {label: {"failed": sum(r["status"] != "ok" for r in runs),
                                     "statuses": sorted({r["status"] for r in runs}),
                                     "median": statistics.censored_quantile(statistics.censored(
                                         [r["value"] for r in runs], [r["status"] != "ok" for r in runs]), 0.5)}
                             for label, runs in by.items()}}


def write(result: dict, out: Path) -> None:
    """``<controller>.toml``, ``<controller>.json`` and ``<controller>_convergence.png`` in ``out``."""
    from .parameter_files import write_values
    out.mkdir(parents=True, exist_ok=True)
    name = result["controller"]
    write_values(out / f"{name}.toml", result["fmu"], result["tuned"],
                 f"cosim tune --controller {result['provenance'].get('file', name)} --objective {result['objective']} --budget {result['budget']} "
                 f"--plants {result['plants']} --seed {result['seed']}: {result['objective']} "
                 f"{_text(result['objective_default'])} -> {_text(result['objective_tuned'])}")
    (out / f"{name}.json").write_text(json.dumps(_clean(result), indent=2, allow_nan=False))
    convergence(result, out / f"{name}_convergence.png")


def _text(x: float) -> str:
    return f"{x:.6g}" if math.isfinite(x) else "infeasible"


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def convergence(result: dict, path: Path) -> Path:
    """Every evaluation's objective and the best so far, against the evaluation's number.

    Returns
    -------
    pathlib.Path
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    history = result["history"]
    k = np.arange(len(history))
    value = np.array([h["objective"] if h["feasible"] else math.nan for h in history])
    best = np.fmin.accumulate(np.where(np.isfinite(value), value, np.inf))
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    scale = 1e3 if result["objective"] in ("APA", "MPA", "WPA") else 1.0
    ax.plot(k, scale * value, ".", ms=3, color="0.6", label="each feasible candidate")
    ax.step(k, scale * np.where(np.isfinite(best), best, np.nan), where="post", label="best so far")
    infeasible = ~np.isfinite(value)
    if infeasible.any():
        ax.plot(k[infeasible], np.full(infeasible.sum(), np.nanmax(scale * value) if np.isfinite(value).any() else 1),
                "x", ms=3, color="tab:red", label="infeasible (a run failed)")
    if np.isfinite(value).any() and np.nanmin(value) > 0:
        ax.set_yscale("log")
    ax.axhline(scale * result["objective_default"], color="k", lw=0.6, ls="--", label="registered defaults") \
        if math.isfinite(result["objective_default"]) else None
    ax.set_xlabel("evaluation")
    ax.set_ylabel(f"{result['objective']}" + (" [mm]" if scale == 1e3 else ""))
    ax.set_title(f"{result.get('label', result['controller'])}: "
                 f"{result['budget']} evaluations, {result['plants'] or 'nominal'} plant(s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
