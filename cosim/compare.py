"""The controller comparison of section 5.2: runs, criteria, tables, figures and a report.

``cosim compare`` runs PI, BS1 and BS2 against the realistic plant for the
sinusoidal and the point-to-point reference, each also with the supply
pressure halved (for RI), in parallel processes; computes APA, MPA, WPA and
SAT over the entire run (t_s = 0) and the steady state (t_s = 10 s), RI and
CI; and writes metrics.json / .csv / .md, bar charts like figures 11-13,
tracking/error/input figures like figures 5-10, and report.md, which ends
with the paper's claims, each marked reproduced or not.
"""
from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import metrics
from . import recording as rec_io
from .master import CoSimulationError
from .scenarios import DEFAULT_FMU_DIR, Scenario, spool_limit

CONTROLLERS = ("pi", "bs1", "bs2")
REFERENCES = ("sine", "step")
WINDOWS = {"entire": 0.0, "steady": 10.0}
CRITERIA = ("APA", "MPA", "WPA", "SAT", "RI", "CI")
LABELS = {"pi": "PI", "bs1": "BS1", "bs2": "BS2", "sine": "sinusoidal", "step": "point-to-point"}
#: Bonchis et al. halve the supply pressure for RI.
REDUCED_SUPPLY = 0.5
#: Two criterion values are "alike" when their ratio lies within [1/ALIKE, ALIKE].
ALIKE = 1.5


@dataclass(frozen=True)
class Job:
    controller: str
    reference: str
    reduced: bool
    out_dir: str
    fmu_dir: str

    @property
    def label(self) -> str:
        return f"{self.controller}_{self.reference}" + ("_reduced_supply" if self.reduced else "")


def run_job(job: Job) -> dict:
    """Run one closed loop, write its recording (and figures), return its criteria per window."""
    from .plots import plot_run
    parameters = {}
    scenario = Scenario(job.controller, job.reference, fmu_dir=Path(job.fmu_dir))
    if job.reduced:
        supply = float(scenario.slaves()[-1].defaults()["p_s"])
        parameters = {"Plant": {"p_s": REDUCED_SUPPLY * supply}}
        scenario = Scenario(job.controller, job.reference, fmu_dir=Path(job.fmu_dir), parameters=parameters)
    runs = Path(job.out_dir) / "runs"
    result = {"job": job.label, "controller": job.controller, "reference": job.reference, "reduced": job.reduced,
              "error": None}
    try:
        recording = scenario.run()
    except CoSimulationError as err:
        result["error"] = str(err)
        if err.recording is not None:
            rec_io.write(err.recording, runs / f"{job.label}.csv", scenario.describe(), error=str(err))
        return result
    rec_io.write(recording, runs / f"{job.label}.csv", scenario.describe())
    if not job.reduced:
        plot_run(recording, Path(job.out_dir) / "figures", job.label)
    t, e, x_v = recording.time, recording["y_r"] - recording["y"], recording["x_v"]
    limit = spool_limit(recording)
    result["windows"] = {name: {"APA": metrics.apa(t, e, t_s), "MPA": metrics.mpa(t, e, t_s),
                                "WPA": metrics.wpa(t, e, t_s), "SAT": metrics.sat(t, x_v, limit, t_s)}
                         for name, t_s in WINDOWS.items()}
    result["wall_time"] = recording.metadata["wall_time"]
    return result


def table(results: list[dict]) -> dict:
    """controller -> reference -> window -> criterion -> value (NaN where a run failed)."""
    by = {(r["controller"], r["reference"], r["reduced"]): r for r in results}
    out = {}
    for c in CONTROLLERS:
        for ref in REFERENCES:
            nominal, reduced = by.get((c, ref, False)), by.get((c, ref, True))
            for w in WINDOWS:
                values = dict(nominal["windows"][w]) if nominal and not nominal["error"] else \
                    {k: math.nan for k in ("APA", "MPA", "WPA", "SAT")}
                if reduced and not reduced["error"] and values["MPA"] > 0:
                    values["RI"] = metrics.ri(values["MPA"], reduced["windows"][w]["MPA"])
                else:
                    values["RI"] = math.nan
                out.setdefault(c, {}).setdefault(ref, {})[w] = values
    for ref in REFERENCES:
        for w in WINDOWS:
            pi = out["pi"][ref][w]
            for c in CONTROLLERS:
                v = out[c][ref][w]
                finite = all(math.isfinite(x[k]) for x in (v, pi) for k in ("APA", "MPA", "WPA", "RI"))
                v["CI"] = metrics.ci(v, pi) if finite else math.nan
    return out


def claims(t: dict) -> list[dict]:
    """The paper's claims (section 5.2), each with its verdict and the numbers behind it."""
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


def write_tables(t: dict, out: Path) -> None:
    (out / "metrics.json").write_text(json.dumps({"units": metrics.UNITS, "windows": WINDOWS, "values": t},
                                                 indent=2, allow_nan=True))
    rows = ["controller,reference,window,criterion,value,unit"]
    for c, refs in t.items():
        for ref, ws in refs.items():
            for w, vs in ws.items():
                for k in CRITERIA:
                    rows.append(f"{c},{ref},{w},{k},{vs[k]:.10g},{metrics.UNITS[k]}")
    (out / "metrics.csv").write_text("\n".join(rows) + "\n")
    (out / "metrics.md").write_text(markdown_table(t))


def markdown_table(t: dict) -> str:
    lines = ["| controller | reference | window | APA [mm] | MPA [mm] | WPA [mm] | SAT | RI | CI |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in CONTROLLERS:
        for ref in REFERENCES:
            for w in WINDOWS:
                v = t[c][ref][w]
                lines.append(f"| {LABELS[c]} | {LABELS[ref]} | {w} | {1e3 * v['APA']:.4g} | {1e3 * v['MPA']:.4g} | "
                             f"{1e3 * v['WPA']:.4g} | {v['SAT']:.3g} | {v['RI']:.3g} | {v['CI']:.3g} |")
    return "\n".join(lines) + "\n"


def bar_charts(t: dict, out: Path) -> list[Path]:
    """Figures 11-13: per criterion, four bars per controller."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    cases = [(ref, w) for ref in REFERENCES for w in WINDOWS]
    for k, title in (("APA", "absolute"), ("MPA", "mean"), ("WPA", "weighted")):
        fig, ax = plt.subplots(figsize=(7, 3.4))
        width = 0.2
        for i, (ref, w) in enumerate(cases):
            heights = [1e3 * t[c][ref][w][k] for c in CONTROLLERS]
            ax.bar(np.arange(len(CONTROLLERS)) + (i - 1.5) * width, heights, width,
                   label=f"{LABELS[ref]}, {'entire' if w == 'entire' else 'steady state'}")
        ax.set_xticks(range(len(CONTROLLERS)), [LABELS[c] for c in CONTROLLERS])
        ax.set(ylabel=f"{k} [mm]", title=f"{k}: {title} positioning accuracy")
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"{k.lower()}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def report(t: dict, results: list[dict], out: Path, wall: float) -> Path:
    failed = [r for r in results if r["error"]]
    lines = ["# Controller comparison", "",
             "PI, BS1 (adaptive backstepping without valve dynamics) and BS2 (with valve dynamics) on the "
             "realistic plant (LuGre friction, two compressible chambers with leakage, second-order valve with "
             "the 5 mm spool limit), 20 s per run at a 1 ms sample period.  References: a sine of 50 mm at "
             "0.5 Hz and a point-to-point move between 0 and +-50 mm.  Windows: the entire run (t_s = 0) and "
             "the steady state (t_s = 10 s).  RI: relative change of MPA with the supply pressure halved.  "
             "CI: mean of APA, MPA, WPA and 1 + RI relative to the PI's.  Definitions: docs/criteria.md.", "",
             "The comparison is only as fair as the tuning: the PI gains come from the documented tuning on the "
             "design model with the uncertain parameters (docs/pi_tuning.md); BS1 and BS2 use the paper's gains "
             "L and the adaptation gains of docs/derivation.md, on the same uncertain model.", "",
             "## Criteria", "", markdown_table(t), "## Figures 11 to 13", ""]
    lines += [f"![{k}]({k.lower()}.png)" for k in ("APA", "MPA", "WPA")]
    lines += ["", "## Figures 5 to 10: tracking, tracking error and valve input", ""]
    for c in CONTROLLERS:
        for ref in REFERENCES:
            label = f"{c}_{ref}"
            lines.append(f"### {LABELS[c]}, {LABELS[ref]} reference")
            lines += [f"![{label} {kind}](figures/{label}_{kind}.png)" for kind in ("tracking", "error", "input")]
            lines.append("")
    lines += ["## The paper's claims", ""]
    verdicts = claims(t)
    for item in verdicts:
        lines.append(f"* **{'reproduced' if item['reproduced'] else 'not reproduced'}**: {item['claim']}. "
                     f"{item['evidence']}.")
    lines.append("")
    if not all(item["reproduced"] for item in verdicts):
        lines += ["What was tried for the claims not reproduced, and why they may differ: the section "
                  "\"The paper's claims\" of docs/criteria.md (`python benchmarks/claims.py` reruns it).", ""]
    if failed:
        lines += ["## Runs that failed", ""] + [f"* {r['job']}: {r['error']}" for r in failed] + [""]
    lines.append(f"{len(results)} runs, {wall:.1f} s wall time in all; recordings in runs/.")
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def compare(out: Path, jobs: int | None = None, fmu_dir: Path = DEFAULT_FMU_DIR, progress=None) -> tuple[dict, list]:
    """Run every job (in ``jobs`` processes), write everything; return (table, results)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    work = [Job(c, ref, reduced, str(out), str(fmu_dir)) for c in CONTROLLERS for ref in REFERENCES
            for reduced in (False, True)]
    for stem in ("PI", "BS1", "BS2", "Plant", "Reference"):
        if not (Path(fmu_dir) / f"{stem}.fmu").exists():
            raise FileNotFoundError(f"{Path(fmu_dir) / (stem + '.fmu')} not found (build the FMUs with: "
                                    "python build_fmus.py)")
    wall0 = time.perf_counter()
    jobs = jobs or multiprocessing.cpu_count()
    results = []
    if jobs == 1:
        for i, job in enumerate(work, 1):
            results.append(run_job(job))
            if progress:
                progress(i, len(work))
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(run_job, job) for job in work]
            for i, future in enumerate(as_completed(futures), 1):
                results.append(future.result())
                if progress:
                    progress(i, len(work))
    results.sort(key=lambda r: r["job"])
    t = table(results)
    write_tables(t, out)
    bar_charts(t, out)
    report(t, results, out, time.perf_counter() - wall0)
    return t, results
