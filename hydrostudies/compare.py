"""The controller comparison of section 5.2: runs, criteria, tables, figures and a report.

``cosim compare`` runs every registered controller against the realistic
plant for the sinusoidal and the point-to-point reference, each also with the
supply pressure halved (for RI) and with the Plant's sensor models on, in
parallel processes; computes every
criterion of :data:`hydrostudies.criteria.CRITERIA` over the entire run
(t_s = 0) and the steady state (t_s = 10 s); and writes metrics.json / .csv /
.md, bar charts like figures 11-13, tracking/error/input figures like figures
5-10, and report.md, which ends with the paper's claims, each marked
reproduced or not.

A job is plain data (the participants' files and parameters), so a worker
process needs nothing registered: a controller added in the calling process
runs as well as the built-in ones.
"""
from __future__ import annotations

import json
import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from fmus.controller import CONTROLLERS

from . import criteria
from .criteria import WINDOWS
from .scenarios import (DEFAULT_FMU_DIR, HELD_OUT, PACKAGES, REFERENCE_LABELS, REFERENCES, STEP_SIZE, T_END,
                        Scenario, spool_limit, spool_opening)

#: Bonchis et al. halve the supply pressure for RI.
REDUCED_SUPPLY = 0.5
#: Two criterion values are "alike" when their ratio lies within [1/ALIKE, ALIKE].
ALIKE = 1.5
#: The reference controller of the composite index.
BASELINE = "pi"
#: The suffix of a tuned controller's runs (``cosim compare --tuned``).
TUNED = ".tuned"
#: Plants of the comparison's paired study (``cosim compare --plants``): the verdict's default.
PLANTS = 64


@dataclass(frozen=True)
class Job:
    """One run of the comparison, as plain data."""

    controller: str
    label: str               # the controller's label in tables
    reference: str
    reduced: bool
    out_dir: str
    scenario: dict           # Scenario(**scenario)
    figures: bool
    sensors: bool = False    # the Plant's sensor models on
    held_out: str = ""       # a reference the tuning never saw (its label in hydrostudies.scenarios.HELD_OUT)
    run_timeout: float | None = None  # s: a foreign controller's run beyond it is hung

    @property
    def name(self) -> str:
        """The run's file stem.

        Returns
        -------
        str
        """
        return (f"{self.controller}_{self.held_out or self.reference}" + ("_reduced_supply" if self.reduced else "")
                + ("_sensors" if self.sensors else ""))


def make_jobs(out: Path, fmu_dir: Path, controllers=None, engine: str = "fmu", parameters: dict | None = None,
              tuned: dict | None = None, run_timeout: float | None = None, plant=None,
              cycles: dict | None = None, figures: bool = True) -> list[Job]:
    """The comparison's runs: every controller on every reference, nominal, with half the supply pressure, and
    with the sensor models; with ``tuned`` (controller -> its tuned values) each tuned controller again as
    ``<name>.tuned``, and both on the references the tuning never saw.  On a foreign ``plant``
    (:class:`hydrostudies.plants.ForeignPlant`) the nominal runs only: half the supply pressure and the sensor
    models are our Plant's parameters.  Each duty cycle of ``cycles`` (its name -> the Reference's table
    parameters and its run's duration [s], :func:`cycle_runs`) adds every controller's nominal run on it.
    ``figures``: the nominal runs draw their tracking, error and input figures.

    Parameters
    ----------
    controllers : list, optional
        Registered names or contenders (:mod:`hydrostudies.contenders`); every registered controller by default.
    parameters : dict, optional
        FMU -> name -> value applied to every run (``--params``).

    Returns
    -------
    list of Job
    """
    from fmus.plant import PLANT, SENSORS

    from .contenders import contenders_of

    supply = PLANT.variable("p_s").start
    work = []
    base = parameters or {}

    def merged(*tables):
        out_ = {}
        for table_ in tables:
            for fmu, values in table_.items():
                out_.setdefault(fmu, {}).update(values)
        return out_

    def add(key, label, c, reference, reduced, sensors, extra, figures, held_out="", **options):
        scenario = Scenario.of(c, reference, fmu_dir=str(fmu_dir), parameters=merged(base, extra), engine=engine,
                               plant=plant.plain() if plant is not None else None, **options)
        scenario.controller = key
        # plain data: the workers get the libraries as paths and a foreign FMU's file, and need nothing registered
        work.append(Job(key, label, reference, reduced, str(out), scenario.plain(), figures, sensors, held_out,
                        run_timeout))

    bench = {c.key: c for c in contenders_of(controllers)}
    variants = [(c, c.key, c.label, {}) for c in bench.values()]
    variants += [(bench[name], f"{name}{TUNED}", f"{bench[name].label} tuned", {bench[name].fmu: values})
                 for name, values in (tuned or {}).items()]
    for c, key, label, values in variants:
        for reference in REFERENCES:
            for reduced, sensors in ((False, False), (True, False), (False, True))[:1 if plant else 3]:
                extra = {"Plant": {"p_s": REDUCED_SUPPLY * supply}} if reduced else {}
                if sensors:
                    extra = {"Plant": {"sensors": SENSORS.value("modelled")}}
                add(key, label, c, reference, reduced, sensors, merged(values, extra),
                    figures and not (reduced or sensors))
        for name, (table_, t_end) in (cycles or {}).items():
            add(key, label, c, name, False, False, values, figures, reference_table=table_, t_end=t_end)
        if tuned:
            for held, (shape, reference_parameters) in HELD_OUT.items():
                add(key, label, c, shape, False, False, merged(values, {"Reference": reference_parameters}), False,
                    held)
    return work


def run_job(job: Job) -> dict:
    """Run one closed loop, write its recording (and figures), return its criteria per window; a foreign
    controller's in a sandbox (:mod:`hydrostudies.isolation`).

    Returns
    -------
    dict
    """
    scenario = Scenario(**job.scenario)
    if scenario.foreign:  # a foreign FMU's run in this process's sandbox: a crash or hang is the run's alone
        from . import isolation
        try:
            return isolation.call(run_job_here, job, who=scenario.who, timeout=job.run_timeout)
        except isolation.RunFailed as err:
            return dict(_result(job), error=str(err), status=err.status)
    return run_job_here(job)


def _result(job: Job) -> dict:
    """A job's result before its run: what it was, and no error yet."""
    return {"job": job.name, "controller": job.controller, "label": job.label, "reference": job.reference,
            "reduced": job.reduced, "sensors": job.sensors, "held_out": job.held_out, "error": None}


def run_job_here(job: Job) -> dict:
    """:func:`run_job` in this process.

    Returns
    -------
    dict
    """
    from cosim import recording as rec_io
    from cosim.participant import CoSimulationError
    result = _result(job)
    runs = Path(job.out_dir) / "runs"
    scenario = Scenario(**job.scenario)
    sink = rec_io.CsvSink(runs / f"{job.name}.csv", scenario.describe(), PACKAGES)
    try:
        recording = scenario.run(sinks=[sink])
    except CoSimulationError as err:
        result["error"] = str(err)
        return result
    if job.figures:
        from .plots import plot_run
        plot_run(recording, Path(job.out_dir) / "figures", f"{job.controller}_{job.reference}")
    run = criteria.Run(recording.time, recording["y_r"] - recording["y"], spool_opening(recording), spool_limit(recording))
    # a duty cycle shorter than a window's start has no value there (NaN: "—" in the report)
    result["windows"] = {name: criteria.run_criteria(run, t_s) if t_s < recording.time[-1] else
                         {c.name: math.nan for c in criteria.of_kind("run")} for name, t_s in WINDOWS.items()}
    result["wall_time"] = recording.metadata["wall_time"]
    return result


def cycle_runs(files: dict, tables: dict, step_size: float = STEP_SIZE) -> dict:
    """The duty cycles of ``--reference FILE`` as :func:`make_jobs` takes them: name -> (the Reference's table
    parameters, the run's duration), each run as long as its cycle (to whole steps; 20 s where it is shorter, as the
    paper's runs are).

    Returns
    -------
    dict
    """
    out = {}
    for name, table_ in tables.items():
        length = float(table_["table_times"].split()[-1])
        out[name] = (table_, max(T_END, round(math.ceil(length / step_size - 1e-9) * step_size, 9)))
    return out


def cycle_table(results: list[dict]) -> dict:
    """The nominal runs on the duty cycles from files: controller -> cycle -> window -> criterion -> value.

    Returns
    -------
    dict
    """
    out = {}
    for r in results:
        if r["reference"] in REFERENCES or r.get("held_out") or r["reduced"] or r.get("sensors"):
            continue
        windows = r["windows"] if not r["error"] else {w: {c.name: math.nan for c in criteria.of_kind("run")}
                                                       for w in WINDOWS}
        out.setdefault(r["controller"], {})[r["reference"]] = windows
    return out


def cycle_markdown(cycles: dict, labels: dict | None = None) -> str:
    """:func:`cycle_table` as a markdown table (lengths in mm).

    Returns
    -------
    str
    """
    columns = list(criteria.of_kind("run"))
    lines = ["| controller | duty cycle | window | " + " | ".join(c.heading for c in columns) + " |",
             "|---|---|---|" + "---|" * len(columns)]
    for c, by_cycle in cycles.items():
        for name, windows in by_cycle.items():
            for w, v in windows.items():
                lines.append(f"| {_label(c, labels)} | {name} | {w} | " + " | ".join(
                    "—" if not math.isfinite(v[k.name]) else k.show(v[k.name]) if k.shown[0] else f"{v[k.name]:.3g}"
                    for k in columns) + " |")
    return "\n".join(lines) + "\n"


def table(results: list[dict]) -> dict:
    """controller -> reference -> window -> criterion -> value (NaN where a run failed).

    Returns
    -------
    dict
    """
    by = {(r["controller"], r["reference"], r["reduced"]): r for r in results
          if not r.get("sensors") and not r.get("held_out")}
    controllers = list(dict.fromkeys(r["controller"] for r in results))
    run_names = [c.name for c in criteria.of_kind("run")]
    out = {}
    for c in controllers:
        for ref in REFERENCES:
            nominal, reduced = by.get((c, ref, False)), by.get((c, ref, True))
            for w in WINDOWS:
                values = dict(nominal["windows"][w]) if nominal and not nominal["error"] else \
                    {k: math.nan for k in run_names}
                half = reduced["windows"][w] if reduced and not reduced["error"] and values["MPA"] > 0 else None
                out.setdefault(c, {}).setdefault(ref, {})[w] = criteria.with_robustness(values, half)
    for ref in REFERENCES:
        for w in WINDOWS:
            baseline = out.get(BASELINE, {}).get(ref, {}).get(w)
            for c in controllers:
                out[c][ref][w] = criteria.with_composite(out[c][ref][w], baseline)
    return out


def sensor_table(results: list[dict]) -> dict:
    """controller -> reference -> window -> run criterion -> value, with the sensor models on (NaN if it failed).

    Returns
    -------
    dict
    """
    names = [c.name for c in criteria.of_kind("run")]
    out = {}
    for r in results:
        if r.get("sensors") and not r.get("held_out"):
            for w in WINDOWS:
                values = r["windows"][w] if not r["error"] else dict.fromkeys(names, math.nan)
                out.setdefault(r["controller"], {}).setdefault(r["reference"], {})[w] = dict(values)
    return out


def beyond_the_paper(t: dict, sensed: dict) -> list[dict]:
    """BS2OF's targets (docs/bs2of.md) that the comparison measures, each met or not.

    Returns
    -------
    list of dict
    """
    if not {"bs1", "bs2", "bs2of"} <= set(t):
        return []
    out = []
    mpa = {c: [t[c][ref]["entire"]["MPA"] for ref in REFERENCES] for c in ("bs1", "bs2", "bs2of")}
    met = [a <= 1.5 * b and a < c for a, b, c in zip(mpa["bs2of"], mpa["bs2"], mpa["bs1"])]
    out.append({"claim": "BS2OF's MPA is at most 1.5 times BS2's and below BS1's (entire run)",
                "reproduced": all(met),
                "evidence": "BS2OF " + ", ".join(f"{1e3 * x:.3g}" for x in mpa["bs2of"]) + " mm; BS2 "
                            + ", ".join(f"{1e3 * x:.3g}" for x in mpa["bs2"]) + " mm; BS1 "
                            + ", ".join(f"{1e3 * x:.3g}" for x in mpa["bs1"]) + " mm (sinusoidal, point-to-point)"})
    if {"bs2", "bs2of"} <= set(sensed):
        with_ = {c: [sensed[c][ref]["entire"]["MPA"] for ref in REFERENCES] for c in ("bs2", "bs2of")}
        out.append({"claim": "with the sensor models, BS2OF's MPA is below BS2's (entire run)",
                    "reproduced": all(a < b for a, b in zip(with_["bs2of"], with_["bs2"])),
                    "evidence": "BS2OF " + ", ".join(f"{1e3 * x:.3g}" for x in with_["bs2of"]) + " mm; BS2 "
                                + ", ".join(f"{1e3 * x:.3g}" for x in with_["bs2"]) + " mm"})
    return out


def claims(t: dict) -> list[dict]:
    """The paper's claims (section 5.2) about PI, BS1 and BS2, each with its verdict and the numbers behind it.

    Returns
    -------
    list of dict
    """
    if not {"pi", "bs1", "bs2"} <= set(t):
        return []
    cases = [(ref, w) for ref in REFERENCES for w in WINDOWS]

    def values(c, k):
        return [t[c][ref][w][k] for ref, w in cases]

    def fmt(xs, unit="mm", scale=1e3):
        return ", ".join(f"{scale * x:.3g}" for x in xs) + f" {unit}"
    out = []
    for k in ("APA", "MPA", "WPA"):
        bs2, bs1, pi = values("bs2", k), values("bs1", k), values("pi", k)
        wins = [a < b and a < c for a, b, c in zip(bs2, bs1, pi)]
        out.append({"claim": f"BS2 is better than BS1 and PI on {k}",
                    "reproduced": all(wins),
                    "evidence": f"{sum(wins)} of 4 cases; BS2 {fmt(bs2)}; BS1 {fmt(bs1)}; PI {fmt(pi)}"})
    for k in ("MPA", "WPA"):
        ratios = [a / b for a, b in zip(values("bs1", k), values("pi", k))]
        alike = [1 / ALIKE <= r <= ALIKE for r in ratios]
        out.append({"claim": f"BS1 and PI are alike on {k} (ratio within 1/{ALIKE:g} and {ALIKE:g})",
                    "reproduced": all(alike),
                    "evidence": "BS1/PI = " + ", ".join(f"{r:.2f}" for r in ratios)})
    bs1, pi = values("bs1", "APA"), values("pi", "APA")
    better = [a < b for a, b in zip(bs1, pi)]
    out.append({"claim": "BS1 is better than PI on APA", "reproduced": all(better),
                "evidence": f"{sum(better)} of 4 cases; BS1 {fmt(bs1)}; PI {fmt(pi)}"})
    sat1 = [t["bs1"][ref]["entire"]["SAT"] for ref in REFERENCES]
    sat2 = [t["bs2"][ref]["entire"]["SAT"] for ref in REFERENCES]
    out.append({"claim": "BS1 reaches the 5 mm spool limit and BS2 does not",
                "reproduced": max(sat1) > 0 and max(sat2) == 0,
                "evidence": "fraction of the run at the limit: BS1 " + ", ".join(f"{x:.3g}" for x in sat1)
                            + "; BS2 " + ", ".join(f"{x:.3g}" for x in sat2) + " (sinusoidal, point-to-point)"})
    return out


def ci_sentence(t: dict, labels: dict | None = None) -> str:
    """Why the paper's composite index ranks as it does, said with the table's numbers: CI is a mean of ratios
    to the PI, (1 + RI) among them, so a controller whose tiny MPA grows much at half supply (a large RI, a
    relative change) is pushed down however far ahead it is on APA, MPA and WPA.

    Returns
    -------
    str
    """
    by_ci = sorted((c for c in t if not c.endswith(TUNED) and math.isfinite(t[c]["sine"]["entire"]["CI"])),
                   key=lambda c: t[c]["sine"]["entire"]["CI"])
    if not by_ci:
        return "CI needs the PI in the comparison (it is relative to the PI)."
    first = by_ci[0]
    by_mpa = sorted((c for c in t if not c.endswith(TUNED) and math.isfinite(t[c]["sine"]["entire"]["MPA"])),
                    key=lambda c: t[c]["sine"]["entire"]["MPA"])[0]
    if first == by_mpa:
        return (f"CI ranks {_label(first, labels)} first, as MPA does.")
    a, b = t[first]["sine"]["entire"], t[by_mpa]["sine"]["entire"]
    return (f"CI, the paper's composite index, is a mean of four ratios to the PI, (1 + RI) among them; it ranks "
            f"{_label(first, labels)} first ({a['CI']:.3g} on the sine against {_label(by_mpa, labels)}'s "
            f"{b['CI']:.3g}) because RI is a relative change: {_label(by_mpa, labels)}'s MPA of "
            f"{1e3 * b['MPA']:.3g} mm grows by a factor {1 + b['RI']:.3g} at half supply (RI {b['RI']:.3g}, "
            f"{_label(first, labels)}'s {a['RI']:.3g}), which outweighs its APA, MPA and WPA ratios to the PI of "
            f"{b['APA'] / t[BASELINE]['sine']['entire']['APA']:.2g}, {b['MPA'] / t[BASELINE]['sine']['entire']['MPA']:.2g} "
            f"and {b['WPA'] / t[BASELINE]['sine']['entire']['WPA']:.2g}.  The verdict above does not use CI.")


def _label(c: str, labels: dict | None = None) -> str:
    """A controller's name in tables: ``labels``' (the comparison's contenders), else the registry's."""
    labels = labels or {}
    if c in labels:
        return labels[c]
    if c.endswith(TUNED) and (c[:-len(TUNED)] in labels or c[:-len(TUNED)] in CONTROLLERS):
        return f"{_label(c[:-len(TUNED)], labels)} tuned"
    return CONTROLLERS[c].label if c in CONTROLLERS else c


def write_tables(t: dict, out: Path, sensed: dict | None = None, labels: dict | None = None,
                 provenance: dict | None = None, cycles: dict | None = None) -> None:
    """metrics.json, metrics.csv and metrics.md (the runs with the sensor models as windows ``<window>_sensors``; the
    duty cycles from files, ``cycles``, as their own references)."""
    units = {c.name: c.unit for c in criteria.CRITERIA.values()}
    tables = {"units": units, "windows": WINDOWS, "values": t, "with_sensors": sensed or {},
              "provenance": provenance or {}}
    if cycles:
        tables["duty_cycles"] = cycles
    (out / "metrics.json").write_text(json.dumps(tables, indent=2, allow_nan=True))
    rows = ["controller,reference,window,criterion,value,unit"]
    for c, refs in t.items():
        for ref, ws in refs.items():
            for w, vs in ws.items():
                for k, criterion in criteria.CRITERIA.items():
                    rows.append(f"{c},{ref},{w},{k},{vs[k]:.10g},{criterion.unit}")
    for c, refs in (sensed or {}).items():
        for ref, ws in refs.items():
            for w, vs in ws.items():
                for k, value in vs.items():
                    rows.append(f"{c},{ref},{w}_sensors,{k},{value:.10g},{criteria.CRITERIA[k].unit}")
    for c, by_cycle in (cycles or {}).items():
        for name, ws in by_cycle.items():
            for w, vs in ws.items():
                for k, value in vs.items():
                    rows.append(f"{c},{name},{w},{k},{value:.10g},{criteria.CRITERIA[k].unit}")
    (out / "metrics.csv").write_text("\n".join(rows) + "\n")
    (out / "metrics.md").write_text(markdown_table(t, labels))


def markdown_table(t: dict, labels: dict | None = None) -> str:
    """The criteria as a markdown table (lengths in mm).

    Returns
    -------
    str
    """
    columns = list(criteria.CRITERIA.values())
    lines = ["| controller | reference | window | " + " | ".join(c.heading for c in columns) + " |",
             "|---|---|---|" + "---|" * len(columns)]
    for c in t:
        for ref in REFERENCES:
            for w in WINDOWS:
                v = t[c][ref][w]
                lines.append(f"| {_label(c, labels)} | {REFERENCE_LABELS[ref]} | {w} | "
                             + " | ".join("—" if not math.isfinite(v[k.name]) else k.show(v[k.name])
                                          if k.shown[0] else f"{v[k.name]:.3g}" for k in columns)
                             + " |")
    return "\n".join(lines) + "\n"


def bar_charts(t: dict, out: Path, labels: dict | None = None) -> list[Path]:
    """Figures 11-13: per criterion, four bars per controller.

    Returns
    -------
    list of pathlib.Path
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    paths = []
    controllers = list(t)
    cases = [(ref, w) for ref in REFERENCES for w in WINDOWS]
    for criterion in (c for c in criteria.CRITERIA.values() if c.figure):
        k = criterion.name
        fig, ax = plt.subplots(figsize=(7, 3.4))
        width = 0.8 / len(cases)
        for i, (ref, w) in enumerate(cases):
            heights = [criterion.shown[1] * t[c][ref][w][k] for c in controllers]
            ax.bar(np.arange(len(controllers)) + (i - (len(cases) - 1) / 2) * width, heights, width,
                   label=f"{REFERENCE_LABELS[ref]}, {'entire' if w == 'entire' else 'steady state'}")
        ax.set_xticks(range(len(controllers)), [_label(c, labels) for c in controllers])
        ax.set(ylabel=criterion.heading, title=f"{k}: {criterion.title}")
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"{k.lower()}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def sensor_markdown(t: dict, sensed: dict, labels: dict | None = None) -> str:
    """The run criteria over the entire run without and with the sensor models (lengths in mm).

    Returns
    -------
    str
    """
    shown = criteria.of_kind("run")
    lines = ["| controller | reference | " + " | ".join(f"{c.heading}, ideal | with sensors" for c in shown) + " |",
             "|---|---|" + "---|---|" * len(shown)]
    for c in sensed:
        for ref in REFERENCES:
            a, b = t[c][ref]["entire"], sensed[c][ref]["entire"]
            show = lambda k, x: k.show(x) if k.shown[0] else f"{x:.3g}"  # noqa: E731
            lines.append(f"| {_label(c, labels)} | {REFERENCE_LABELS[ref]} | " + " | ".join(
                f"{show(k, a[k.name])} | {show(k, b[k.name])}" for k in shown) + " |")
    return "\n".join(lines) + "\n"


def report(t: dict, results: list[dict], out: Path, wall: float, sensed: dict | None = None,
           contenders=None, provenance: dict | None = None, verdict_lines=None, plant: dict | None = None,
           cycles: dict | None = None, reference_files: dict | None = None, figures: bool = True) -> Path:
    """report.md: the criteria, the figures, the paper's claims.

    Parameters
    ----------
    figures : bool
        The comparison drew its figures: the report shows them.
    plant : dict, optional
        What ran as the plant (:func:`hydrostudies.plants.our_provenance` or a foreign plant's provenance); a
        foreign plant's comparison makes no claim of the paper's (they are about its plant).
    cycles, reference_files : dict, optional
        The runs on the duty cycles from files (:func:`cycle_table`) and what the report names of each file.
    contenders : list of hydrostudies.contenders.Contender, optional
        The controllers compared (every registered one by default): their labels, descriptions and provenance.
    verdict_lines : list of str, optional
        The paired study's verdict (:func:`hydrostudies.verdict.lines`): the report's first screen.

    Returns
    -------
    pathlib.Path
    """
    from .contenders import contenders_of
    from .plants import our_provenance
    from .robustness_report import plant_lines, provenance_lines, reference_lines
    contenders = contenders_of(contenders)
    plant = plant or our_provenance()
    foreign_plant = bool(plant.get("foreign"))
    labels = {c.key: c.label for c in contenders}
    failed = [r for r in results if r["error"]]
    described = "; ".join(f"{c.label}: {c.description}" for c in contenders if c.key in t)
    published = {c: v for c, v in t.items() if not c.endswith(TUNED)}
    lines = ["# Controller comparison", ""]
    if verdict_lines:
        lines += verdict_lines + ["The paired study's rows, report and figures: study/.  Below, the comparison "
                                  "of the paper on the nominal plant.", "", "## On the nominal plant", ""]
    on = (f"the plant {plant['file']} (a foreign FMU, below; the nominal runs only: half the supply pressure and "
          "the sensor models are our Plant's)" if foreign_plant else "the realistic plant (LuGre friction, two "
          "compressible chambers with leakage, second-order valve with the 5 mm spool limit)")
    lines += [f"Controllers ({described}) on {on}, 20 s per run at a 1 ms sample period.  "
             "References: a sine of 50 mm at 0.5 Hz and a point-to-point move between 0 and +-50 mm.  Windows: "
             "the entire run (t_s = 0) and the steady state (t_s = 10 s).", "",
             "The comparison is only as fair as the tuning: the PI gains come from the documented tuning on the "
             "design model with the uncertain parameters (docs/pi_tuning.md); BS1 and BS2 use the paper's gains "
             "L and the adaptation gains of docs/derivation.md, on the same uncertain model."
             + (" A controller FMU from another tool runs as its author shipped it, wired by its port names, in a "
                "sandbox process (a crash or hang of its binary fails its run alone)."
                if any(c.foreign for c in contenders) else ""), ""]
    lines += provenance_lines(contenders, provenance or {c.key: c.provenance() for c in contenders})
    lines += plant_lines(plant)
    lines += ["", "## Criteria", "", "| criterion | definition | unit |", "|---|---|---|"]
    lines += [f"| {c.name}, {c.title}{' (the paper’s criterion, Bonchis et al.)' if c.name == 'CI' else ''} | "
              f"{c.definition} | {c.unit} |" for c in criteria.CRITERIA.values()]
    if foreign_plant:
        lines += ["", "RI halves the supply pressure of our Plant, and CI is built on RI: on a foreign plant neither "
                  "is measured (—), nor SAT where it gives no spool position.  docs/criteria.md has the details.",
                  "", markdown_table(t, labels)]
    else:
        lines += ["", "RI halves the plant's supply pressure without telling the controllers.  CI is relative to "
                  f"the {_label(BASELINE, labels)}; below 1 is better.  docs/criteria.md has the details.  "
                  + ci_sentence(t, labels), "", markdown_table(t, labels)]
    if sensed:
        from fmus.plant import PLANT
        q, n, tau = (PLANT.variable(k).start for k in ("y_resolution", "p_noise", "tau_sensor"))
        lines += ["## With the sensor models", "",
                  f"The same runs with the Plant's sensor models on (`Plant.sensors = modelled`): the position "
                  f"quantised to {1e6 * q:g} µm, white noise of {n / 1e5:g} bar RMS on each chamber pressure "
                  f"(seeded), a first-order lag of {1e3 * tau:g} ms on every measurement.  The criteria are of the "
                  "true position.", "", sensor_markdown(t, sensed, labels)]
    if cycles:
        lines += ["## On the duty cycles from files", "",
                  "Every controller, nominal, on each cycle (`--reference FILE`), interpolated by the Reference's "
                  "quintic spline (at rest at both ends, held beyond), each run as long as its cycle and at least "
                  f"{T_END:g} s.", "", cycle_markdown(cycles, labels)]
        lines += reference_lines(reference_files or {}, study=False)[1:] + [""]
        for c in cycles if figures else ():
            for name in cycles[c]:
                lines.append(f"### {_label(c, labels)}, duty cycle {name}")
                lines += [f"![{c}_{name} {kind}](figures/{c}_{name}_{kind}.png)" for kind in ("tracking", "error",
                                                                                           "input")]
                lines.append("")
    if figures:
        lines += ["## Figures 11 to 13", ""]
        lines += [f"![{c.name}]({c.name.lower()}.png)" for c in criteria.CRITERIA.values() if c.figure]
        lines += ["", "## Figures 5 to 10: tracking, tracking error and valve input", ""]
    for c in t if figures else ():
        for ref in REFERENCES:
            label = f"{c}_{ref}"
            lines.append(f"### {_label(c, labels)}, {REFERENCE_LABELS[ref]} reference")
            lines += [f"![{label} {kind}](figures/{label}_{kind}.png)" for kind in ("tracking", "error", "input")]
            lines.append("")
    verdicts = [] if foreign_plant else claims(published)
    if verdicts:
        lines += ["## The paper's claims", ""]
        for item in verdicts:
            lines.append(f"* **{'reproduced' if item['reproduced'] else 'not reproduced'}**: {item['claim']}. "
                         f"{item['evidence']}.")
        lines.append("")
        if not all(item["reproduced"] for item in verdicts):
            lines += ["What was tried for the claims not reproduced, and why they may differ: the section "
                      "\"The paper's claims\" of docs/criteria.md (`python benchmarks/claims.py` reruns it).", ""]
    beyond = [] if foreign_plant else beyond_the_paper(published, {c: v for c, v in (sensed or {}).items()
                                                                   if not c.endswith(TUNED)})
    if beyond:
        lines += ["## Beyond the paper: BS2OF's targets", ""]
        lines += [f"* **{'met' if item['reproduced'] else 'not met'}**: {item['claim']}. {item['evidence']}."
                  for item in beyond]
        lines += ["", "Its other targets (still holds, no chatter, failures) are measured in docs/bs2of.md.", ""]
    if any(c.endswith(TUNED) for c in t):
        lines += tuned_section(t, results, labels)
    if failed:
        lines += ["## Runs that failed", ""] + [f"* {r['job']}: {r['error']}" for r in failed] + [""]
    lines.append(f"{len(results)} runs, {wall:.1f} s wall time in all; recordings in runs/.")
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def die_with_parent(parent: int) -> None:
    """In a worker process: end when the process ``parent`` that started it ends, however it ends (Linux's
    parent-death signal), so that no worker outlives a comparison that was killed."""
    import ctypes
    import os
    import signal
    import sys
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # it died before the signal was asked for
        os._exit(1)


def split_tuned(t: dict) -> tuple[dict, dict]:
    """A table's published controllers, and its tuned ones under their own names.

    Returns
    -------
    tuple of dict
    """
    published = {c: v for c, v in t.items() if not c.endswith(TUNED)}
    tuned = {c[:-len(TUNED)]: v for c, v in t.items() if c.endswith(TUNED)}
    return published, tuned


def rankings(t: dict, criterion: str = "MPA", window: str = "entire") -> dict:
    """reference -> the controllers from best to worst on a criterion (a failed run, NaN, last).

    Returns
    -------
    dict
    """
    def key(c, ref):
        x = t[c][ref][window][criterion]
        return (not math.isfinite(x), x if math.isfinite(x) else 0.0)
    return {ref: sorted(t, key=lambda c: key(c, ref)) for ref in REFERENCES}


def held_out_table(results: list[dict]) -> dict:
    """controller (``<name>`` or ``<name>.tuned``) -> held-out reference -> APA and MPA of the entire run (NaN:
    failed).

    Returns
    -------
    dict
    """
    out = {}
    for r in results:
        if r.get("held_out"):
            values = r["windows"]["entire"] if not r["error"] else {"APA": math.nan, "MPA": math.nan}
            out.setdefault(r["controller"], {})[r["held_out"]] = {"APA": values["APA"], "MPA": values["MPA"]}
    return out


def tuned_section(t: dict, results: list[dict], labels: dict | None = None) -> list[str]:
    """The report's section on the equal-budget tuning: each controller as published and as tuned, which
    rankings and which of the paper's claims change, on the benchmark references and on the held-out ones.

    Returns
    -------
    list of str
    """
    published, tuned = split_tuned(t)
    both = [c for c in published if c in tuned]
    lines = ["## Tuned with an equal budget", "",
             "Each controller as published and as `cosim tune` left it (the same optimiser, budget and objective "
             "for every controller; docs/tuning.md).  MPA of the entire run, mm:", "",
             "| controller | " + " | ".join(f"{REFERENCE_LABELS[r]}, published | tuned" for r in REFERENCES) + " |",
             "|---|" + "---|---|" * len(REFERENCES)]
    for c in both:
        lines.append(f"| {_label(c, labels)} | " + " | ".join(
            f"{1e3 * published[c][r]['entire']['MPA']:.3g} | {1e3 * tuned[c][r]['entire']['MPA']:.3g}"
            for r in REFERENCES) + " |")
    mixed = dict(published, **{c: tuned[c] for c in both})
    before, after = rankings(published), rankings({c: mixed[c] for c in published})
    lines += ["", "Ranking by MPA (entire run), best first:", ""]
    for ref in REFERENCES:
        same = before[ref] == after[ref]
        lines.append(f"* {REFERENCE_LABELS[ref]}: published {' < '.join(_label(c, labels) for c in before[ref])}; tuned "
                     f"{' < '.join(_label(c, labels) for c in after[ref])} ({'unchanged' if same else '**changed**'})")
    old, new = claims(published), claims({c: mixed[c] for c in published})
    if old and new:
        lines += ["", "The paper's claims, published gains → tuned gains:", ""]
        for a, b in zip(old, new):
            change = "unchanged" if a["reproduced"] == b["reproduced"] else "**changes**"
            lines.append(f"* {a['claim']}: {'reproduced' if a['reproduced'] else 'not reproduced'} → "
                         f"{'reproduced' if b['reproduced'] else 'not reproduced'} ({change}). Tuned: {b['evidence']}.")
    held = held_out_table(results)
    if held:
        lines += ["", "On references the tuning never saw (nominal plant), MPA / APA of the entire run, mm:", "",
                  "| controller | " + " | ".join(f"{h}, published | tuned" for h in HELD_OUT) + " |",
                  "|---|" + "---|---|" * len(HELD_OUT)]

        def cell(c, h):
            v = held.get(c, {}).get(h)
            return "failed" if not v or not math.isfinite(v["MPA"]) else f"{1e3 * v['MPA']:.3g} / {1e3 * v['APA']:.3g}"
        for c in both:
            lines.append(f"| {_label(c, labels)} | " + " | ".join(f"{cell(c, h)} | {cell(c + TUNED, h)}" for h in HELD_OUT)
                         + " |")
        lines += ["", "Ranking by MPA on the held-out references, best first:", ""]
        for h in HELD_OUT:
            def mpa(c):
                v = held.get(c, {}).get(h, {"MPA": math.nan})["MPA"]
                return (not math.isfinite(v), v if math.isfinite(v) else 0.0)
            a = sorted(both, key=mpa)
            b = sorted(both, key=lambda c: mpa(c + TUNED))
            lines.append(f"* {h}: published {' < '.join(_label(c, labels) for c in a)}; tuned "
                         f"{' < '.join(_label(c, labels) for c in b)} ({'unchanged' if a == b else '**changed**'})")
    return lines + [""]


#: What a local cluster of 2 workers costs before its first run (their start and imports), and what a run of the
#: paired study costs, in s of wall (2026-12-22, 2 cores: a study of 2, 8, 16 and 32 plants of the 4 controllers
#: on the 2 references took 1.5, 2.5, 4.8 and 9.3 s in process, 2.6, 4.2, 4.3 and 7.0 s on a local cluster)
CLUSTER_START, STUDY_RUN = 2.0, 0.037


def in_process(runs: int, workers: int) -> bool:
    """Whether a paired study of ``runs`` runs is done sooner in this process than on a local cluster of
    ``workers``: where the cluster's start costs more than its parallel runs save (some 110 runs on 2 workers).
    The rows are the same either way.

    Returns
    -------
    bool
    """
    return workers <= 1 or runs * STUDY_RUN * (1.0 - 1.0 / workers) < CLUSTER_START


def compare(out: Path, jobs_count: int | None = None, fmu_dir: Path = DEFAULT_FMU_DIR, progress=None,
            controllers=None, engine: str = "fmu", parameters: dict | None = None,
            tuned: dict | None = None, run_timeout: float | None = None, plants: int = 0,
            seed: int = 0, plant=None, reference_tables: dict | None = None,
            reference_files: dict | None = None, figures: bool = True) -> tuple[dict, list]:
    """Run every job (in ``jobs_count`` processes), write everything; return (table, results).

    Parameters
    ----------
    figures : bool
        Draw the figures (``--no-figures``: the tables and the report alone, in about half the time).
    parameters : dict, optional
        FMU -> name -> value for every run (``--params``).
    tuned : dict, optional
        controller -> its tuned values (``--tuned DIR``): each also runs tuned, and on the held-out references.
    plants : int
        The paired study's plants (``--plants``; 0: the nominal plant alone): the default spec's plants, every
        controller on each, on the core engine, in ``out/study``; its verdict is the report's first screen.  It
        runs on a local cluster of ``jobs_count`` workers, or in this process where that is sooner
        (:func:`in_process`).
    plant : hydrostudies.plants.ForeignPlant, optional
        A foreign plant in place of ours (its nominal runs; ``plants`` must be 0).
    reference_tables, reference_files : dict, optional
        Duty cycles from files (``--reference FILE``): name -> the Reference's table parameters, and what the
        reports name of each file; every controller also runs on each, nominal.

    Returns
    -------
    tuple
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    from .contenders import contenders_of
    contenders = contenders_of(controllers)
    if plant is not None and plants:
        raise ValueError("the paired study draws our Plant's parameters; a foreign plant's: cosim robustness --plant")
    work = make_jobs(out, fmu_dir, contenders, engine, parameters, tuned, run_timeout, plant,
                     cycle_runs(reference_files or {}, reference_tables or {}), figures)
    if engine == "fmu":
        for job in work:
            Scenario(**job.scenario).participants()  # every FMU present and readable, before anything runs
    wall0 = time.perf_counter()
    jobs_count = jobs_count or multiprocessing.cpu_count()
    results = []
    if jobs_count == 1:
        for i, job in enumerate(work, 1):
            results.append(run_job(job))
            if progress:
                progress(i, len(work))
    else:
        with ProcessPoolExecutor(max_workers=jobs_count, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
            futures = [pool.submit(run_job, job) for job in work]
            for i, future in enumerate(as_completed(futures), 1):
                results.append(future.result())
                if progress:
                    progress(i, len(work))
    order = {job.name: i for i, job in enumerate(work)}
    results.sort(key=lambda r: order[r["job"]])
    t = table(results)
    sensed = sensor_table(results)
    labels = {c.key: c.label for c in contenders}
    provenance = {c.key: c.provenance(engine, fmu_dir) for c in contenders}
    from .plants import our_provenance
    plant_provenance = plant.provenance() if plant is not None else our_provenance(engine, fmu_dir)
    verdict_lines, study_summary = None, None
    if plants:
        from . import verdict
        from .robustness import Spec, Study, study
        plan = Study(Spec.read(None), plants, seed, "core", fmu_dir, controllers=contenders,
                     parameters={k: v for k, v in (parameters or {}).items() if k not in ("Plant", "Reference")},
                     run_timeout=run_timeout)
        runs = plants * len(contenders) * len(REFERENCES)
        study_summary = study(plan, out / "study", workers=jobs_count,
                              scheduler="none" if in_process(runs, jobs_count) else None,
                              figures=figures)
        with open(out / "study" / "samples.csv", newline="") as f:
            import csv
            study_rows = list(csv.DictReader(f))
        found = verdict.verdict(study_rows, [c.key for c in contenders], list(REFERENCES))
        verdict_lines = verdict.lines(found, [c.key for c in contenders], list(REFERENCES), labels,
                                      REFERENCE_LABELS, "study/figures/spec_curves.png" if figures else None)
    cycles = cycle_table(results)
    write_tables(t, out, sensed, labels, provenance, cycles)
    if tuned:
        (out / "held_out.json").write_text(json.dumps(held_out_table(results), indent=2, allow_nan=True))
    if figures:
        bar_charts(t, out, labels)
    report(t, results, out, time.perf_counter() - wall0, sensed, contenders, provenance, verdict_lines,
           plant_provenance, cycles, reference_files, figures)
    summary = {"verdict": study_summary["verdict"] if study_summary else None,
               "plants": plants, "plant": plant_provenance, "reference_files": reference_files or {},
               "controllers": {c.key: {"label": c.label, "description": c.description, "provenance": provenance[c.key]}
                               for c in contenders},
               "runs": len(results), "failed": [{"job": r["job"], "error": r["error"]} for r in results if r["error"]],
               "claims": [] if plant is not None else claims(split_tuned(t)[0])}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=True))
    return t, results
