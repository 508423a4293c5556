"""What a robustness study found, with every failure counted and every estimate given its interval.

:func:`summarise` reads the rows of samples.csv; :func:`report` writes report.md and its figures.

How failures are treated, everywhere (and stated in the report): a run that is not ``ok`` (it crashed, or it
ran to its end but lost tracking, oscillated or saturated; :mod:`hydrostudies.failures`) counts as worse than
every run that is ``ok``.  Its criteria are set to +inf before any quantile, rank or "who is best" is taken
(:func:`hydrostudies.statistics.censored`), so a median or a 95th percentile that falls among the failures is
shown as "failed", never as the value of a run that happened to survive.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np


from . import failures, statistics
from .verdict import failed as _failed, value as _value
from .criteria import WINDOWS
from .scenarios import REFERENCE_FACTORS, REFERENCE_LABELS

#: The criteria the tables show (SAT is a fraction).
SHOWN = ("APA", "MPA", "WPA", "SAT")
#: The criterion that ranks plants and parameters: the mean tracking error over the entire run.
RANKING = "entire_MPA"
#: Bins of a factor for its failure rates.
BINS = 5




def _quantiles(values: np.ndarray, seed: int) -> dict:
    """Censored median and p95 with their bootstrap intervals, and p5 (+inf: among the failures)."""
    out = {"p5": statistics.censored_quantile(values, 0.05)}
    cis = statistics.bootstrap_quantiles(values, (0.5, 0.95), seed=seed)
    for (name, q), ci in zip((("median", 0.5), ("p95", 0.95)), cis):
        out[name] = statistics.censored_quantile(values, q)
        out[f"{name}_ci"] = list(ci)
    return out


def _sobol_values(values: np.ndarray) -> np.ndarray:
    """MPA for the Sobol indices, which need a finite value per run: a failed run at the largest MPA of the runs."""
    finite = values[np.isfinite(values)]
    worst = float(finite.max()) if len(finite) else 1.0
    return np.where(np.isfinite(values), values, worst)


def summarise(study, rows: list[dict]) -> dict:
    """Per controller and reference: its failures by kind and their rate with its interval, the censored
    quantiles of each criterion with intervals, the rank correlation of its censored MPA with each factor with
    intervals, its failure rate along each factor, Sobol indices (``design = "sobol"``), the parameter that
    matters most, how often it is best, and its worst run with the command that reproduces it.

    Parameters
    ----------
    study : hydrostudies.robustness.Study
    rows : list of dict
        The rows of samples.csv (text, as csv.DictReader gives them), sorted by sample.

    Returns
    -------
    dict
    """
    names = study.spec.names
    by = {}
    for row in rows:
        by.setdefault((row["controller"], row["reference"]), []).append(row)
    out = {"study": study.identity(), "runs": len(rows), "plants": study.plants, "samples": study.samples,
           "treatment": "failed runs ranked worst (+inf) in every quantile, rank and comparison",
           "level": statistics.LEVEL, "failure": study.spec.failure.as_dict(), "provenance": study.provenance(),
           "controllers": {}, "worst": {}}
    out["plant"] = study.plant_provenance()
    if study.reference_files:
        out["reference_files"] = study.reference_files
    for c in study.controllers:
        entry = out["controllers"][c] = {}
        for ref in study.references:
            runs = sorted(by.get((c, ref), []), key=lambda r: int(r["sample"]))
            failed = np.array([_failed(r) for r in runs], dtype=bool)
            n, f = len(runs), int(failed.sum())
            kinds = {k: sum(r["status"] == k for r in runs) for k in failures.KINDS}
            seed = sum(map(ord, f"{c}/{ref}"))  # each cell's bootstrap its own, the same every time
            windows = {w: {k: _quantiles(statistics.censored([_value(r, f"{w}_{k}") for r in runs], failed), seed)
                           for k in SHOWN} for w in WINDOWS}
            ranking = statistics.censored([_value(r, RANKING) for r in runs], failed)
            factors = {name: np.array([_value(r, f"factor_{name}") for r in runs]) for name in names}
            cell = {"runs": n, "failures": f, "failure_rate": f / n if n else math.nan,
                    "failure_ci": list(statistics.clopper_pearson(f, n)), "failure_wilson": list(statistics.wilson(f, n)),
                    "kinds": kinds, "windows": windows,
                    "first_failure": next(({"sample": int(r["sample"]), "status": r["status"],
                                            "figure": _value(r, "figure"), "message": r["message"]}
                                           for r in runs if _failed(r)), None),
                    "spearman": {name: statistics.spearman(x, ranking) for name, x in factors.items()},
                    "failure_by_factor": {name: statistics.binned_rates(x, failed, BINS) for name, x in factors.items()
                                          if f > 0 and np.ptp(x) > 0}}
            if study.design == "sobol":
                design = [r for r in runs if int(r["sample"]) > 0]
                if len(design) == study.plants - 1:
                    values = statistics.censored([_value(r, RANKING) for r in design], [_failed(r) for r in design])
                    cell["sobol"] = statistics.sobol_indices(names, _sobol_values(values))
                    failing = np.isinf(values)
                    if 0 < failing.sum() < len(values):
                        cell["sobol_failure"] = statistics.sobol_indices(names, failing.astype(float))
            cell["matters_most"] = _matters_most(cell)
            entry[ref] = cell
        out["worst"][c] = _worst(study, c, by)
    out["best_fraction"] = _best_fractions(study, by)
    from .verdict import plain, verdict
    out["verdict"] = plain(verdict(rows, study.controllers, study.references, dict(study.spec.levels)))
    return out


def _matters_most(cell: dict) -> dict | None:
    """The factor that matters most to MPA: the largest total Sobol index (a Sobol design), else the largest
    |rank correlation| whose interval excludes 0; None where no factor is shown to matter."""
    if "sobol" in cell:
        finite = {n: v for n, v in cell["sobol"].items() if math.isfinite(v["ST"])}
        if finite:
            name = max(finite, key=lambda n: finite[n]["ST"])
            return {"name": name, "by": "ST", "value": finite[name]["ST"], "conf": finite[name]["ST_conf"]}
    shown = {n: s for n, s in cell["spearman"].items()
             if math.isfinite(s["rho"]) and (s["low"] > 0 or s["high"] < 0)}
    if not shown:
        return None
    name = max(shown, key=lambda n: abs(shown[n]["rho"]))
    s = shown[name]
    return {"name": name, "by": "rho", "value": s["rho"], "ci": [s["low"], s["high"]]}


def _best_fractions(study, by) -> dict:
    """controller -> reference -> window -> criterion -> fraction of samples where it is best (a failed run is
    never best; ties count for each)."""
    out = {c: {ref: {w: {} for w in WINDOWS} for ref in study.references} for c in study.controllers}
    for ref in study.references:
        tables = {c: {int(r["sample"]): r for r in by.get((c, ref), [])} for c in study.controllers}
        samples = sorted(set().union(*(t.keys() for t in tables.values())))
        for w in WINDOWS:
            for k in SHOWN:
                wins = {c: 0 for c in study.controllers}
                for s in samples:
                    scores = {}
                    for c in study.controllers:
                        row = tables[c].get(s)
                        value = _value(row, f"{w}_{k}") if row and not _failed(row) else math.inf
                        scores[c] = value if math.isfinite(value) else math.inf
                    best = min(scores.values())
                    if math.isfinite(best):
                        for c, v in scores.items():
                            wins[c] += v == best
                for c in study.controllers:
                    out[c][ref][w][k] = wins[c] / len(samples) if samples else math.nan
    return out


def _worst(study, controller: str, by) -> dict:
    """The controller's worst run: a crash (the first by sample), else the performance failure furthest beyond
    its threshold, else the largest entire-run MPA."""
    runs = [r for ref in study.references for r in by.get((controller, ref), [])]
    failed = [r for r in runs if _failed(r)]
    def severity(r):
        kind = failures.KINDS[r["status"]]
        if kind.crash:
            return (1, -int(r["sample"]))
        return (0, _value(r, "figure") / kind.limit(study.spec.failure))
    if failed:
        row = max(failed, key=severity)
    elif runs:
        row = max(runs, key=lambda r: _value(r, RANKING))
    else:
        return {}
    return {"failed": _failed(row), "status": row["status"], "figure": _value(row, "figure"),
            "message": row["message"], "APA": _value(row, "entire_APA"), "MPA": _value(row, RANKING),
            "sample": int(row["sample"]), "reference": row["reference"], "command": study.command(row)}


# -- the report -----------------------------------------------------------------------------------

def _mm(x: float) -> str:
    if x == math.inf:
        return "failed"
    return "—" if not math.isfinite(x) else f"{1e3 * x:.3g}"


def _percent(x: float) -> str:
    if x == math.inf:
        return "failed"
    return "—" if not math.isfinite(x) else f"{100 * x:.3g}"


def _interval(ci, f=_mm) -> str:
    return f"[{f(ci[0])}, {f(ci[1])}]"


def _figure_of(kind: str, value: float) -> str:
    k = failures.KINDS[kind]
    if k.unit == "m":
        return f"{k.figure} {_mm(value)} mm"
    if k.unit == "m/s":
        return f"{k.figure} {_mm(value)} mm/s"
    return f"{k.figure} {_percent(value)} %"


def _matters(m: dict | None) -> str:
    if m is None:
        return "none shown (no interval excludes 0)"
    if m["by"] == "ST":
        return f"`{m['name']}` (total Sobol index {m['value']:.2f} ± {m['conf']:.2f})"
    return f"`{m['name']}` (ρ {m['value']:+.2f} [{m['ci'][0]:+.2f}, {m['ci'][1]:+.2f}])"


def _factor_row(f, spec) -> str:
    if f.distribution == "bernoulli":
        return f"| sensor models (`sensors`, `noise_seed` = sample + 1) | on with probability {f.p:g} | off |"
    if f.name.startswith("reference."):
        what, nominal = REFERENCE_FACTORS[f.name.split(".", 1)[1]], "1"
    else:
        start, unit = next((start, unit) for name, start, unit in spec.starts if name == f.name)
        what, nominal = f"`{f.name}`", f"{start:g} {unit}".rstrip()
    shape = f"{f.distribution} [{f.low:g}, {f.high:g}]" + (f", mode {f.mode:g}" if f.mode is not None else "")
    return f"| {what} | {shape} | {nominal} |"


def first_screen(study, summary: dict) -> list[str]:
    """The report's first screen: per controller and reference, the failure rate with its interval, MPA's median
    and 95th percentile with theirs (failures counted), and the parameter that matters most.

    Returns
    -------
    list of str
        Markdown lines.
    """
    level = f"{100 * summary['level']:g} %"
    c = summary["failure"]
    lines = [f"# Robustness: {', '.join(study.label(n) for n in study.controllers)} on {study.plants} plants",
             "",
             f"A run **fails** when it loses control: it crashes (an FMU's error, a diverged law, the end of the "
             f"stroke, a foreign binary's crash or hang), runs away (the error beyond {1e3 * c['divergence']:g} mm), "
             f"sustains an oscillation (a limit cycle of at least {1e6 * c['oscillation']:g} µm peak to peak) or "
             f"saturates (the spool at its limit for more than {100 * c['saturation']:g} % of the run).  Accuracy is "
             "not a failure: how many plants meet a spec is in the spec curves.  "
             "**Failed runs count as worst** in every figure below: "
             f"a median or p95 that falls among them reads \"failed\".  Intervals are {level}: Clopper–Pearson "
             "on the failure rates, percentile bootstrap on the quantiles.", "",
             f"| controller | reference | failed [{level}] | MPA median [{level}] (mm) | MPA p95 [{level}] (mm) "
             "| matters most to MPA |", "|---|---|---|---|---|---|"]
    for name in study.controllers:
        for ref in study.references:
            cell = summary["controllers"][name][ref]
            q = cell["windows"]["entire"]["MPA"]
            lines.append(f"| {study.label(name)} | {REFERENCE_LABELS.get(ref, ref)} | "
                         f"{cell['failures']}/{cell['runs']} = {_percent(cell['failure_rate'])} % "
                         f"{_interval(cell['failure_ci'], _percent)} % | {_mm(q['median'])} {_interval(q['median_ci'])} "
                         f"| {_mm(q['p95'])} {_interval(q['p95_ci'])} | {_matters(cell['matters_most'])} |")
    return lines


def reference_lines(files: dict, study: bool = True) -> list[str]:
    """The report's table of the references read from files: file, sha256, points, length, peak velocity and
    acceleration of the spline the Reference interpolates them by.

    Parameters
    ----------
    study : bool
        A robustness study's (whose amplitude factor scales the positions), not a comparison's.

    Returns
    -------
    list of str
        Markdown lines (none without such a reference).
    """
    if not files:
        return []
    lines = ["", "## The references from files", "",
             "| reference | file | sha256 | points | length | peak velocity | peak acceleration |",
             "|---|---|---|---:|---:|---:|---:|"]
    for name, f in files.items():
        lines.append(f"| {name} | {f['file']} | {f['sha256'][:12]} | {f['points']} | {f['length']:g} s | "
                     f"{1e3 * f['peak_velocity']:.4g} mm/s | {1e3 * f['peak_acceleration']:.4g} mm/s2 |")
    lines += ["", "Each is the quintic spline through its points, at rest at both ends (docs/studies.md, \"A duty "
                  "cycle from a file\")" + ("; the amplitude factor scales its positions." if study else ".")]
    return lines


def provenance_lines(contenders, provenance: dict) -> list[str]:
    """The report's table of what ran as each controller: a foreign FMU's file, sha256, FMI version,
    generationTool and model; a registered controller's FMU or core.

    Returns
    -------
    list of str
        Markdown lines.
    """
    lines = ["## The controllers", "",
             "| controller | what it is | FMU | sha256 | FMI | generated by | model |", "|---|---|---|---|---|---|---|"]
    for c in contenders:
        p = provenance[c.key]
        lines.append(f"| {c.label} | {c.description} | {p.get('file', p.get('engine', p.get('source', '')))} | "
                     f"{p.get('sha256', '')[:12]} | {p.get('fmi_version', '')} | {p.get('generation_tool', '')} | "
                     f"{p.get('model', c.fmu)} |")
    late = [c.label for c in contenders if c.foreign and not c.command_discrete]
    if late:
        lines += ["", f"{', '.join(late)} declare{'s' if len(late) == 1 else ''} i_v continuous, not discrete: the "
                  "master's Gauss-Seidel scheme passes a continuous output on at the next step, so its command reaches "
                  "the Plant one sample later than a held (discrete) one would."]
    return lines


def plant_lines(provenance: dict) -> list[str]:
    """The report's section on what ran as the plant: ours (its FMU or the core), or a foreign FMU's file, sha256,
    FMI version, generationTool, model, renamed ports and the inputs held at their start values.

    Returns
    -------
    list of str
        Markdown lines.
    """
    lines = ["", "## The plant", ""]
    if not provenance.get("foreign"):
        where = provenance.get("file", provenance.get("engine", ""))
        digest = f", sha256 {provenance['sha256'][:12]}" if provenance.get("sha256") else ""
        return lines + [f"Our Plant (`fmus/plant`, the realistic plant of section 5.1): {where}{digest}."]
    lines += ["| FMU | sha256 | FMI | generated by | model |", "|---|---|---|---|---|",
              f"| {provenance['file']} | {provenance['sha256'][:12]} | {provenance['fmi_version']} | "
              f"{provenance['generation_tool']} | {provenance['model']} |", ""]
    ports = provenance.get("ports") or {}
    if ports:
        lines.append("Its ports renamed: " + ", ".join(f"{k} → {v['name']}" + (f" (× {v['scale']:g})"
                                                                               if v["scale"] != 1.0 else "")
                                                       for k, v in ports.items()) + ".")
    if provenance.get("held_at_start"):
        lines.append("Its inputs the loop does not drive, held at their start values: "
                     + ", ".join(provenance["held_at_start"]) + ".")
    if not provenance.get("saturation_measured"):
        lines.append("It gives no spool position x_v with a parameter x_v_max, so SAT is not measured (—) and no "
                     "run of it counts as saturated.")
    return lines


def report(study, rows: list[dict], summary: dict, out: Path, draw: bool = True) -> Path:
    """report.md of the study, with its figures in ``out/figures`` (``draw=False``: the tables alone).

    Returns
    -------
    pathlib.Path
    """
    from . import verdict
    paths = figures(study, rows, summary, out / "figures") if draw else []
    controllers, refs = list(study.controllers), list(study.references)
    label = lambda r: REFERENCE_LABELS.get(r, r)  # noqa: E731
    design = (f"a Latin hypercube (seed {study.seed})" if study.design == "lhs" else
              f"Saltelli's design for Sobol indices (base {study.samples}, seed {study.seed})")
    labels = {c: study.label(c) for c in controllers}
    found = verdict.verdict(rows, controllers, refs, dict(study.spec.levels))
    if draw:
        verdict.figure(found, controllers, refs, labels, REFERENCE_LABELS, out / "figures" / "spec_curves.png")
    screen = first_screen(study, summary)
    lines = screen[:2] + verdict.lines(found, controllers, refs, labels, REFERENCE_LABELS,
                                       "figures/spec_curves.png" if draw else None) + \
        ["## Failure rates and MPA by controller", ""] + screen[2:]
    lines += ["", "## What this study is, and what it is not", "",
              f"Every controller ran on {', '.join(label(r) for r in refs)} ({study.t_end:g} s at "
              f"{1e3 * study.step_size:g} ms, engine {study.engine}) on each of {study.plants} plants: sample 0 the "
              + ("nominal one (Table 1, the realistic plant of section 5.1)" if study.plant is None else
                 f"nominal one (the start values of {study.plant.name})")
              + f", then {design} over the factors below.  "
              "The controllers keep their design model (the uncertain model of section 5.1) and their gains, not "
              "retuned per plant: this measures each design as it stands.", "",
              "| what varies | distribution (a factor on the nominal value) | nominal |", "|---|---|---|"]
    lines += [_factor_row(f, study.spec) for f in study.spec.factors]
    lines += ["", "Every controller ran on the same plants (common random numbers): each sample's plant, sensors and "
              "references are drawn once and given to every controller, so the rows of samples.csv pair plant by "
              "plant.", ""]
    lines += provenance_lines(study.contenders, summary["provenance"])
    lines += plant_lines(summary["plant"])
    lines += reference_lines(summary.get("reference_files") or {})
    lines += ["", f"{summary['runs']} runs in {summary.get('wall_time', math.nan):.1f} s"
              + (f" ({summary['resumed_samples']} samples resumed from an earlier run)"
                 if summary.get("resumed_samples") else "") + ".", "",
              "## Failures by kind", "",
              "| controller | reference | " + " | ".join(f"`{k}`" for k in failures.KINDS) + " | Wilson interval |",
              "|---|---|" + "---|" * (len(failures.KINDS) + 1)]
    for c in controllers:
        for r in refs:
            cell = summary["controllers"][c][r]
            lines.append(f"| {study.label(c)} | {label(r)} | " +
                         " | ".join(str(cell["kinds"][k]) for k in failures.KINDS) +
                         f" | {_interval(cell['failure_wilson'], _percent)} % |")
    lines += ["", "First failures:", ""]
    for c in controllers:
        for r in refs:
            first = summary["controllers"][c][r]["first_failure"]
            if first:
                kind = failures.KINDS[first["status"]]
                what = first["message"][:160] if kind.crash else _figure_of(first["status"], first["figure"])
                lines.append(f"* {study.label(c)}, {label(r)}, sample {first['sample']}: `{first['status']}`, "
                             f"{what}")
    for w in WINDOWS:
        lines += ["", f"## Criteria, {w} window (mm; SAT in %), failures counted: median [{100 * summary['level']:g} %], "
                  "p95 [its interval]", "", "| controller | reference | " + " | ".join(SHOWN) + " |",
                  "|---|---|" + "---|" * len(SHOWN)]
        for c in controllers:
            for r in refs:
                cells = []
                for k in SHOWN:
                    q = summary["controllers"][c][r]["windows"][w][k]
                    f = _percent if k == "SAT" else _mm
                    cells.append(f"{f(q['median'])} {_interval(q['median_ci'], f)}; {f(q['p95'])} "
                                 f"{_interval(q['p95_ci'], f)}")
                lines.append(f"| {study.label(c)} | {label(r)} | " + " | ".join(cells) + " |")
    lines += ["", "## Who is best (share of the plants, entire run; a failed run is never best; ties count for each)",
              "", "| controller | reference | " + " | ".join(SHOWN) + " |", "|---|---|" + "---|" * len(SHOWN)]
    for c in controllers:
        for r in refs:
            fr = summary["best_fraction"][c][r]["entire"]
            lines.append(f"| {study.label(c)} | {label(r)} | " +
                         " | ".join(f"{100 * fr[k]:.0f} %" for k in SHOWN) + " |")
    lines += ["", "## What causes what", "",
              f"Spearman's rank correlation of MPA (entire run, failures ranked worst) with each factor, with its "
              f"{100 * summary['level']:g} % Fisher-z interval; none below {statistics.MIN_SAMPLES} runs.  A rank "
              "correlation looks at one factor at a time"
              + (" and misses interactions: the Sobol indices below do not." if study.design == "sobol" else
                 "; for interactions run `--design sobol`.") + "  The three largest:", "",
              "| controller | reference | rank correlations |", "|---|---|---|"]
    for c in controllers:
        for r in refs:
            rho = {n: s for n, s in summary["controllers"][c][r]["spearman"].items() if math.isfinite(s["rho"])}
            top = sorted(rho, key=lambda n: -abs(rho[n]["rho"]))[:3]
            text = ", ".join(f"`{n}` {rho[n]['rho']:+.2f} [{rho[n]['low']:+.2f}, {rho[n]['high']:+.2f}]" for n in top)
            lines.append(f"| {study.label(c)} | {label(r)} | {text or 'too few runs'} |")
    if study.design == "sobol":
        lines += ["", "Sobol indices of MPA (entire run; a failed run at the largest MPA of its cell), first order S1 "
                  "and total ST, ± SALib's 95 % bootstrap half-width, the three largest ST; and the total indices of "
                  "the failure itself (0 or 1):", "", "| controller | reference | S1 of MPA | ST of MPA | ST of failing |",
                  "|---|---|---|---|---|"]

        def top(indices, key):
            if not indices:
                return []
            return sorted((n for n in indices if math.isfinite(indices[n][key])), key=lambda n: -indices[n][key])[:3]

        for c in controllers:
            for r in refs:
                cell = summary["controllers"][c][r]
                s, sf = cell.get("sobol"), cell.get("sobol_failure")
                names_ = top(s, "ST")
                mpa_s1 = ", ".join(f"`{n}` {s[n]['S1']:.2f} ± {s[n]['S1_conf']:.2f}" for n in names_)
                mpa_st = ", ".join(f"`{n}` {s[n]['ST']:.2f} ± {s[n]['ST_conf']:.2f}" for n in names_)
                fail_st = ", ".join(f"`{n}` {sf[n]['ST']:.2f} ± {sf[n]['ST_conf']:.2f}" for n in top(sf, "ST"))
                none = "all failed" if cell["failures"] == cell["runs"] else "constant"
                lines.append(f"| {study.label(c)} | {label(r)} | {mpa_s1 or none} | {mpa_st or none} | "
                             f"{fail_st or ('none failed' if cell['failures'] == 0 else none)} |")
    lines += ["", "Failure rate along the factors: `figures/failure_by_factor.png` (bins of equal count, "
              "Clopper–Pearson intervals).", "", "## Worst runs", "",
              "Each controller's worst run (its first crash, else the failure furthest beyond its threshold, else its "
              "largest MPA) and the command that reproduces "
              "it (`cosim run` prints APA and MPA of the entire run):", ""]
    for c in controllers:
        worst = summary["worst"].get(c)
        if not worst:
            continue
        if worst["failed"] and failures.KINDS[worst["status"]].crash:
            what = f"`{worst['status']}`: {worst['message'][:160]}"
        elif worst["failed"]:
            what = (f"`{worst['status']}` ({_figure_of(worst['status'], worst['figure'])}); APA {_mm(worst['APA'])} "
                    f"mm, MPA {_mm(worst['MPA'])} mm")
        else:
            what = f"ok; APA {_mm(worst['APA'])} mm, MPA {_mm(worst['MPA'])} mm"
        lines += [f"* {study.label(c)}, sample {worst['sample']}, {label(worst['reference'])}: {what}", "",
                  "  ```sh", f"  {worst['command']}", "  ```", ""]
    if paths:
        lines += ["## Figures", ""]
        lines += [f"![{p.stem}](figures/{p.name})" for p in paths]
        lines.append("")
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def figures(study, rows: list[dict], summary: dict, out: Path) -> list[Path]:
    """The ECDF of MPA (failures counted), the failure rates by kind with intervals, the failure rate along the
    most telling factors, and the sensitivity (rank correlations with intervals, or Sobol indices).

    Returns
    -------
    list of pathlib.Path
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    controllers, refs = list(study.controllers), list(study.references)
    labels = [study.label(c) for c in controllers]
    label = lambda r: REFERENCE_LABELS.get(r, r)  # noqa: E731
    runs = lambda c, ref: [r for r in rows if r["controller"] == c and r["reference"] == ref]  # noqa: E731
    paths = []

    # the ECDF of MPA over every run: a curve that stops below 1 has its failures above it
    fig, axes = plt.subplots(1, len(refs), figsize=(5.2 * len(refs), 3.6), squeeze=False)
    for i, ref in enumerate(refs):
        ax = axes[0][i]
        for c in controllers:
            cell = runs(c, ref)
            x = np.sort(statistics.censored([_value(r, RANKING) for r in cell], [_failed(r) for r in cell]))
            finite = x[np.isfinite(x) & (x > 0)]
            if len(finite):
                ax.step(1e3 * finite, np.arange(1, len(finite) + 1) / len(x), where="post",
                        label=f"{study.label(c)} ({len(x) - len(finite)} failed)")
        if ax.get_lines():
            ax.set_xscale("log")
            ax.legend(fontsize=8)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("MPA of the entire run [mm]")
        ax.set_ylabel("share of the plants")
        ax.set_title(f"{label(ref)}: ECDF, failures counted")
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    paths.append(out / "mpa_ecdf.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # failure rates by kind, with the interval of the total
    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    width = 0.8 / len(refs)
    colours = plt.get_cmap("tab10")
    for i, ref in enumerate(refs):
        x = np.arange(len(controllers)) + i * width
        bottom = np.zeros(len(controllers))
        for j, kind in enumerate(failures.KINDS):
            share = np.array([100 * summary["controllers"][c][ref]["kinds"][kind] /
                              max(summary["controllers"][c][ref]["runs"], 1) for c in controllers])
            ax.bar(x, share, width, bottom=bottom, color=colours(j), label=kind if i == 0 else None,
                   hatch="//" if i else None, edgecolor="white")
            bottom += share
        cis = np.array([summary["controllers"][c][ref]["failure_ci"] for c in controllers], dtype=float) * 100
        ax.errorbar(x, bottom, yerr=[np.maximum(bottom - cis[:, 0], 0), np.maximum(cis[:, 1] - bottom, 0)],
                    fmt="none", ecolor="k", capsize=3, lw=0.8)
    ax.set_xticks(np.arange(len(controllers)) + width * (len(refs) - 1) / 2, labels)
    ax.set_ylabel("failed runs [%]")
    ax.set_title(f"Failure rate by kind ({' / '.join(label(r) for r in refs)}, 95 % interval)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    paths.append(out / "failure_rate.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # the failure rate along the factors where some controller's rate varies most
    spread = {}
    for c in controllers:
        for ref in refs:
            for name, bins in summary["controllers"][c][ref]["failure_by_factor"].items():
                rates = [b["rate"] for b in bins if math.isfinite(b["rate"])]
                if rates:
                    spread[name] = max(spread.get(name, 0.0), max(rates) - min(rates))
    shown = sorted(spread, key=lambda n: -spread[n])[:4]
    fig, axes = plt.subplots(1, max(len(shown), 1), figsize=(3.6 * max(len(shown), 1), 3.2), squeeze=False)
    for j, name in enumerate(shown):
        ax = axes[0][j]
        for c in controllers:
            for ref in refs:
                bins = summary["controllers"][c][ref]["failure_by_factor"].get(name)
                if not bins:
                    continue
                mid = np.array([(b["low"] + b["high"]) / 2 for b in bins])
                rate = np.array([100 * b["rate"] for b in bins])
                ci = np.array([b["ci"] for b in bins], dtype=float) * 100
                ax.errorbar(mid, rate, yerr=[np.maximum(rate - ci[:, 0], 0), np.maximum(ci[:, 1] - rate, 0)],
                            marker="o", ms=3, capsize=2, lw=0.8, label=f"{study.label(c)}, {label(ref)}")
        ax.set_xlabel(f"factor on {name}")
        ax.set_ylabel("failed runs [%]")
        ax.grid(True, alpha=0.3)
    if not shown:
        axes[0][0].text(0.5, 0.5, "no failures to relate", ha="center", va="center", transform=axes[0][0].transAxes)
        axes[0][0].set_axis_off()
        fig.tight_layout()
    else:
        handles, names_ = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, names_, loc="lower center", ncol=4, fontsize=7, frameon=False)
        fig.tight_layout(rect=(0, 0.1 + 0.02 * len(handles) / 4, 1, 1))
    paths.append(out / "failure_by_factor.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # the sensitivity of MPA to each factor
    names = study.spec.names
    fig, axes = plt.subplots(1, len(controllers), figsize=(3.6 * len(controllers), 0.3 * len(names) + 1.6),
                             squeeze=False, sharey=True)
    for j, c in enumerate(controllers):
        ax = axes[0][j]
        for i, ref in enumerate(refs):
            cell = summary["controllers"][c][ref]
            y = np.arange(len(names)) + i * width
            if "sobol" in cell:
                value = np.array([cell["sobol"][n]["ST"] for n in names])
                err = np.array([cell["sobol"][n]["ST_conf"] for n in names])
                ax.barh(y, np.nan_to_num(value), width, xerr=np.nan_to_num(err), label=label(ref))
                ax.set_xlabel("total Sobol index of MPA")
            else:
                s = [cell["spearman"][n] for n in names]
                rho = np.array([v["rho"] for v in s])
                low, high = np.array([v["low"] for v in s]), np.array([v["high"] for v in s])
                ax.barh(y, np.nan_to_num(rho), width, label=label(ref),
                        xerr=[np.nan_to_num(rho - low), np.nan_to_num(high - rho)])
                ax.set_xlim(-1, 1)
                ax.set_xlabel("Spearman ρ of MPA")
        ax.set_yticks(np.arange(len(names)) + width * (len(refs) - 1) / 2, names)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_title(study.label(c))
        ax.grid(True, axis="x", alpha=0.3)
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "sensitivity.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
