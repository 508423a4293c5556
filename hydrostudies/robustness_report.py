"""What a robustness study found: its summary (distributions, failures, who wins, sensitivity), figures, report.

:func:`summarise` reads the rows of samples.csv; :func:`report` writes report.md and its figures.
"""
from __future__ import annotations

import math
import shlex
from pathlib import Path

import numpy as np

from fmus.controller import CONTROLLERS
from fmus.plant import PLANT

from .compare import WINDOWS
from .scenarios import DEFAULT_FMU_DIR, REFERENCE_LABELS, T_END

#: The criteria the distributions, the box plots and the "who wins" table show (SAT is a fraction).
SHOWN = ("APA", "MPA", "WPA", "SAT")
#: The criterion that ranks plants and parameters: the mean tracking error over the entire run.
RANKING = "entire_MPA"


def _value(row: dict, key: str) -> float:
    text = row.get(key, "")
    return float(text) if text not in ("", None) else math.nan


def _quantiles(x: np.ndarray) -> dict:
    if len(x) == 0:
        return {"median": math.nan, "p5": math.nan, "p95": math.nan, "worst": math.nan}
    p5, median, p95 = np.percentile(x, [5, 50, 95])
    return {"median": float(median), "p5": float(p5), "p95": float(p95), "worst": float(np.max(x))}


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    from scipy.stats import spearmanr
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    return float(spearmanr(x, y).statistic)


def summarise(study, rows: list[dict]) -> dict:
    """Per controller and reference: quantiles and worst of each criterion, failure rate, how often it is
    best, the Spearman rank correlation of its MPA with each factor, and its worst sample.

    Parameters
    ----------
    study : hydrostudies.robustness.Study
    rows : list of dict
        The rows of samples.csv (text, as csv.DictReader gives them).

    Returns
    -------
    dict
    """
    names = study.spec.names
    by = {}
    for row in rows:
        by.setdefault((row["controller"], row["reference"]), []).append(row)
    out = {"study": study.identity(), "runs": len(rows), "samples": study.samples, "controllers": {},
           "sensitivity": {}, "worst": {}}
    for c in study.controllers:
        entry = out["controllers"][c] = {}
        for ref in study.references:
            runs = by.get((c, ref), [])
            ok = [r for r in runs if r["status"] == "ok"]
            failed = [r for r in runs if r["status"] != "ok"]
            entry[ref] = {"runs": len(runs), "failures": len(failed),
                          "failure_rate": len(failed) / len(runs) if runs else math.nan,
                          "first_failure": ({"sample": int(failed[0]["sample"]), "message": failed[0]["message"]}
                                            if failed else None),
                          "windows": {w: {k: _quantiles(np.array([_value(r, f"{w}_{k}") for r in ok]))
                                          for k in SHOWN} for w in WINDOWS}}
            ranking = np.array([_value(r, RANKING) for r in ok])
            out["sensitivity"].setdefault(c, {})[ref] = {
                n: _spearman(np.array([_value(r, f"factor_{n}") for r in ok]), ranking) for n in names}
        out["worst"][c] = _worst(study, c, by)
    out["best_fraction"] = _best_fractions(study, by)
    return out


def _best_fractions(study, by) -> dict:
    """controller -> reference -> window -> criterion -> fraction of samples where it is best (ties count for all)."""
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
                        scores[c] = _value(row, f"{w}_{k}") if row and row["status"] == "ok" else math.inf
                    best = min(scores.values())
                    if math.isfinite(best):
                        for c, v in scores.items():
                            wins[c] += v == best
                for c in study.controllers:
                    out[c][ref][w][k] = wins[c] / len(samples) if samples else math.nan
    return out


def _worst(study, controller: str, by) -> dict:
    """The controller's worst run: its first failure, else its largest entire-window MPA; with the command."""
    runs = [r for ref in study.references for r in by.get((controller, ref), [])]
    failed = [r for r in runs if r["status"] != "ok"]
    if failed:
        row = min(failed, key=lambda r: int(r["sample"]))
        what = {"failed": True, "message": row["message"]}
    elif runs:
        row = max(runs, key=lambda r: _value(r, RANKING))
        what = {"failed": False, RANKING: _value(row, RANKING)}
    else:
        return {}
    sample = int(row["sample"])
    values = {n: PLANT.variable(n).start * _value(row, f"factor_{n}") for n in study.spec.names}
    argv = ["cosim", "run", "--controller", controller, "--reference", row["reference"]]
    if study.t_end != T_END:
        argv += ["--t-end", repr(study.t_end)]
    if study.engine == "core":
        argv += ["--engine", "core"]
    elif Path(study.fmu_dir) != DEFAULT_FMU_DIR:
        argv += ["--fmu-dir", str(study.fmu_dir)]
    for n, v in values.items():
        argv += ["--set", f"Plant.{n}={v!r}"]
    return dict(what, sample=sample, reference=row["reference"], command=" ".join(shlex.quote(a) for a in argv))


# -- the report -----------------------------------------------------------------------------------

def _mm(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{1e3 * x:.3f}"


def figures(study, rows: list[dict], summary: dict, out: Path) -> list[Path]:
    """Box plots of APA, MPA and WPA; failure rates; the sensitivity ranking; MPA against the most influential
    factor.

    Returns
    -------
    list of pathlib.Path
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    controllers, refs = list(study.controllers), list(study.references)
    labels = [CONTROLLERS[c].label for c in controllers]
    ok = lambda c, ref: [r for r in rows if r["controller"] == c and r["reference"] == ref and r["status"] == "ok"]  # noqa: E731
    paths = []

    fig, axes = plt.subplots(len(refs), 3, figsize=(11, 3.2 * len(refs)), squeeze=False)
    for i, ref in enumerate(refs):
        for j, k in enumerate(("APA", "MPA", "WPA")):
            data = [[1e3 * _value(r, f"entire_{k}") for r in ok(c, ref)] for c in controllers]
            ax = axes[i][j]
            ax.boxplot([d if d else [math.nan] for d in data], showfliers=True)
            ax.set_xticks(range(1, len(labels) + 1), labels)
            ax.set_yscale("log")
            ax.set_title(f"{k}, {REFERENCE_LABELS.get(ref, ref)}")
            ax.set_ylabel("mm")
            ax.grid(True, alpha=0.3)
    fig.suptitle(f"Criteria over the entire run, {study.samples} plants")
    fig.tight_layout()
    paths.append(out / "criteria_boxplots.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 3.2))
    width = 0.8 / len(refs)
    for i, ref in enumerate(refs):
        rates = [100 * summary["controllers"][c][ref]["failure_rate"] for c in controllers]
        ax.bar(np.arange(len(controllers)) + i * width, rates, width, label=REFERENCE_LABELS.get(ref, ref))
    ax.set_xticks(np.arange(len(controllers)) + width * (len(refs) - 1) / 2, labels)
    ax.set_ylabel("failed runs [%]")
    ax.set_title("Failure rate")
    ax.legend()
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    paths.append(out / "failure_rate.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    names = study.spec.names
    fig, axes = plt.subplots(1, len(controllers), figsize=(3.6 * len(controllers), 0.28 * len(names) + 1.5),
                             squeeze=False, sharey=True)
    for j, c in enumerate(controllers):
        ax = axes[0][j]
        for i, ref in enumerate(refs):
            rho = [summary["sensitivity"][c][ref][n] for n in names]
            ax.barh(np.arange(len(names)) + i * width, rho, width, label=REFERENCE_LABELS.get(ref, ref))
        ax.set_yticks(np.arange(len(names)) + width * (len(refs) - 1) / 2, names)
        ax.axvline(0, color="k", lw=0.6)
        ax.set_xlim(-1, 1)
        ax.set_title(f"{CONTROLLERS[c].label}: Spearman rho of MPA")
        ax.grid(True, axis="x", alpha=0.3)
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "sensitivity.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(len(refs), len(controllers), figsize=(3.6 * len(controllers), 3.0 * len(refs)),
                             squeeze=False)
    for i, ref in enumerate(refs):
        for j, c in enumerate(controllers):
            ax = axes[i][j]
            rho = summary["sensitivity"][c][ref]
            finite = {n: abs(v) for n, v in rho.items() if math.isfinite(v)}
            if finite:
                top = max(finite, key=finite.get)
                runs = ok(c, ref)
                ax.scatter([_value(r, f"factor_{top}") for r in runs], [1e3 * _value(r, RANKING) for r in runs], s=6)
                ax.set_xlabel(f"factor on {top} (rho = {rho[top]:+.2f})")
            ax.set_ylabel("MPA [mm]")
            ax.set_title(f"{CONTROLLERS[c].label}, {REFERENCE_LABELS.get(ref, ref)}")
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    paths.append(out / "most_influential.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def report(study, rows: list[dict], summary: dict, out: Path) -> Path:
    """report.md of the study, with its figures in ``out/figures``.

    Returns
    -------
    pathlib.Path
    """
    paths = figures(study, rows, summary, out / "figures")
    controllers, refs = list(study.controllers), list(study.references)
    lines = [f"# Robustness: {', '.join(CONTROLLERS[c].label for c in controllers)} on {study.samples} plants", "",
             "## What this study shows, and what it does not", "",
             f"Every controller ran on both references ({', '.join(REFERENCE_LABELS.get(r, r) for r in refs)}, "
             f"{study.t_end:g} s at {1e3 * study.step_size:g} ms) on each of {study.samples} plants.  Sample 0 is "
             f"the nominal plant (Table 1 with the realistic model of section 5.1); the others are a Latin "
             f"hypercube (seed {study.seed}) over the factors below.  The controllers keep their design model "
             "(the uncertain model of section 5.1) and their gains: they are **not retuned per plant**, so this "
             "measures the robustness of each design as it stands, not of the method.  Failures (an FMU's error, "
             "an adaptive law that diverged, the piston at the end of its stroke) are outcomes and count "
             "against the controller.  The study does not vary the valve's dynamics (ω_v, D), the spool limit, "
             "the sensors (ideal) or the references, and its sensitivity figures are rank correlations, "
             "one parameter at a time, not a variance decomposition.", "",
             "| parameter | distribution of the factor on its nominal value | nominal |", "|---|---|---|"]
    for f in study.spec.factors:
        v = PLANT.variable(f.name)
        shape = f"{f.distribution} [{f.low:g}, {f.high:g}]" + (f", mode {f.mode:g}" if f.mode is not None else "")
        lines.append(f"| `{f.name}` | {shape} | {v.start:g} {v.unit} |")
    lines += ["", f"{summary['runs']} runs in {summary.get('wall_time', math.nan):.1f} s"
              + (f" ({summary['resumed_samples']} samples resumed from an earlier run)"
                 if summary.get("resumed_samples") else "") + ".", "",
              "## Failures", "", "| controller | " + " | ".join(REFERENCE_LABELS.get(r, r) for r in refs) +
              " | first failure |", "|---|" + "---|" * (len(refs) + 1)]
    for c in controllers:
        cells = [f"{100 * summary['controllers'][c][r]['failure_rate']:.1f} % "
                 f"({summary['controllers'][c][r]['failures']})" for r in refs]
        firsts = [summary["controllers"][c][r]["first_failure"] for r in refs]
        first = min((f for f in firsts if f), key=lambda f: f["sample"], default=None)
        note = f"sample {first['sample']}: {first['message'][:140]}" if first else "—"
        lines.append(f"| {CONTROLLERS[c].label} | " + " | ".join(cells) + f" | {note} |")
    for w in WINDOWS:
        lines += ["", f"## Criteria, {w} window (mm; SAT in %): median [p5, p95], worst", "",
                  "| controller | reference | " + " | ".join(SHOWN) + " |", "|---|---|" + "---|" * len(SHOWN)]
        for c in controllers:
            for r in refs:
                cells = []
                for k in SHOWN:
                    q = summary["controllers"][c][r]["windows"][w][k]
                    f = (lambda x: "—" if not math.isfinite(x) else f"{100 * x:.1f}") if k == "SAT" else _mm
                    cells.append(f"{f(q['median'])} [{f(q['p5'])}, {f(q['p95'])}], {f(q['worst'])}")
                lines.append(f"| {CONTROLLERS[c].label} | {REFERENCE_LABELS.get(r, r)} | " + " | ".join(cells) + " |")
    lines += ["", "## Who is best (fraction of the plants, entire window; ties count for each)", "",
              "| controller | reference | " + " | ".join(SHOWN) + " |", "|---|---|" + "---|" * len(SHOWN)]
    for c in controllers:
        for r in refs:
            fr = summary["best_fraction"][c][r]["entire"]
            lines.append(f"| {CONTROLLERS[c].label} | {REFERENCE_LABELS.get(r, r)} | " +
                         " | ".join(f"{100 * fr[k]:.0f} %" for k in SHOWN) + " |")
    lines += ["", "## Which parameter hurts", "",
              "Spearman rank correlation of each run's MPA (entire window) with each factor; positive: a larger "
              "value of the parameter makes the tracking worse.  The three largest in magnitude:", "",
              "| controller | reference | ranking |", "|---|---|---|"]
    for c in controllers:
        for r in refs:
            rho = {n: v for n, v in summary["sensitivity"][c][r].items() if math.isfinite(v)}
            top = sorted(rho, key=lambda n: -abs(rho[n]))[:3]
            lines.append(f"| {CONTROLLERS[c].label} | {REFERENCE_LABELS.get(r, r)} | "
                         + ", ".join(f"`{n}` {rho[n]:+.2f}" for n in top) + " |")
    lines += ["", "## Worst plants", "", "Each controller's worst run (its first failure, else its largest MPA) "
              "and the command that reproduces it:", ""]
    for c in controllers:
        worst = summary["worst"].get(c)
        if not worst:
            continue
        what = (f"fails: {worst['message'][:160]}" if worst["failed"]
                else f"MPA {_mm(worst[RANKING])} mm")
        lines += [f"* {CONTROLLERS[c].label}, sample {worst['sample']}, {REFERENCE_LABELS.get(worst['reference'])}: "
                  f"{what}", "", "  ```sh", f"  {worst['command']}", "  ```", ""]
    lines += ["## Figures", ""]
    lines += [f"![{p.stem}](figures/{p.name})" for p in paths]
    lines.append("")
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
