"""How the tracking error of the sampled controllers depends on the sample period.

    python benchmarks/sample_period.py [--controllers bs1,bs2] [--periods 1e-4,5e-4,1e-3,2e-3]

Runs each controller's FMU on the realistic plant for both default
references with communication step = sample period, and prints the RMS and
maximum tracking errors; the shortest period stands in for the continuous
controller.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import build_fmus  # noqa: E402
from cosim.participant import CoSimulationError  # noqa: E402
from hydrostudies.scenarios import Scenario, summary  # noqa: E402


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controllers", default="bs1,bs2")
    parser.add_argument("--periods", default="1e-4,5e-4,1e-3,2e-3")
    args = parser.parse_args(argv)
    fmu_dir = build_fmus.build(ROOT / "build", quiet=True)["native"]
    print(f"{'controller':10} {'T_s [ms]':>8} | {'sine RMS [mm]':>13} {'sine max [mm]':>13} | "
          f"{'step RMS [mm]':>13} {'step max [mm]':>13}")
    for controller in args.controllers.split(","):
        for period in (float(p) for p in args.periods.split(",")):
            cells = []
            for reference in ("sine", "step"):
                try:
                    r = summary(Scenario(controller, reference, step_size=period, fmu_dir=fmu_dir).run())
                    cells.append(f"{1e3 * r['rms_error']:13.4f} {1e3 * r['max_error']:13.4f}")
                except CoSimulationError as err:
                    cells.append(f"{'failed: ' + err.fmu:>27}")
            print(f"{controller:10} {1e3 * period:8.2f} | {cells[0]} | {cells[1]}")


if __name__ == "__main__":
    main()
