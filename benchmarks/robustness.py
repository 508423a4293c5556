"""Benchmark of the robustness study: the default study's wall time beside its target and the figure before the
failure criteria, a Sobol design's throughput on a real Dask scheduler, the engines' cost per run, and how Dask
scales beside a plain process pool (not a test).

    python benchmarks/robustness.py [--samples 1000] [--sobol-base 8] [--scaling-samples 100]

Prints, on this machine:

* the default study (``--samples`` plants x every registered controller x 2 references, 20 s at 1 kHz each)
  on the core engine and a local Dask cluster of one worker per CPU: wall time, runs per second,
  microseconds per closed-loop step; target: 1000 plants in <= 5 min on 2 cores; beside it the figure of the
  study before the failure criteria, the valve, the sensors and the oscillation detector (246 s, 8000 runs);
* a Sobol design of base ``--sobol-base`` over every default factor, on a ``dask scheduler`` with one
  ``dask worker`` process per CPU: runs per second, and what base N = 256 would take at that rate;
* the cost of one run on each engine, in one process: the core, the native FMUs, the pythonfmu
  FMUs (the FMUs instantiated once and reset between plants, as a study's worker does);
* scaling over ``--scaling-samples`` plants: in this process, Dask with 1 and 2 workers, and
  a ProcessPoolExecutor of 2 processes running the same tasks, with Dask's overhead beside it;
  and the time N workers would take for the default study, from the 2-worker rate.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import build_fmus  # noqa: E402
from hydrostudies import robustness as R  # noqa: E402

STEPS_PER_RUN = 20_000
TARGET_SECONDS = 300.0
#: The default study of 1000 plants with four controllers before issue 19 (docs/studies.md, the same machine).
BEFORE_SECONDS = 246.0


def timed(function, *args, **kwargs) -> float:
    start = time.perf_counter()
    function(*args, **kwargs)
    return time.perf_counter() - start


def per_run(engine: str, fmu_dir: Path | None, samples: int = 4) -> float:
    """Seconds per closed-loop run (criteria included) of one process, the FMUs started once, then reset."""
    spec = R.Spec.read(None)
    s = R.Study(spec, samples, 0, engine, fmu_dir or R.DEFAULT_FMU_DIR)
    tasks = s.tasks(R.draw(spec, samples, 0), batch=samples)
    R.run_batch(dict(tasks[0], samples=tasks[0]["samples"][:1]))  # load and start everything once
    wall = timed(R.run_batch, tasks[0])
    return wall / (samples * 2 * len(s.controllers))


def pool_study(samples: int, workers: int) -> float:
    """The same tasks on a plain ProcessPoolExecutor (no Dask), written nowhere: the scheduling floor."""
    spec = R.Spec.read(None)
    s = R.Study(spec, samples, 0)
    tasks = s.tasks(R.draw(spec, samples, 0))
    start = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        rows = [row for batch in pool.map(R.run_batch, tasks) for row in batch]
    assert len(rows) == samples * 2 * len(s.controllers)
    return time.perf_counter() - start


def sobol_on_a_scheduler(base: int, workers: int) -> tuple[int, float]:
    """A Sobol study on a real ``dask scheduler`` and ``dask worker`` processes: (runs, seconds)."""
    import socket
    import subprocess
    dask = Path(sys.executable).parent / "dask"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              **quiet)]
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            time.sleep(0.1)
    procs += [subprocess.Popen([str(dask), "worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1", "--no-dashboard"],
                               **quiet) for _ in range(workers)]
    try:
        from distributed import Client
        with Client(f"tcp://127.0.0.1:{port}", timeout="30s") as client:
            client.wait_for_workers(workers, timeout=60)
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            summary = R.study(R.Study(R.Spec.read(None), base, 0, design="sobol"), Path(out),
                              scheduler=f"tcp://127.0.0.1:{port}")
            return summary["runs"], time.perf_counter() - start
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--scaling-samples", type=int, default=100)
    p.add_argument("--sobol-base", type=int, default=8, help="base N of the Sobol design timed (a power of 2)")
    p.add_argument("--skip-default", action="store_true", help="leave out the default study")
    args = p.parse_args()
    built = build_fmus.build(ROOT / "build", quiet=True)
    spec = R.Spec.read(None)
    cpus = os.cpu_count() or 1

    per_plant = 2 * len(R.Study(spec, 1, 0).controllers)
    if not args.skip_default:
        print(f"Default study: {args.samples} plants x {per_plant} runs, 20 s at 1 kHz, core engine, local Dask "
              f"cluster of {cpus} workers, {len(spec.factors)} factors")
        with tempfile.TemporaryDirectory() as out:
            wall = timed(R.study, spec, Path(out), args.samples, seed=0)
        runs = per_plant * args.samples
        print(f"  {wall:7.1f} s wall, {runs / wall:6.1f} runs/s, {1e6 * wall * cpus / (runs * STEPS_PER_RUN):5.2f} us "
              f"per closed-loop step per core  (target for 1000 plants: <= {TARGET_SECONDS:.0f} s; before the "
              f"failure criteria: {BEFORE_SECONDS:.0f} s)")

    runs, wall = sobol_on_a_scheduler(args.sobol_base, cpus)
    full = R.plants("sobol", 256, spec) * per_plant
    print(f"Sobol design, base {args.sobol_base}, {len(spec.factors)} factors, dask scheduler + {cpus} dask worker "
          f"processes: {runs} runs in {wall:.1f} s, {runs / wall:.1f} runs/s (start-up included); base 256 is "
          f"{full} runs: {full / (runs / wall) / 60:.0f} min here, {full / (runs / wall) / 60 * cpus / 64:.1f} min "
          "on 64 workers")

    print("Cost of one 20 s run in one process (criteria included):")
    for name, engine, folder in (("core engine", "core", None), ("native FMUs", "fmu", built["native"]),
                                 ("pythonfmu FMUs", "fmu", built["python"])):
        seconds = per_run(engine, folder)
        print(f"  {name:15} {1e3 * seconds:7.1f} ms per run, {1e6 * seconds / STEPS_PER_RUN:5.2f} us per step")

    n = args.scaling_samples
    print(f"Scaling, {n} plants ({per_plant * n} runs), core engine:")
    with tempfile.TemporaryDirectory() as out:
        serial = timed(R.study, spec, Path(out) / "serial", n, scheduler="none")
        dask = {w: timed(R.study, spec, Path(out) / f"dask{w}", n, workers=w) for w in (1, 2)}
    pool = pool_study(n, 2)
    print(f"  in this process (no Dask)   {serial:6.1f} s")
    for w, t in dask.items():
        print(f"  Dask, {w} worker{'s' if w > 1 else ' '}             {t:6.1f} s   speed-up {serial / t:4.2f}")
    print(f"  ProcessPoolExecutor, 2      {pool:6.1f} s   Dask's overhead beside it: {dask[2] - pool:+5.1f} s "
          f"({100 * (dask[2] / pool - 1):+.0f} %; cluster start-up included)")
    rate = per_plant * n / dask[2] / 2  # runs per second per worker
    print(f"  expected for the default {args.samples} plants: " + ", ".join(
        f"{w} workers {per_plant * args.samples / (rate * w) / 60:.1f} min" for w in (2, 8, 32, 128)) +
        " (scheduling and start-up not scaled)")


if __name__ == "__main__":
    main()
