"""The verdict of a study: which controller is best, plant by plant, and how sure that is.

Every controller of a study runs on the same plants (common random numbers), so two controllers are compared
**paired**, plant by plant, never through their marginal figures:

* :func:`paired`: on each reference, the share of plants where A beats B (the lower MPA, or APA after and with
  the start-up), with its 95 % Wilson interval, and the median paired ratio A / B with its percentile-bootstrap
  interval.  A run that failed (lost control: :mod:`hydrostudies.failures`) is beaten by every run that did not; two failed runs tie,
  and a tie counts half;
* :func:`best`: a controller is best on a reference where it beats every other on more than half the plants;
  *sure* where every one of those shares has its interval above one half;
* :func:`spec_curve`: accuracy is a spec, not a failure: the share of plants that meet APA <= a (or MPA <= m),
  as a function of the level, each with its Wilson interval.  A failed run meets no spec.  The table gives
  three levels (and a study's own, ``[spec]`` in its spec file), with the ranking at each level and the levels
  where the ranking changes.

APA counts the start-up or not.  The sine starts at full speed (157 mm/s at 0.5 Hz and 50 mm) from a plant at
rest: every controller needs some tens of milliseconds to accelerate the load, an error that depends on where
the reference was chosen to start (a sine started at its turning point would have none), not on how well the
controller tracks.  So the headline APA is that after the first :data:`STARTUP` s (``settled_APA``: half a period
of the sine; on the point-to-point reference it removes nothing, its first move starts at 1 s), and the APA of
the entire run, start-up included, is reported beside it.
"""
from __future__ import annotations

import math

import numpy as np

from . import statistics

#: Seconds of start-up that the headline APA leaves out (see the module).
STARTUP = 1.0
#: The criteria of the verdict: column of samples.csv -> name in the report.
CRITERIA = {"entire_MPA": "MPA", "settled_APA": "APA after start-up", "entire_APA": "APA with start-up"}
#: The pairs' headline criteria, in order.
PAIRED = ("entire_MPA", "settled_APA", "entire_APA")
#: The spec table's levels [m].
LEVELS = {"entire_MPA": (0.1e-3, 0.5e-3, 1e-3), "settled_APA": (1e-3, 2e-3, 5e-3), "entire_APA": (1e-3, 2e-3, 5e-3)}
#: The spec curves' grid [m]: 1 µm to 50 mm.
GRID = np.geomspace(1e-6, 5e-2, 200)


def value(row: dict, key: str) -> float:
    """A number of a row of samples.csv (text), NaN where it is empty (a crashed run's criteria).

    Returns
    -------
    float
    """
    text = row.get(key, "")
    return float(text) if text not in ("", None) else math.nan


def failed(row: dict) -> bool:
    """Whether a row of samples.csv lost control (any status but ok).

    Returns
    -------
    bool
    """
    return row["status"] != "ok"


def by_plant(rows) -> dict:
    """(controller, reference) -> sample -> row.

    Returns
    -------
    dict
    """
    out: dict = {}
    for r in rows:
        out.setdefault((r["controller"], r["reference"]), {})[int(r["sample"])] = r
    return out


def paired(table: dict, a: str, b: str, reference: str, column: str, seed: int = 0) -> dict:
    """A against B on ``reference``, plant by plant, on the criterion ``column`` (see the module).

    Returns
    -------
    dict
        ``plants``, ``wins`` (ties counted half), ``share`` with ``ci``; ``ratio`` (the median of A / B over the
        plants where neither failed) with ``ratio_ci`` and ``ratio_plants``; ``both_failed``.
    """
    rows_a, rows_b = table.get((a, reference), {}), table.get((b, reference), {})
    samples = sorted(set(rows_a) & set(rows_b))
    xa = statistics.censored([value(rows_a[k], column) for k in samples], [failed(rows_a[k]) for k in samples])
    xb = statistics.censored([value(rows_b[k], column) for k in samples], [failed(rows_b[k]) for k in samples])
    n = len(samples)
    wins = float(np.sum(xa < xb) + 0.5 * np.sum(xa == xb))
    ok = np.isfinite(xa) & np.isfinite(xb) & (xb > 0)
    ratios = xa[ok] / xb[ok]
    median = float(np.median(ratios)) if ratios.size else math.nan
    ratio_ci = statistics.bootstrap_quantile(ratios, 0.5, seed=seed) if ratios.size >= 2 else (math.nan, math.nan)
    return {"plants": n, "wins": wins, "share": wins / n if n else math.nan,
            "ci": list(statistics.wilson(wins, n)) if n else [math.nan, math.nan], "ratio": median,
            "ratio_ci": list(ratio_ci), "ratio_plants": int(ratios.size),
            "both_failed": int(np.sum(np.isinf(xa) & np.isinf(xb)))}


def spec_curve(table: dict, controller: str, reference: str, column: str, levels) -> list[dict]:
    """The share of plants that meet ``column`` <= each level (a failed run meets none), with its interval.

    Returns
    -------
    list of dict
        ``level``, ``met``, ``plants``, ``share``, ``ci``.
    """
    rows = list(table.get((controller, reference), {}).values())
    x = statistics.censored([value(r, column) for r in rows], [failed(r) for r in rows])
    n = len(x)
    out = []
    for level in levels:
        met = int(np.sum(x <= level))
        out.append({"level": float(level), "met": met, "plants": n, "share": met / n if n else math.nan,
                    "ci": list(statistics.wilson(met, n)) if n else [math.nan, math.nan]})
    return out


def ranking(shares: dict) -> tuple:
    """Controllers from the largest share to the smallest, those of equal shares grouped (a tie).

    Returns
    -------
    tuple of tuple of str
    """
    groups: dict = {}
    for c, share in shares.items():
        groups.setdefault(round(share, 12), []).append(c)
    return tuple(tuple(groups[k]) for k in sorted(groups, reverse=True))


def ranking_text(order, name) -> str:
    """``BS2OF > BS1 = BS2 > PI``.

    Returns
    -------
    str
    """
    return " > ".join(" = ".join(name(c) for c in group) for group in order)


def best(pairs: dict, controllers, reference: str, column: str) -> dict:
    """Which controller beats every other on most plants, and whether every such share's interval is above 1/2.

    Returns
    -------
    dict
        ``best`` (None where none does), ``sure``, ``worst_share`` (its smallest share against another) with its
        ``against`` and ``ci``.
    """
    for c in controllers:
        others = [o for o in controllers if o != c]
        if not others:
            return {"best": c, "sure": False, "worst_share": math.nan, "against": None, "ci": [math.nan, math.nan]}
        shares = {o: pairs[(reference, column, c, o)] for o in others}
        weakest = min(others, key=lambda o: shares[o]["share"])
        if shares[weakest]["share"] > 0.5:
            return {"best": c, "sure": all(s["ci"][0] > 0.5 for s in shares.values()),
                    "worst_share": shares[weakest]["share"], "against": weakest, "ci": shares[weakest]["ci"]}
    return {"best": None, "sure": False, "worst_share": math.nan, "against": None, "ci": [math.nan, math.nan]}


def verdict(rows, controllers, references, spec_levels=None, seed: int = 0) -> dict:
    """The verdict of a study's rows (see the module).

    Parameters
    ----------
    spec_levels : dict, optional
        A study's own spec, column -> level [m], added to the table's levels.

    Returns
    -------
    dict
        ``pairs`` {(reference, column, A, B): paired}, ``best`` {(reference, column): best}, ``spec``
        {(reference, column): {controller: [share at each level]}}, ``levels`` {column: levels},
        ``curves`` {(reference, column, controller): shares on :data:`GRID`}, ``rankings`` {(reference, column):
        [the ranking at each level, ties grouped]}, ``changes``
        {(reference, column): [levels where the ranking changes]}, ``failures`` {(controller, reference):
        {kind: count}}.
    """
    controllers, references = list(controllers), list(references)
    table = by_plant(rows)
    out = {"pairs": {}, "best": {}, "spec": {}, "levels": {}, "curves": {}, "changes": {}, "rankings": {},
           "failures": {}}
    for ref in references:
        for column in PAIRED:
            for a in controllers:
                for b in controllers:
                    if a != b:
                        out["pairs"][(ref, column, a, b)] = paired(table, a, b, ref, column, seed)
            out["best"][(ref, column)] = best(out["pairs"], controllers, ref, column)
        for column in CRITERIA:
            levels = sorted(set(LEVELS[column]) | ({(spec_levels or {})[column]} if column in (spec_levels or {})
                                                   else set()))
            out["levels"][column] = levels
            out["spec"][(ref, column)] = {c: spec_curve(table, c, ref, column, levels) for c in controllers}
            out["rankings"][(ref, column)] = [ranking({c: out["spec"][(ref, column)][c][k]["share"]
                                                       for c in controllers}) for k in range(len(levels))]
            curves = {c: [p["share"] for p in spec_curve(table, c, ref, column, GRID)] for c in controllers}
            for c in controllers:
                out["curves"][(ref, column, c)] = curves[c]
            order = [ranking({c: curves[c][k] for c in controllers}) for k in range(len(GRID))]
            out["changes"][(ref, column)] = [float(GRID[k]) for k in range(1, len(GRID)) if order[k] != order[k - 1]]
        for c in controllers:
            kinds: dict = {}
            for r in table.get((c, ref), {}).values():
                if failed(r):
                    kinds[r["status"]] = kinds.get(r["status"], 0) + 1
            out["failures"][(c, ref)] = kinds
    return out


def plain(v: dict) -> dict:
    """The verdict with its tuple keys as text ("sine/entire_MPA/bs2of/pi"): for summary.json.

    Returns
    -------
    dict
    """
    return {name: {"/".join(map(str, key)): value for key, value in part.items()} for name, part in v.items()}


def _pct(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{100 * x:.0f}"


def _mm(x: float) -> str:
    return f"{1e3 * x:g}"


def lines(v: dict, controllers, references, labels: dict, reference_labels: dict,
          figure: str | None = "figures/spec_curves.png") -> list[str]:
    """The verdict as the first screen of a report: who is best and how sure, the paired shares, the failures by
    kind, the spec table, and ``figure``, the path of its curves from the report (None: not drawn).

    Returns
    -------
    list of str
        Markdown lines.
    """
    controllers, references = list(controllers), list(references)
    name = lambda c: labels.get(c, c)  # noqa: E731
    plants = max((p["plants"] for p in v["pairs"].values()), default=0) if v["pairs"] else \
        max((s[0]["plants"] for spec in v["spec"].values() for s in spec.values()), default=0)
    out = ["## The verdict", "",
           f"Every controller on the same {plants} plants, plant by plant (paired).  A failed run is a loss of "
           "control and loses to any run that kept it; accuracy is a spec, in the table below.  Intervals are "
           "95 %: Wilson on the shares, percentile bootstrap on the median ratios.", ""]
    for ref in references:
        for column in PAIRED:
            b = v["best"][(ref, column)]
            what = CRITERIA[column]
            if b["best"] is None:
                out.append(f"* **{reference_labels.get(ref, ref)}, {what}**: no controller beats every other on "
                           "most plants.")
                continue
            if b["against"] is None:
                out.append(f"* **{reference_labels.get(ref, ref)}, {what}**: {name(b['best'])} alone.")
                continue
            sure = ("sure at 95 %: every such share's interval lies above one half" if b["sure"] else
                    "not sure: the interval of at least one share reaches one half")
            out.append(f"* **{reference_labels.get(ref, ref)}, {what}: {name(b['best'])} is best**: it beats every "
                       f"other controller plant by plant, the closest {name(b['against'])} on "
                       f"{_pct(b['worst_share'])} % of the plants [{_pct(b['ci'][0])}, {_pct(b['ci'][1])}]; {sure}.")
    if len(controllers) > 1:
        out += ["", "Plant by plant, row against column: the share of plants where the row beats the column "
                "[95 %], and the median paired ratio row / column [95 %] over the plants where neither failed.", ""]
        for ref in references:
            for column in PAIRED:
                out += [f"**{reference_labels.get(ref, ref)}, {CRITERIA[column]}**", "",
                        "| | " + " | ".join(name(c) for c in controllers) + " |",
                        "|---|" + "---|" * len(controllers)]
                for a in controllers:
                    cells = []
                    for b in controllers:
                        if a == b:
                            cells.append("")
                            continue
                        p = v["pairs"][(ref, column, a, b)]
                        ratio = (f"; ×{p['ratio']:.2g} [{p['ratio_ci'][0]:.2g}, {p['ratio_ci'][1]:.2g}]"
                                 if math.isfinite(p["ratio"]) and math.isfinite(p["ratio_ci"][0]) else "")
                        cells.append(f"{_pct(p['share'])} % [{_pct(p['ci'][0])}, {_pct(p['ci'][1])}]{ratio}")
                    out.append(f"| {name(a)} | " + " | ".join(cells) + " |")
                out.append("")
    out += ["Failures (losses of control) by kind:", "",
            "| controller | " + " | ".join(reference_labels.get(r, r) for r in references) + " |",
            "|---|" + "---|" * len(references)]
    for c in controllers:
        cells = []
        for ref in references:
            kinds = v["failures"][(c, ref)]
            cells.append(", ".join(f"{n} `{k}`" for k, n in sorted(kinds.items())) or "none")
        out.append(f"| {name(c)} | " + " | ".join(cells) + " |")
    out += ["", "### Spec curves", "",
            "The share of plants that meet a spec (a failed run meets none) [95 %], at three levels and the study's "
            "own; the ranking at each level; the levels where the ranking changes." +
            (f"  The curves: {figure}." if figure else ""), ""]
    for column, what in CRITERIA.items():
        levels = v["levels"][column]
        out += [f"**{what} <= level**", "",
                "| controller | reference | " + " | ".join(f"{_mm(x)} mm" for x in levels) + " |",
                "|---|---|" + "---|" * len(levels)]
        for ref in references:
            for c in controllers:
                cells = [f"{_pct(p['share'])} % [{_pct(p['ci'][0])}, {_pct(p['ci'][1])}]"
                         for p in v["spec"][(ref, column)][c]]
                out.append(f"| {name(c)} | {reference_labels.get(ref, ref)} | " + " | ".join(cells) + " |")
        out.append("")
        for ref in references:
            ranks = "; ".join(f"{_mm(x)} mm: {ranking_text(r, name)}" for x, r in zip(levels, v["rankings"][(ref, column)]))
            changes = v["changes"][(ref, column)]
            where = (", ".join(f"{1e3 * x:.3g}" for x in changes[:8]) + " mm"
                     + (f" and {len(changes) - 8} more" if len(changes) > 8 else "")) if changes else "no level"
            out.append(f"* {reference_labels.get(ref, ref)}: {ranks}.  The ranking changes at {where}.")
        out.append("")
    return out


def figure(v: dict, controllers, references, labels: dict, reference_labels: dict, path) -> None:
    """figures/spec_curves.png: for each criterion and reference, each controller's share meeting the level."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pathlib import Path
    columns = list(CRITERIA)
    fig, axes = plt.subplots(len(references), len(columns), figsize=(4.2 * len(columns), 3.2 * len(references)),
                             squeeze=False)
    for i, ref in enumerate(references):
        for j, column in enumerate(columns):
            ax = axes[i][j]
            for c in controllers:
                ax.step(1e3 * GRID, 100 * np.array(v["curves"][(ref, column, c)]), where="post",
                        label=labels.get(c, c))
            for level in v["levels"][column]:
                ax.axvline(1e3 * level, color="0.8", lw=0.6, zorder=0)
            ax.set_xscale("log")
            ax.set(xlabel=f"{CRITERIA[column]} level [mm]", ylabel="plants that meet it [%]",
                   title=f"{reference_labels.get(ref, ref)}: {CRITERIA[column]}", ylim=(-2, 102))
            ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.1, top=0.93, wspace=0.3, hspace=0.45)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
