"""Every default run's error against a reference solution, this tree's beside a baseline commit's.

    python benchmarks/accuracy.py [--baseline COMMIT]

The runs are those of ``cosim compare`` (every controller on every reference: nominal, with half the
supply pressure, with the sensor models), on the in-process core.  The reference solution of each is
the same closed loop with the Plant at rtol 1e-10, computed in this tree.  Each run's error is
max |run - reference| / max |reference| of y, p_L, x_v and i_v; a change to how the plant integrates
keeps every default run's error within the baseline's (issue 23), beside which this prints it; changes
in the last bits move an error by parts in a billion, so an error counts as grown beyond 1 % of itself.

Closed loops whose command chatters between its limits (BS2 at half the supply) are chaotic: rounding
differences grow there to percents of y within seconds, at any tolerance, so their errors measure the
loop's sensitivity, not the integrator's accuracy.  The script marks the runs whose error at rtol 1e-8
is not at least ten times below their error at the default tolerance: there the error is not the
integrator's.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

#: The signals whose error is measured: the position, the load pressure, the spool, the command.
SIGNALS = ("y", "p_L", "x_v", "i_v")
#: An error that grew by more than this fraction of itself grew (below it, the change is the last bits' drift).
GROWN = 0.01
#: The commit measured beside this tree by default: main before the free air's pow was gated.
BASELINE = "83e97fa"


def runs(out: Path, rtol: float | None) -> None:
    """Every comparison run on the core engine, the Plant at ``rtol`` (its default if None), into ``out`` (.npz)."""
    from hydrostudies.compare import make_jobs
    from hydrostudies.scenarios import Scenario
    arrays = {}
    for job in make_jobs(out.parent, ROOT / "build" / "fmus", engine="core"):
        scenario = dict(job.scenario)
        scenario.pop("libraries", None)
        if rtol is not None:
            scenario["parameters"] = dict(scenario["parameters"])
            scenario["parameters"]["Plant"] = dict(scenario["parameters"].get("Plant", {}), rtol=rtol)
        recording = Scenario(**scenario).run(record=SIGNALS)
        for name in SIGNALS:
            arrays[f"{job.name}/{name}"] = recording[name]
    np.savez(out, **arrays)


def errors(run: dict, reference: dict) -> dict:
    """Per run name, the largest relative error over :data:`SIGNALS` and the signal it is in.

    Returns
    -------
    dict
        name -> (error, signal).
    """
    out = {}
    for key in reference:
        name, signal = key.rsplit("/", 1)
        scale = float(np.max(np.abs(reference[key]))) or 1.0
        e = float(np.max(np.abs(run[key] - reference[key]))) / scale
        if name not in out or e > out[name][0]:
            out[name] = (e, signal)
    return out


def _child(root: Path, out: Path, rtol: float | None) -> dict:
    command = [sys.executable, __file__, "--child", str(out), "--root", str(root)] + (["--rtol", repr(rtol)] if rtol
                                                                                       else [])
    env = dict(os.environ, PYTHONPATH=str(root), OMP_NUM_THREADS="1")
    subprocess.run(command, cwd=root, env=env, check=True)
    with np.load(out) as data:
        return dict(data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default=BASELINE, help=f"the commit measured beside this tree (default "
                                                             f"{BASELINE}; 'none' to skip)")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--rtol", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--root", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        sys.path.insert(0, args.root)  # the tree measured, before this one (nothing of either is imported yet)
        runs(Path(args.child), args.rtol)
        return
    from breakdown import baseline_tree
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        reference = _child(ROOT, tmp / "reference.npz", 1e-10)
        tight = errors(_child(ROOT, tmp / "tight.npz", 1e-8), reference)
        now = errors(_child(ROOT, tmp / "now.npz", None), reference)
        base = {}
        if args.baseline != "none":
            try:
                tree = baseline_tree(args.baseline, tmp / "baseline")
                base = errors(_child(tree, tmp / "base.npz", None), reference)
            finally:
                subprocess.run(["git", "worktree", "remove", "--force", str(tmp / "baseline")], cwd=ROOT,
                               capture_output=True)
    print(f"error of each default run against the Plant at rtol 1e-10, max over {', '.join(SIGNALS)} of "
          "max |run - reference| / max |reference|")
    print(f"{'run':36} {'this tree':>10} {args.baseline if base else '':>10}  {'at 1e-8':>9}  signal")
    worse, growth = [], {}
    for name in now:
        e, signal = now[name]
        chaotic = tight[name][0] > 0.1 * e
        b = base.get(name, (float("nan"), ""))[0]
        mark = "  (not the integrator's: the loop is chaotic)" if chaotic else ""
        if base and not chaotic:
            growth[name] = e / b - 1.0
            if e > (1.0 + GROWN) * b:
                worse.append(name)
        print(f"{name:36} {e:10.2e} {b:10.2e}  {tight[name][0]:9.2e}  {signal}{mark}")
    if base:
        largest = max(growth, key=growth.get)
        print(f"chaotic runs apart, the largest change of a run's error: {100 * growth[largest]:+.2g} % ({largest}); "
              f"runs whose error grew by more than {100 * GROWN:g} %: {worse or 'none'}")
    print(json.dumps({"now": now, "baseline": base, "tight": tight}))


if __name__ == "__main__":
    main()
