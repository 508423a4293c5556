"""Equal tuning: every controller searched the same way, with an effort per dimension, on the same plants and
references, under the verdict's failures (a loss of control), from several seeds, then checked on what the
search never saw.

``cosim tune --controller NAME|FMU [--objective MPA] [--budget-per-dim K | --budget N] [--plants P] [--seeds S]``

* **Space**: the controller's tunables (:attr:`hydrostudies.contenders.Contender.tunables`: the registry's, a
  foreign FMU's declared ranges or ``--space``), each on its linear or log scale, mapped to the unit cube.
* **Effort**: ``K`` evaluations per tunable dimension for each seed (``--budget-per-dim``, default
  :data:`BUDGET_PER_DIM`), or ``--budget N`` in all for each seed.  The search stops sooner where it has
  converged: its best objective improved by less than :data:`STALL_SHARE` over :data:`STALL_GENERATIONS`
  generations.  An evaluation is one candidate on all its plants and references, whatever the racing saves.
* **Global search**: ``scipy.optimize.differential_evolution``, seeded, deferred updating (a generation's
  candidates evaluated together, on Dask, the same result on any number of workers), a population of
  :func:`population` candidates (a Latin hypercube, its first member the published values), for at most
  ``1 - LOCAL_SHARE`` of the budget.
* **Local finish**: a pattern search (compass search) from the best point, in what the budget leaves: each
  iteration polls the 2 d points one step along each axis at once, moves to the best that improves, else
  halves the step, down to :data:`MIN_STEP` of the cube.  It is derivative-free like Nelder–Mead, but its polls
  are a batch, so the finish uses every worker as the global search does (Nelder–Mead evaluates one point at a
  time), and it converges to a stationary point of a smooth objective.
* **Objective**: a run criterion (default MPA) over the entire run, on both benchmark references, on ``P``
  plants of the robustness study's default spec (``--plants``, default :data:`PLANTS`; 0: the nominal plant):
  per reference the 90th percentile over the plants, failures counted worst
  (:func:`hydrostudies.statistics.censored_quantile`), then the mean over the references; infeasible where
  that percentile is a failure.  A failure is a loss of control (:mod:`hydrostudies.failures`); an accuracy
  spec is not a constraint.  The optimiser sees an infeasible candidate as :data:`PENALTY` plus its failed
  share plus a hundredth of its severity (how early it crashed or ran away, how far past the floor it
  oscillates, how far past the limit it saturates: each within [0, 1)), so that an infeasible plateau has a
  slope: first fewer failures, then milder ones.
* **Racing**: a candidate's plants run one by one; once more of them have failed on a reference than the
  percentile allows, it is infeasible whatever the rest give, and they are not run (nominal: its first
  failure).  Its failed share and severity are those of the runs made.
* **Common random numbers**: the search plants and the held-out plants come from the plant seed
  (``--plant-seed``, default :data:`PLANT_SEED`), not from the optimiser's ``--seed``: the same plants for every
  controller and every seed, the two sets disjoint (other points of one Latin hypercube).
* **Several seeds**: the search runs from ``--seeds`` optimiser seeds (``--seed``, ``--seed`` + 1, ...); each
  seed's best on the search plants is checked on the held-out plants, and the one best there is the result,
  unless the published values do better there (a search no held-out plant confirms keeps them:
  ``kept_published``).
  The .json gives each seed's result on both and their spread.
* **Held out**: the published values and the result are run on the held-out plants and on three references the
  search never saw (:data:`HELD_OUT`).

Writes ``DIR/<controller>.toml`` (a ``[FMU]`` table of the tuned values, what ``--params`` reads),
``DIR/<controller>.json`` (the settings, the plants, every seed's history and result, the convergence, the
checks) and ``DIR/<controller>_convergence.png`` (every seed's best so far against the evaluations).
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
from .robustness import Spec, draw, jsonable, run_one, sample_parameters
from .scenarios import HELD_OUT, REFERENCES, STEP_SIZE, T_END  # noqa: F401 (HELD_OUT: tune's)

#: The largest population of the global search (:func:`population`).
POPULATION = 20
#: Evaluations per tunable dimension for each seed (``--budget-per-dim``).
BUDGET_PER_DIM = 20
#: The share of the budget kept for the local finish (what the global search does not use is added to it).
LOCAL_SHARE = 0.3
#: The global search has converged when its best improved by less than this share over STALL_GENERATIONS.
STALL_SHARE = 0.01
STALL_GENERATIONS = 5
#: The local finish stops when its step is below this (of the unit cube).
MIN_STEP = 1e-3
#: The local finish's first step (of the unit cube).
FIRST_STEP = 0.1
#: Plants of the search and as many held out (``--plants``).
PLANTS = 8
#: The seed of the plants, independent of the optimiser's (``--plant-seed``).
PLANT_SEED = 20261
#: Optimiser seeds (``--seeds``).
SEEDS = 3
#: What the optimiser sees for an infeasible candidate (plus its failed share and a hundredth of its
#: severity): above any MPA in metres.
PENALTY = 1.0
#: The weight of an infeasible candidate's severity, below one run's share of its failures.
SEVERITY_WEIGHT = 0.01
#: The percentile over the plants of a robust tuning.
QUANTILE = 0.9


def population(dimension: int) -> int:
    """The global search's population: twice the dimension, within [8, POPULATION].

    Returns
    -------
    int
    """
    return int(min(POPULATION, max(8, 2 * dimension)))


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


def evaluation_plants(plants: int, seed: int = PLANT_SEED) -> tuple[list, list]:
    """The plants of the search and the held-out plants: each a list of (sample, factors) of the default spec,
    drawn from the plant seed ``seed`` (never the optimiser's), disjoint.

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
    """One candidate on the loops of ``task``, plant by plant, until it is infeasible whatever the rest give
    (racing): each run's status and criterion, and the objective.

    Returns
    -------
    dict
        ``objective`` (inf if infeasible), ``penalised`` (what the optimiser sees), ``feasible``, ``failed``,
        ``severity``, ``runs`` (sample, label, status, value of the criterion, severity), ``skipped`` (the runs
        the racing saved).
    """
    controller = dict(task["entry"])
    runs, loops = [], task["loops"]
    per_label = {}
    for loop in loops:
        per_label[loop["label"]] = per_label.get(loop["label"], 0) + 1
    allowed = {label: (int(math.floor((1 - QUANTILE) * n + 1e-9)) if task["robust"] else 0)
               for label, n in per_label.items()}
    failed = dict.fromkeys(per_label, 0)
    limits = failures.Criteria(**task["run"]["failure"])
    for k, loop in enumerate(loops):
        parameters = dict(loop["parameters"], **{task["fmu"]: task["values"]})
        row = run_one(task["run"], loop["sample"], parameters, controller, loop["reference"])
        value = row.get(f"entire_{task['objective']}", math.nan)
        runs.append({"sample": loop["sample"], "label": loop["label"], "status": row["status"],
                     "value": float(value), "severity": severity(row, task["run"]["t_end"], limits)})
        failed[loop["label"]] += row["status"] != "ok"
        last_of_plant = k + 1 == len(loops) or loops[k + 1]["sample"] != loop["sample"]
        if last_of_plant and any(failed[label] > allowed[label] for label in failed):
            break  # infeasible whatever the other plants give
    result = score(runs, task["robust"], per_label)
    return dict(result, runs=runs, skipped=len(loops) - len(runs))


def severity(row: dict, t_end: float, limits) -> float:
    """How badly a run failed, within [0, 1) (0 for a run that did not): a crash or runaway the earlier, an
    oscillation or saturation the further past its limit, the worse.

    Returns
    -------
    float
    """
    status = row["status"]
    if status == "ok":
        return 0.0
    figure = float(row.get("figure", math.nan))
    kind = failures.KINDS[status]
    if status in ("limit_cycle", "saturated") and figure > 0:  # how far past its limit
        limit = kind.limit(limits)
        return float(1.0 - limit / figure) if figure > limit else 0.0
    import re
    found = re.search(r"at t = ([0-9.eE+-]+) s", row.get("message", ""))
    if found:
        return float(min(max(1.0 - float(found.group(1)) / t_end, 0.0), 0.999))
    return 0.999


def score(runs: list[dict], robust: bool, planned: dict | None = None) -> dict:
    """The objective of a candidate's runs: the mean over the references of the criterion (nominal plant), or of
    its censored 90th percentile over the plants (``robust``).

    Parameters
    ----------
    planned : dict, optional
        Reference label -> the runs planned (the racing may have stopped before): the percentile is over those,
        the runs not made counted as neither.

    Returns
    -------
    dict
        ``objective``, ``penalised``, ``feasible``, ``failed`` (the share of failed runs of those made),
        ``severity`` (their mean severity).
    """
    labels = list(dict.fromkeys([*(planned or {}), *(r["label"] for r in runs)]))
    failed_share = sum(r["status"] != "ok" for r in runs) / len(runs)
    bad = [r.get("severity", 0.0) for r in runs if r["status"] != "ok"]
    mean_severity = float(np.mean(bad)) if bad else 0.0
    per = []
    for label in labels:
        mine = [r for r in runs if r["label"] == label]
        x = statistics.censored([r["value"] for r in mine], [r["status"] != "ok" for r in mine])
        if planned and len(mine) < planned.get(label, len(mine)):
            per.append(math.inf)  # the racing stopped it: infeasible
            continue
        per.append(statistics.censored_quantile(x, QUANTILE) if robust else float(np.max(x) if np.isinf(x).any()
                                                                                   else np.mean(x)))
    objective = float(np.mean(per))
    feasible = math.isfinite(objective)
    return {"objective": objective, "feasible": feasible, "failed": failed_share, "severity": mean_severity,
            "penalised": objective if feasible else PENALTY + failed_share + SEVERITY_WEIGHT * mean_severity}


@dataclass
class Tuning:
    """One controller's tuning, as asked.

    ``controller`` is a registered name or a contender (:mod:`hydrostudies.contenders`): a foreign FMU is tuned
    the same way, its runs in a sandbox.  ``budget`` (evaluations per seed) is ``budget_per_dim`` times the
    dimension unless given.
    """

    controller: object
    objective: str = "MPA"
    budget: int | None = None
    plants: int = PLANTS
    seed: int = 0
    t_end: float = T_END
    run_timeout: float | None = None
    budget_per_dim: int = BUDGET_PER_DIM
    seeds: int = SEEDS
    plant_seed: int = PLANT_SEED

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
        if self.budget_per_dim < 1:
            raise TuneError(f"--budget-per-dim {self.budget_per_dim} must be at least 1")
        if self.budget is None:
            self.budget = self.budget_per_dim * self.dimension
        if self.budget < self.population:
            raise TuneError(f"--budget {self.budget}: at least one generation of {self.population} candidates")
        if self.plants < 0:
            raise TuneError(f"--plants {self.plants} must be 0 (the nominal plant) or more")
        if self.seeds < 1:
            raise TuneError(f"--seeds {self.seeds} must be at least 1")

    @property
    def dimension(self) -> int:
        """How many parameters are searched.

        Returns
        -------
        int
        """
        return len(self.controller.tunables)

    @property
    def population(self) -> int:
        """The global search's candidates per generation.

        Returns
        -------
        int
        """
        return population(self.dimension)

    @property
    def generations(self) -> int:
        """At most this many generations of the global search (the first included).

        Returns
        -------
        int
        """
        return max(1, int(round((1 - LOCAL_SHARE) * self.budget)) // self.population)

    def task(self, values: dict, loops: list) -> dict:
        """Plain data of one evaluation.

        Returns
        -------
        dict
        """
        from hydroservo.ondemand import library_for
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


def search(tuning: Tuning, space: Space, seed: int, loops: list, cluster, progress=None, done: int = 0) -> dict:
    """One seed's search on the search plants: the global search, then the local finish, in one budget.

    Returns
    -------
    dict
        ``seed``, ``history`` (every evaluation: values, objective, feasible, failed, severity, phase),
        ``best`` (its index), ``generations`` (the global search's), ``converged`` (whether the global search
        stopped by its convergence test), ``local_steps``.
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc
    defaults = space.defaults()
    x0 = space.unit(defaults)
    history: list[dict] = []
    total = tuning.budget * tuning.seeds

    def values_at(u):
        # the published values exactly (the optimiser's scaling may move them by an ulp), else the point's
        return dict(defaults) if np.allclose(u, x0, rtol=0.0, atol=1e-12) else space.values(u)

    def run(points, phase):
        points = [np.clip(np.asarray(u, dtype=float), 0.0, 1.0) for u in points][:tuning.budget - len(history)]
        results = cluster.map(evaluate, [tuning.task(values_at(u), loops) for u in points], "tune")
        for u, r in zip(points, results):
            history.append({"values": values_at(u), "objective": r["objective"], "feasible": r["feasible"],
                            "failed": r["failed"], "severity": r["severity"], "penalised": r["penalised"],
                            "skipped": r["skipped"], "phase": phase, "point": [float(x) for x in u]})
            if progress is not None:
                progress(done + len(history), total)
        return [r["penalised"] for r in results]

    best_per_generation: list[float] = []
    stall = {"converged": False}

    def mapper(_, candidates):
        values = run(list(candidates), "global")
        best_per_generation.append(min(h["penalised"] for h in history))
        return values + [math.inf] * (len(list(candidates)) - len(values))

    def converged(intermediate_result=None):  # the name scipy asks for to pass its OptimizeResult
        if len(history) >= tuning.budget:
            return True
        if len(best_per_generation) > STALL_GENERATIONS:
            before, now = best_per_generation[-1 - STALL_GENERATIONS], best_per_generation[-1]
            if before - now <= STALL_SHARE * abs(before):
                stall["converged"] = True
                return True
        return False

    dimension = len(space.tunables)
    init = qmc.LatinHypercube(d=dimension, seed=seed).random(tuning.population)
    init[0] = x0  # evaluated first; scipy puts x0 first as well
    differential_evolution(lambda u: 0.0, [(0.0, 1.0)] * dimension, maxiter=tuning.generations - 1,
                           popsize=tuning.population, init=init, x0=x0, seed=seed, polish=False,
                           updating="deferred", workers=mapper, tol=0.0, atol=0.0, mutation=(0.5, 1.0),
                           recombination=0.7, callback=converged)
    generations = len(best_per_generation)
    # the local finish: a compass search from the best point, each poll a batch
    step, steps = FIRST_STEP, 0
    while len(history) < tuning.budget and step >= MIN_STEP:
        best = min(range(len(history)), key=lambda k: (history[k]["penalised"], k))
        centre = np.array(history[best]["point"])
        polls = []
        for axis in range(dimension):
            for sign in (1.0, -1.0):
                p = centre.copy()
                p[axis] = min(max(p[axis] + sign * step, 0.0), 1.0)
                if not np.allclose(p, centre):
                    polls.append(p)
        if not polls:
            break
        values = run(polls, "local")
        steps += 1
        if not values or min(values) >= history[best]["penalised"]:
            step /= 2.0
    best = min(range(len(history)), key=lambda k: (history[k]["penalised"], k))
    return {"seed": seed, "history": history, "best": best, "generations": generations,
            "converged": stall["converged"], "local_steps": steps}


def tune(tuning: Tuning, out: Path, scheduler: str | None = None, workers: int | None = None,
         progress=None) -> dict:
    """Search from every seed, re-rank the seeds' bests on the held-out plants, check the result on what was held
    out, write the TOML, the JSON and the convergence figure.

    Returns
    -------
    dict
        What ``<controller>.json`` holds.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise TuneError(f"--out {out} is a file, not a folder")
    space = Space(tuning.controller.tunables, tuning.controller.defaults)
    search_plants, held_out = evaluation_plants(tuning.plants, tuning.plant_seed)
    benchmark = {ref: (ref, {}) for ref in REFERENCES}
    loops = _loops(search_plants, benchmark, tuning.t_end)
    held_loops = _loops(held_out, benchmark, tuning.t_end) if held_out else []
    defaults = space.defaults()
    wall = time.perf_counter()
    try:
        cluster = Cluster(scheduler, workers)
        cluster.__enter__()
    except ClusterError as err:
        raise TuneError(str(err)) from None
    try:
        seeds = []
        for k in range(tuning.seeds):
            seeds.append(search(tuning, space, tuning.seed + k, loops, cluster, progress,
                                done=sum(len(s["history"]) for s in seeds)))
        bests = [s["history"][s["best"]]["values"] for s in seeds]
        held = cluster.map(evaluate, [tuning.task(v, held_loops) for v in [defaults, *bests]], "held-out") \
            if held_loops else [None] * (len(bests) + 1)
        for s, h in zip(seeds, held[1:]):
            s["held_out"] = _summary(h) if h else None
        # the result: the seeds' bests on the search plants, re-ranked on the held-out ones, the published values
        # among them: a search that no held-out plant confirms does not replace what it started from
        chosen = min(range(len(seeds)), key=lambda k: (
            (seeds[k]["held_out"]["penalised"] if seeds[k]["held_out"] else 0.0),
            seeds[k]["history"][seeds[k]["best"]]["penalised"], k))
        kept_published = bool(held_loops) and held[0]["penalised"] < seeds[chosen]["held_out"]["penalised"]
        tuned = dict(defaults) if kept_published else bests[chosen]
        checks = {}
        if held_loops:
            checks["held_out_plants"] = {"default": _summary(held[0]),
                                         "tuned": _summary(held[0]) if kept_published else seeds[chosen]["held_out"]}
        check_loops = _loops([(0, None)], HELD_OUT, tuning.t_end)
        results = cluster.map(evaluate, [tuning.task(v, check_loops) for v in (defaults, tuned)], "check")
        checks["held_out_references"] = {"default": _summary(results[0]), "tuned": _summary(results[1])}
    finally:
        cluster.__exit__(None, None, None)
    first = seeds[0]["history"][0]
    searched = [s["history"][s["best"]]["objective"] for s in seeds]
    held_objectives = [s["held_out"]["objective"] for s in seeds if s["held_out"]]
    c = tuning.controller
    result = {"controller": c.key, "fmu": c.fmu, "label": c.label, "provenance": c.provenance("core"),
              "objective": tuning.objective,
              "statistic": (f"mean over the references of the {100 * QUANTILE:g}th percentile over the plants, "
                            "failures counted worst" if tuning.plants else "mean over the references, nominal "
                            "plant; any failed run infeasible"),
              "budget": tuning.budget, "budget_per_dim": tuning.budget_per_dim if tuning.budget ==
              tuning.budget_per_dim * tuning.dimension else None, "dimension": tuning.dimension,
              "evaluations": sum(len(s["history"]) for s in seeds), "population": tuning.population,
              "generations": tuning.generations, "plants": tuning.plants, "seed": tuning.seed,
              "seeds_count": tuning.seeds, "plant_seed": tuning.plant_seed, "t_end": tuning.t_end,
              "optimiser": "scipy.optimize.differential_evolution (deferred updating), then a compass search",
              "convergence_test": f"the best improved by less than {100 * STALL_SHARE:g} % over "
                                  f"{STALL_GENERATIONS} generations",
              "failure": failures.Criteria().as_dict(), "space": space.as_dict(), "defaults": defaults,
              "search_plants": _plants_table(search_plants), "held_out_plants": _plants_table(held_out),
              "tuned": tuned, "chosen_seed": None if kept_published else seeds[chosen]["seed"],
              "kept_published": kept_published, "objective_default": first["objective"],
              "objective_tuned": first["objective"] if kept_published else
              seeds[chosen]["history"][seeds[chosen]["best"]]["objective"],
              "spread": {"search": [min(searched), max(searched)],
                         "held_out": [min(held_objectives), max(held_objectives)] if held_objectives else None},
              "seeds": [{"seed": s["seed"], "tuned": s["history"][s["best"]]["values"],
                         "objective_search": s["history"][s["best"]]["objective"],
                         "objective_held_out": s["held_out"]["objective"] if s["held_out"] else None,
                         "held_out": s["held_out"], "evaluations": len(s["history"]),
                         "generations": s["generations"], "converged": s["converged"],
                         "local_steps": s["local_steps"], "best_evaluation": s["best"],
                         "runs_saved_by_racing": sum(h["skipped"] for h in s["history"]),
                         "history": s["history"]} for s in seeds],
              "checks": checks}
    write(result, out)  # no wall time in the files: the same seeds and budget give the same bytes
    result["wall_time"] = time.perf_counter() - wall
    return result


def _plants_table(plants) -> list:
    """The plants as the .json lists them: each sample with its factors by name."""
    spec = Spec.read(None)
    return [{"sample": k, "factors": dict(zip(spec.names, (float(x) for x in f))) if f is not None else "nominal"}
            for k, f in plants]


def _summary(result: dict) -> dict:
    if result is None:
        return None
    by = {}
    for r in result["runs"]:
        by.setdefault(r["label"], []).append(r)
    return {"objective": result["objective"], "feasible": result["feasible"], "failed": result["failed"],
            "penalised": result["penalised"],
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
                 f"cosim tune --controller {result['provenance'].get('file', name)} --objective {result['objective']} "
                 f"--budget {result['budget']} --plants {result['plants']} --seeds {result['seeds_count']} --seed "
                 f"{result['seed']} --plant-seed {result['plant_seed']}: {result['objective']} "
                 f"{_text(result['objective_default'])} -> {_text(result['objective_tuned'])}")
    (out / f"{name}.json").write_text(json.dumps(jsonable(result), indent=2, allow_nan=False))
    convergence(result, out / f"{name}_convergence.png")


def _text(x: float) -> str:
    return f"{x:.6g}" if math.isfinite(x) else "infeasible"


def convergence(result: dict, path: Path) -> Path:
    """Each seed's best so far (feasible candidates: the objective; before the first feasible one, nothing) against
    its evaluations, the global search and the local finish told apart, the published values' objective beside.

    Returns
    -------
    pathlib.Path
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    scale = 1e3 if result["objective"] in ("APA", "MPA", "WPA") else 1.0
    for n, s in enumerate(result["seeds"]):
        history = s["history"]
        k = np.arange(1, len(history) + 1)
        value = np.array([h["objective"] if h["feasible"] else math.nan for h in history])
        best = np.fmin.accumulate(np.where(np.isfinite(value), value, np.inf))
        line, = ax.step(k, scale * np.where(np.isfinite(best), best, np.nan), where="post",
                        label=f"seed {s['seed']}: {_text(s['objective_search'])}"
                        + (f", held out {_text(s['objective_held_out'])}" if s["objective_held_out"] is not None
                           else ""))
        local = [i for i, h in enumerate(history) if h["phase"] == "local"]
        if local:
            ax.axvline(local[0] + 1, color=line.get_color(), lw=0.6, ls=":")
    if math.isfinite(result["objective_default"]):
        ax.axhline(scale * result["objective_default"], color="k", lw=0.6, ls="--", label="published values")
    ax.set_yscale("log")
    ax.set_xlabel("evaluation (dotted: the local finish starts)")
    ax.set_ylabel(f"best {result['objective']}" + (" [mm]" if scale == 1e3 else ""))
    ax.set_title(f"{result.get('label', result['controller'])}: {result['budget']} evaluations a seed, "
                 f"{result['plants'] or 'nominal'} plant(s)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.14, top=0.9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
