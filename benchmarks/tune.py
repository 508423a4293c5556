"""Benchmark of the equal-budget tuning (not a test): every registered controller tuned with the same optimiser,
budget and plants, its wall time beside the target of issue 20 (all four with --budget 200 --plants 8 in
<= 10 min on 2 cores, about 12,800 runs), and where the time goes.

    python benchmarks/tune.py [--budget 200] [--plants 8] [--out out/tune] [--workers N]

Writes each controller's result into --out (what ``cosim compare --tuned`` reads).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmus.controller import CONTROLLERS  # noqa: E402
from hydrostudies.tune import Tuning, tune  # noqa: E402

TARGET_SECONDS = 600.0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--budget", type=int, default=200)
    p.add_argument("--plants", type=int, default=8)
    p.add_argument("--out", type=Path, default=ROOT / "out" / "tune")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--controllers", default=",".join(CONTROLLERS))
    args = p.parse_args()
    names = args.controllers.split(",")
    total, runs = 0.0, 0
    print(f"Equal-budget tuning: budget {args.budget}, {args.plants} plants x 2 references per candidate, "
          "then the held-out plants and references")
    for name in names:
        start = time.perf_counter()
        result = tune(Tuning(name, budget=args.budget, plants=args.plants), args.out, workers=args.workers)
        wall = time.perf_counter() - start
        n = result["evaluations"] * 2 * max(args.plants, 1) + 2 * (2 * args.plants + 3)
        total, runs = total + wall, runs + n
        held = result["checks"].get("held_out_plants", {})
        text = lambda x: "infeasible" if x is None or x != x or x == float("inf") else f"{1e3 * x:.4g} mm"  # noqa: E731
        print(f"  {CONTROLLERS[name].label:6} {wall:6.1f} s, {n} runs: objective {text(result['objective_default'])} "
              f"-> {text(result['objective_tuned'])}; held-out plants {text(held.get('default', {}).get('objective'))} "
              f"-> {text(held.get('tuned', {}).get('objective'))}")
    print(f"all: {total:.1f} s for {runs} runs, {runs / total:.1f} runs/s (target <= {TARGET_SECONDS:.0f} s)")


if __name__ == "__main__":
    main()
