"""Study throughput against its loop: the targets of issue 38, as ratios measured in one run (not a test).

    python benchmarks/throughput.py [--small 16] [--large 48] [--workers 2] [--full]

Prints, on this machine, in one run:

* the single-run loop: the CPU of one closed loop of 20 s at 1 kHz in this process (the in-process core, no
  recording), averaged over every registered controller and both references;
* 8 plants of the default spec under every controller on both references, one loop at a time and the 8 at once
  (``run_lanes``, as a study's batch runs them: the Plant 4 at a time in AVX2's lanes);
* a robustness study's CPU per run in process (``--scheduler none``) and on the local Dask cluster (``--workers``
  processes), each the marginal of a ``--small`` and a ``--large`` study (start-up cancels), the cluster's CPU
  counted over the whole process tree (this process and its reaped children);
* the same on warm workers: a ``--large`` study in this process after a small one, and on a local cluster
  already started and warmed by a small study, its CPU each worker's (asked before and after) and this
  process's (the client and the scheduler).  The marginal of the whole tree carries the noise of two start-ups
  (some 2 s each way, 8 ms a run at these sizes); this one leaves them out;
* the ratios the issue sets: the cluster's CPU per run <= 0.5 x the loop's, the cluster <= 1.1 x in process;
* the default study (1000 plants, 8000 runs) on 2 cores: its bound 8000 x the loop / 2, and its wall from the
  cluster's marginal wall (with ``--full``, the study itself) against the target of 90 s.
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmus.controller import CONTROLLERS  # noqa: E402
from hydrostudies import robustness as R  # noqa: E402
from hydrostudies.scenarios import REFERENCES, Scenario  # noqa: E402

TARGET_CLUSTER_TO_LOOP = 0.5
TARGET_CLUSTER_TO_PROCESS = 1.1
TARGET_DEFAULT_WALL = 90.0
DEFAULT_RUNS = 8000


def tree_cpu() -> float:
    """CPU seconds of this process and of its children that have ended (user and system)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def loop_cpu(rounds: int = 3) -> float:
    """CPU seconds of one closed loop, the best of ``rounds`` over every controller and reference."""
    best = []
    for _ in range(rounds):
        start, runs = time.process_time(), 0
        for controller in CONTROLLERS:
            for reference in REFERENCES:
                Scenario(controller, reference, engine="core").run(record=["y"])
                runs += 1
        best.append((time.process_time() - start) / runs)
    return min(best)


def lanes_cpu(lanes: int = 8, rounds: int = 3) -> tuple[float, float]:
    """CPU seconds a run of ``lanes`` plants of the default spec, every controller on both references, one loop at
    a time (:meth:`cosim.master.CoSimulation.run`) and all at once (``run_lanes``: the Plant 4 at a time in
    AVX2's lanes, hs_do_step_lanes); the best of ``rounds`` each, in turns.

    Returns
    -------
    (float, float)
    """
    from cosim.master import CoSimulation
    from cosim.participant import CoSimulationError
    spec = R.Spec.read(None)
    factors = R.draw(spec, lanes, 0, "lhs")
    runs = {(c, ref): [Scenario(c, ref, engine="core", parameters={k: v for k, v in R.sample_parameters(
        spec, factors[i], i, ref, R.T_END).items() if v}) for i in range(lanes)]
        for c in CONTROLLERS for ref in REFERENCES}
    alone, together = [], []
    for _ in range(rounds):
        start = time.process_time()
        for scenarios in runs.values():
            for s in scenarios:
                try:
                    s.run(record=list(R.RECORDED))
                except CoSimulationError:
                    pass
        alone.append(time.process_time() - start)
        start = time.process_time()
        for scenarios in runs.values():
            participants = [s.participants() for s in scenarios]
            for lane in participants:
                for p in lane:
                    p.start(0.0, R.T_END)
            CoSimulation(participants[0], 1e-3).run_lanes(participants, R.T_END, record=list(R.RECORDED))
            for lane in participants:
                for p in lane:
                    p.free_instance()
        together.append(time.process_time() - start)
    n = lanes * len(runs)
    return min(alone) / n, min(together) / n


def study(samples: int, **where) -> tuple[float, float, int]:
    """(CPU of the process tree, wall, runs) of a default study of ``samples`` plants, figures left out."""
    with tempfile.TemporaryDirectory() as out:
        cpu, wall = tree_cpu(), time.perf_counter()
        summary = R.study(R.Study(R.Spec.read(None), samples, 0), Path(out), figures=False, **where)
        return tree_cpu() - cpu, time.perf_counter() - wall, summary["runs"]


def own_cpu() -> float:
    """CPU seconds of the calling process (user and system); a worker's, asked through ``client.run``."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    return own.ru_utime + own.ru_stime


def warm(samples: int, workers: int | None) -> tuple[float, int]:
    """(CPU, runs) of a study of ``samples`` plants after a small one (imports, FMUs and instances ready): in this
    process (``workers`` None), or on a local cluster of ``workers``, its CPU then each worker's and this
    process's; the small study there has a task of one plant for each worker and more (a worker's first task
    imports the study's modules, some 2 s)."""
    from hydrostudies.cluster import Cluster
    if workers is None:
        study(2, scheduler="none")
        cpu = own_cpu()
        _, _, runs = study(samples, scheduler="none")
        return own_cpu() - cpu, runs
    with Cluster("local", workers) as cluster:
        address = cluster._cluster.scheduler_address
        study(4 * workers, scheduler=address, batch=1)
        before, cpu = cluster.client.run(own_cpu), own_cpu()
        _, _, runs = study(samples, scheduler=address)
        after = cluster.client.run(own_cpu)
        return sum(after[w] - before[w] for w in after) + own_cpu() - cpu, runs


def marginal(small: int, large: int, **where) -> tuple[float, float]:
    """CPU and wall per run of the runs a larger study adds."""
    cpu_s, wall_s, runs_s = study(small, **where)
    cpu_l, wall_l, runs_l = study(large, **where)
    return (cpu_l - cpu_s) / (runs_l - runs_s), (wall_l - wall_s) / (runs_l - runs_s)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    # both sizes give every worker a task (8 plants a task): a worker's first task imports the study's modules,
    # some 2 s, which cancels in the marginal only where both studies pay it (at 8 and 24 plants the second
    # worker's import, some 2 s, fell on the marginal's 128 runs: up to 15 ms a run)
    parser.add_argument("--small", type=int, default=16)
    parser.add_argument("--large", type=int, default=48)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--full", action="store_true", help="run the default study of 1000 plants too")
    args = parser.parse_args(argv)
    loop = loop_cpu()
    alone, together = lanes_cpu()
    process_cpu, process_wall = marginal(args.small, args.large, scheduler="none")
    cluster_cpu, cluster_wall = marginal(args.small, args.large, workers=args.workers)
    print(f"on {os.cpu_count()} CPUs, the marginal of {args.small}- and {args.large}-plant studies:")
    print(f"  single-run loop (in process, no recording)  {1e3 * loop:7.1f} ms of CPU a run")
    print(f"  8 loops of the default spec, one at a time   {1e3 * alone:7.1f} ms of CPU a run (the study's "
          "recording)")
    print(f"  the same 8 at once (run_lanes)               {1e3 * together:7.1f} ms of CPU a run "
          f"({together / alone:.2f} x; the Plant 4 at a time in AVX2's lanes)")
    print(f"  study in process                             {1e3 * process_cpu:7.1f} ms of CPU a run "
          f"({process_cpu / loop:.2f} x the loop)")
    print(f"  study on the local cluster ({args.workers} workers)        {1e3 * cluster_cpu:7.1f} ms of CPU a run "
          f"({cluster_cpu / loop:.2f} x the loop; target <= {TARGET_CLUSTER_TO_LOOP})")
    print(f"  cluster against in process                   {cluster_cpu / process_cpu:7.2f} x "
          f"(target <= {TARGET_CLUSTER_TO_PROCESS})")
    here_cpu, here_runs = warm(args.large, None)
    there_cpu, there_runs = warm(args.large, args.workers)
    here, there = here_cpu / here_runs, there_cpu / there_runs
    print(f"on warm workers, a {args.large}-plant study after a small one:")
    print(f"  study in process                             {1e3 * here:7.1f} ms of CPU a run "
          f"({here / loop:.2f} x the loop)")
    print(f"  study on the local cluster ({args.workers} workers)        {1e3 * there:7.1f} ms of CPU a run "
          f"({there / loop:.2f} x the loop; target <= {TARGET_CLUSTER_TO_LOOP})")
    print(f"  cluster against in process                   {there / here:7.2f} x "
          f"(target <= {TARGET_CLUSTER_TO_PROCESS})")
    bound = DEFAULT_RUNS * loop / 2
    estimate = DEFAULT_RUNS * cluster_wall
    print(f"the default study ({DEFAULT_RUNS} runs) on 2 cores: bound 8000 x the loop / 2 = {bound:.0f} s; "
          f"from the cluster's marginal wall {estimate:.0f} s; target <= {TARGET_DEFAULT_WALL:.0f} s")
    if args.full:
        _, wall, runs = study(1000, workers=args.workers)
        print(f"  measured: {runs} runs in {wall:.0f} s of wall")


if __name__ == "__main__":
    main()
