"""Benchmark: what a controller FMU from another tool costs a study per run, beside the built-in controllers (not
a test).

    python benchmarks/foreign.py [--plants 8] [--rounds 5] [--t-end 20]

The same native FMU runs three ways, in one process as a study's worker runs its batch (the FMUs instantiated
once and reset between plants, the criteria included), in turns so that the machine's drift falls on all alike:

* ``built-in, FMI engine``: BS2 as a registered controller, ``--engine fmu --fmu-dir build/fmus-native`` (the
  Reference, BS2 and the Plant as native FMUs in the worker);
* ``foreign, FMI engine``: build/fmus-native/BS2.fmu copied as a foreign FMU (``--controller MyBS2.fmu``), the
  Reference and the Plant native FMUs too; its loop in the worker's sandbox (hydrostudies.isolation);
* ``foreign, core engine``: the same foreign FMU beside the core's Reference and Plant (the default engine of
  ``cosim robustness``), in the sandbox;
* ``built-in, core engine``: BS2 as the studies run it by default, for scale.

The issue's target: a foreign native FMU costs no more per run than the built-in native FMUs through the FMI
engine.  Then the same two on the local Dask cluster (``--cluster-plants``), wall time per run.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import build_fmus  # noqa: E402
from hydrostudies import robustness as R  # noqa: E402
from hydrostudies.contenders import registered, resolve  # noqa: E402


def batch(contender, engine: str, fmu_dir: Path, plants: int, t_end: float) -> dict:
    spec = R.Spec.read(None)
    s = R.Study(spec, plants, 0, engine, fmu_dir, t_end=t_end, controllers=(contender,))
    return s.tasks(R.draw(spec, plants, 0), batch=plants)[0]


def per_run(task: dict) -> float:
    start = time.perf_counter()
    rows = R.run_batch(task)
    wall = time.perf_counter() - start
    assert all(r["status"] != "fmu_crashed" for r in rows)
    return wall / len(rows)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--plants", type=int, default=8, help="plants per batch (two references each)")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--t-end", type=float, default=20.0)
    p.add_argument("--cluster-plants", type=int, default=32, help="plants of the Dask comparison (0: skip it)")
    args = p.parse_args()
    native = build_fmus.build(ROOT / "build", quiet=True)["native"]
    with tempfile.TemporaryDirectory() as tmp:
        mine = Path(tmp) / "MyBS2.fmu"
        shutil.copy(native / "BS2.fmu", mine)
        foreign, builtin = resolve(str(mine)), registered("bs2")
        ways = {"built-in, FMI engine": batch(builtin, "fmu", native, args.plants, args.t_end),
                "foreign, FMI engine": batch(foreign, "fmu", native, args.plants, args.t_end),
                "foreign, core engine": batch(foreign, "core", native, args.plants, args.t_end),
                "built-in, core engine": batch(builtin, "core", native, args.plants, args.t_end)}
        for task in ways.values():  # instantiate everything (and start the sandbox) once, as a worker does
            R.run_batch(dict(task, samples=task["samples"][:1]))
        times = {name: [] for name in ways}
        for _ in range(args.rounds):
            for name, task in ways.items():
                times[name].append(per_run(task))
        print(f"BS2's native FMU, {args.plants} plants x 2 references of {args.t_end:g} s per batch, in one process, "
              f"{args.rounds} rounds in turn (ms per run: best / median):")
        base = statistics.median(times["built-in, FMI engine"])
        for name, values in times.items():
            median = statistics.median(values)
            print(f"  {name:22} {1e3 * min(values):7.1f} / {1e3 * median:7.1f}   ratio to built-in FMI {median / base:5.2f}")
        if args.cluster_plants:
            print(f"On the local Dask cluster, {args.cluster_plants} plants (ms of wall per run, start-up excluded "
                  "as the marginal over a 4-plant study):")
            for name, contender, engine in (("built-in, FMI engine", builtin, "fmu"),
                                            ("foreign, FMI engine", foreign, "fmu"),
                                            ("foreign, core engine", foreign, "core")):
                walls = []
                for plants in (4, args.cluster_plants):
                    with tempfile.TemporaryDirectory() as out:
                        start = time.perf_counter()
                        R.study(R.Study(R.Spec.read(None), plants, 0, engine=engine, fmu_dir=native,
                                        t_end=args.t_end, controllers=(contender,)), Path(out), figures=False)
                        walls.append(time.perf_counter() - start)
                marginal = (walls[1] - walls[0]) / ((args.cluster_plants - 4) * 2)
                print(f"  {name:22} {1e3 * marginal:7.1f}")


if __name__ == "__main__":
    main()
