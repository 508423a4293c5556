"""BS2OF's targets of issue 21, measured (not a test): MPA and APA of the physical position over the entire run on
plants that differ from its design where a real servo does, beside BS1 and BS2, and on held-out plants and
references.

    python benchmarks/bs2of_targets.py [--controllers bs1,bs2,bs2of] [--params FILE ...] [--set BS2OF.x=v ...]

Runs on the compiled core in this process (20 s at 1 ms, Gauss-Seidel), as ``cosim run --engine core`` does.
"""
from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from fmus.plant import PLANT  # noqa: E402

#: The mismatched plants of the issue: a factor on one parameter of the Plant.
MISMATCHED = [("omega_v", 0.7), ("omega_v", 1.3), ("omega_v", 1.5), ("D", 0.7), ("D", 1.5), ("K_v", 0.8),
              ("K_v", 1.2), ("c_L", 0.5), ("c_L", 2.0), ("p_s", 0.5)]
#: Held out: plants of our own, never looked at while designing (two factors at once, and the extremes).
HELD_OUT = [(("omega_v", 0.8), ("c_L", 1.5)), (("omega_v", 1.4), ("p_s", 0.7)), (("D", 0.6), ("K_v", 1.15)),
            (("beta", 0.8), ("omega_v", 1.2)), (("F_c", 1.5), ("F_s", 1.5))]
HELD_OUT_REFERENCES = {"sine 1 Hz 30 mm": ("sine", {"amplitude": 0.03, "frequency": 1.0}),
                       "sine 0.2 Hz 80 mm": ("sine", {"amplitude": 0.08, "frequency": 0.2}),
                       "other steps": ("step", {"levels": "0 0.03 -0.06 0.07 -0.02 0.04 0",
                                                "times": "1.5 4 6.5 9 12.5 15.5", "transition": 0.4})}


def run(job):
    from hydrostudies.criteria import Run, run_criteria
    from hydrostudies.scenarios import Scenario, spool_limit
    controller, reference, parameters = job
    try:
        rec = Scenario(controller, reference, engine="core", parameters=parameters).run(record=("y_r", "y", "x_v"))
    except Exception as err:  # noqa: BLE001
        return {"error": str(err)[:80]}
    c = run_criteria(Run(rec.time, rec["y_r"] - rec["y"], rec["x_v"], spool_limit(rec)), 0.0)
    return {"MPA": c["MPA"], "APA": c["APA"]}


def parameters_for(changes, extra):
    plant = {name: PLANT.variable(name).start * factor for name, factor in changes}
    out = {"Plant": plant} if plant else {}
    for fmu, values in extra.items():
        out.setdefault(fmu, {}).update(values)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--controllers", default="bs1,bs2,bs2of")
    p.add_argument("--set", action="append", default=[], metavar="FMU.NAME=VALUE")
    p.add_argument("--params", action="append", default=[], type=Path)
    p.add_argument("--only", default="", help="mismatched,held_out,references,nominal (default all)")
    args = p.parse_args()
    from hydrostudies.parameter_files import read_values
    extra = {}
    for path in args.params:
        for fmu, values in read_values(path).items():
            extra.setdefault(fmu, {}).update(values)
    for text in args.set:
        target, value = text.split("=")
        fmu, name = target.split(".")
        extra.setdefault(fmu, {})[name] = float(value)
    controllers = args.controllers.split(",")
    cases = [("nominal", ())] if not args.only or "nominal" in args.only else []
    if not args.only or "mismatched" in args.only:
        cases += [(f"{n} x{f:g}", ((n, f),)) for n, f in MISMATCHED]
    if not args.only or "held_out" in args.only:
        cases += [(" ".join(f"{n} x{f:g}" for n, f in h), h) for h in HELD_OUT]
    jobs, keys = [], []
    for label, changes in cases:
        for c in controllers:
            for ref in ("sine", "step"):
                jobs.append((c, ref, parameters_for(changes, {k: v for k, v in extra.items() if k == c.upper()})))
                keys.append((label, c, ref))
    if not args.only or "references" in args.only:
        for label, (shape, ref_parameters) in HELD_OUT_REFERENCES.items():
            for c in controllers:
                jobs.append((c, shape, parameters_for((), {"Reference": ref_parameters,
                                                            **{k: v for k, v in extra.items() if k == c.upper()}})))
                keys.append((label, c, "ref"))
    with ProcessPoolExecutor() as pool:
        results = dict(zip(keys, pool.map(run, jobs)))
    labels = list(dict.fromkeys(k[0] for k in keys))
    print("MPA / APA of the entire run [mm], sine | point-to-point (a held-out reference: one figure)")
    print(f"{'plant':34}" + "".join(f"{c.upper():>28}" for c in controllers))
    for label in labels:
        cells = []
        for c in controllers:
            parts = []
            for ref in ("sine", "step", "ref"):
                r = results.get((label, c, ref))
                if r is None:
                    continue
                parts.append("failed" if "error" in r else f"{1e3 * r['MPA']:.3f}/{1e3 * r['APA']:.1f}")
            cells.append(" | ".join(parts))
        print(f"{label:34}" + "".join(f"{cell:>28}" for cell in cells))
        if "bs2of" in controllers and "bs1" in controllers:
            verdict = []
            for ref in ("sine", "step", "ref"):
                a, b = results.get((label, "bs2of", ref)), results.get((label, "bs1", ref))
                if a is None or b is None:
                    continue
                ok = "error" not in a and ("error" in b or (a["MPA"] <= b["MPA"] and a["APA"] < 5e-3))
                verdict.append("met" if ok else "NOT met")
            print(f"{'':34}BS2OF MPA <= BS1's and APA < 5 mm: {', '.join(verdict)}")


if __name__ == "__main__":
    main()
