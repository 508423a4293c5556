"""What was tried for the paper's claims that `cosim compare` does not reproduce.

    python benchmarks/claims.py

The paper reports BS1 alike to PI on MPA and WPA, and BS1 reaching the 5 mm spool limit.
This runs BS1 on the default references in variants that could explain the difference
(no adaptation, higher backstepping gains, the proportional valve of the design model) and
prints MPA, the largest spool opening and the fraction of the run at the limit, next to PI.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import build_fmus  # noqa: E402
from cosim.participant import CoSimulationError  # noqa: E402
from hydrostudies.criteria import mpa, sat  # noqa: E402
from hydrostudies.scenarios import Scenario, spool_limit  # noqa: E402

NO_ADAPTATION = {f"Gamma{j}": 0.0 for j in range(1, 5)} | {"gamma": 0.0}
VARIANTS = [
    ("PI", "pi", {}),
    ("BS1", "bs1", {}),
    ("BS1 without adaptation", "bs1", {"BS1": NO_ADAPTATION}),
    ("BS1 with L1 = L2 = L3 = 360 /s", "bs1", {"BS1": {"L1": 360.0, "L2": 360.0, "L3": 360.0}}),
    ("BS1 with L1 = L2 = L3 = 720 /s", "bs1", {"BS1": {"L1": 720.0, "L2": 720.0, "L3": 720.0}}),
    ("BS1 on the plant with a proportional valve", "bs1", {"Plant": {"valve": 0}}),
]


def main() -> None:
    fmu_dir = build_fmus.build(ROOT / "build", quiet=True)["native"]
    print("| variant | reference | MPA [mm] | max spool opening [mm] | SAT |")
    print("|---|---|---|---|---|")
    for label, controller, parameters in VARIANTS:
        for reference in ("sine", "step"):
            try:
                r = Scenario(controller, reference, fmu_dir=fmu_dir, parameters=parameters).run()
            except CoSimulationError as err:
                print(f"| {label} | {reference} | diverged at t = {err.time:.3g} s | | |")
                continue
            e = r["y_r"] - r["y"]
            limit = spool_limit(r)
            print(f"| {label} | {reference} | {1e3 * mpa(r.time, e):.3f} | {1e3 * np.max(np.abs(r['x_v'])):.3f} | "
                  f"{sat(r.time, r['x_v'], limit):.3f} |")


if __name__ == "__main__":
    main()
