"""How far other FMI tools' runs of the servo loops are from this master's (the README's table).

    python -m hydrostudies.agreement [--t-end S] [--fmu-dir DIR]

libcosim and FMPy's SSP runner both couple the Jacobi way, so each is
compared with this master's ``"jacobi"`` scheme; the Gauss-Seidel columns
show what the scheme itself changes.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from cosim.peers import run_fmpy_ssp, run_libcosim
from fmus.controller import CONTROLLERS

from .scenarios import Scenario


def agreement(fmu_dir: Path, t_end: float = 5.0) -> list[dict]:
    """For each controller and reference: max relative differences of y, p_L and i_v.

    Rows hold the largest over the three signals of max|a - b| / max|a| for
    libcosim and fmpy.ssp against our master's Jacobi run (fmpy.ssp also on a
    step of 2^-9 s for the step reference, where its clock is exact and its
    zero start is right), and of our Gauss-Seidel against our Jacobi run (and
    of y alone: "gauss-seidel, y").  libcosim runs the sine only: it ignores
    Enumeration variables (libcosim issue #246), so it cannot choose the
    point-to-point shape.

    Returns
    -------
    list of dict
    """
    def worst(a, b, signals):
        return max(float(np.max(np.abs(a[s][1:len(b[s])] - b[s][1:])) / np.max(np.abs(a[s]))) for s in signals)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for controller, entry in CONTROLLERS.items():
            signals = ["Plant.y", "Plant.p_L", f"{entry.fmu}.i_v"]
            for reference in ("sine", "step"):
                row = {"controller": controller, "reference": reference}
                # the binary step for the step reference only: its connected signals all start at 0, as
                # fmpy's connectors do (and BS2 does not hold the sine at 2 ms with a sample of delay)
                for label, h in (("", 1e-3), (" binary", 2.0 ** -9))[:2 if reference == "step" else 1]:
                    scenario = Scenario(controller, reference, t_end=t_end, step_size=h, scheme="jacobi",
                                        fmu_dir=fmu_dir)
                    ssp = scenario.write_ssp(Path(tmp) / f"{controller}_{reference}_{len(label)}.ssp")
                    ours = scenario.run()
                    recorded = {s: ours[s] for s in signals}
                    if not label:
                        if reference == "sine":
                            row["libcosim"] = worst(recorded, run_libcosim(ssp, t_end, h, signals), signals)
                        gs = Scenario(controller, reference, t_end=t_end, fmu_dir=fmu_dir).run()
                        row["gauss-seidel"] = worst(recorded, {s: gs[s] for s in signals}, signals)
                        row["gauss-seidel, y"] = worst(recorded, {s: gs[s] for s in signals}, signals[:1])
                    row["fmpy.ssp" + label] = worst(recorded, run_fmpy_ssp(ssp, t_end, h, signals), signals)
                rows.append(row)
    return rows


def main(argv=None) -> int:
    """Print the agreement table.

    Returns
    -------
    int
    """
    parser = argparse.ArgumentParser(prog="python -m hydrostudies.agreement",
                                     description=agreement.__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=5.0)
    parser.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus-native")
    args = parser.parse_args(argv)
    rows = agreement(args.fmu_dir, args.t_end)
    columns = ["libcosim", "fmpy.ssp", "fmpy.ssp binary", "gauss-seidel", "gauss-seidel, y"]
    print("| controller | reference | " + " | ".join(columns) + " |")
    print("|---|---|" + "---|" * len(columns))
    for row in rows:
        print(f"| {row['controller']} | {row['reference']} | " + " | ".join(f"{row[c]:.1e}" if c in row else "" for c in columns) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
