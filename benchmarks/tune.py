"""Benchmark of the equal tuning (not a test): every registered controller tuned with the default settings (an
effort per dimension, 3 optimiser seeds, the same search and held-out plants), its wall time beside the target
(all four in <= 20 min on 2 cores), each seed's result on the search and the held-out plants, and whether the
seeds agree.

    python benchmarks/tune.py [--out out/tune] [--workers N] [--controllers pi,bs1,bs2,bs2of] [--budget-per-dim K]

Writes each controller's result into --out (what ``cosim compare --tuned`` reads); with ``--verdict N`` it then
runs the paired study of N plants (the default spec, seed 0: those of ``cosim compare``) with every controller at
its tuned values and at its published ones, and prints both verdicts.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmus.controller import CONTROLLERS  # noqa: E402
from hydrostudies.tune import BUDGET_PER_DIM, PLANTS, SEEDS, Tuning, tune  # noqa: E402

TARGET_SECONDS = 1200.0


def mm(x) -> str:
    return "infeasible" if x is None or x != x or x == float("inf") else f"{1e3 * x:.4g} mm"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=ROOT / "out" / "tune")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--controllers", default=",".join(CONTROLLERS))
    p.add_argument("--budget-per-dim", type=int, default=BUDGET_PER_DIM)
    p.add_argument("--verdict", type=int, default=64, help="plants of the paired studies after tuning (0: none)")
    args = p.parse_args()
    names = args.controllers.split(",")
    total, tuned = 0.0, {}
    print(f"Equal tuning: {args.budget_per_dim} evaluations per dimension and seed, {SEEDS} seeds, {PLANTS} search "
          f"plants x 2 references per candidate (racing), {PLANTS} held-out plants, 3 held-out references")
    for name in names:
        start = time.perf_counter()
        result = tune(Tuning(name, budget_per_dim=args.budget_per_dim), args.out, workers=args.workers)
        wall = time.perf_counter() - start
        total += wall
        tuned[result["fmu"]] = result["tuned"]
        saved = sum(s["runs_saved_by_racing"] for s in result["seeds"])
        print(f"  {CONTROLLERS[name].label:6} {result['dimension']:2d} dims, {wall:6.1f} s, {result['evaluations']} "
              f"evaluations ({saved} runs saved by racing); published {mm(result['objective_default'])}")
        for s in result["seeds"]:
            print(f"      seed {s['seed']}: search {mm(s['objective_search'])}, held out {mm(s['objective_held_out'])}"
                  f"; {s['generations']} generations ({'converged' if s['converged'] else 'budget'}), "
                  f"{s['local_steps']} local polls")
        held = result["checks"].get("held_out_plants", {})
        chosen = "the published values kept" if result["kept_published"] else f"chosen seed {result['chosen_seed']}"
        print(f"      {chosen}; spread on the search plants {mm(result['spread']['search'][0])}"
              f" to {mm(result['spread']['search'][1])}; held-out plants {mm(held.get('default', {}).get('objective'))}"
              f" -> {mm((held.get('tuned') or {}).get('objective'))}")
    print(f"all: {total:.1f} s (target <= {TARGET_SECONDS:.0f} s)")
    if args.verdict:
        import csv
        from hydrostudies import verdict
        from hydrostudies.robustness import Spec, Study, study
        from hydrostudies.scenarios import REFERENCE_LABELS, REFERENCES
        labels = {n: CONTROLLERS[n].label for n in names}
        for what, parameters in (("published", {}), ("tuned", tuned)):
            out = args.out / f"verdict-{what}"
            start = time.perf_counter()
            study(Study(Spec.read(None), args.verdict, 0, controllers=names, parameters=parameters), out,
                  figures=False, workers=args.workers)
            with open(out / "samples.csv", newline="") as f:
                found = verdict.verdict(list(csv.DictReader(f)), names, list(REFERENCES))
            print(f"The verdict with the {what} values ({args.verdict} plants, {time.perf_counter() - start:.0f} s; "
                  f"{out / 'report.md'}):")
            for line in verdict.lines(found, names, list(REFERENCES), labels, REFERENCE_LABELS):
                if line.startswith("* **"):
                    print("  " + line)


if __name__ == "__main__":
    main()
