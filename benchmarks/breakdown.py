"""The closed-loop step's cost, part by part, in instructions that do not move with the machine's load.

    python benchmarks/breakdown.py [--steps N]

Instructions are counted by valgrind's callgrind (this machine has no hardware counters); each
figure is an exact count of one deterministic run, the same on a busy machine as on a quiet one.
Beside them, best-of-REPEAT wall times.  One run prints:

* the in-process BS2 loop (sine, 1 ms steps), instructions per step, split into the reference,
  the controller (its generated law apart), the plant (RODAS's own work, the right-hand sides,
  the Jacobian, the LU factorisation and solves, the outputs and sensors, and the aerated oil's
  exp/log/pow inside them) and the master's bookkeeping (the stepper and the FMI-shaped calls).
  The core is compiled for this with inlining off, so that each part is its own function; the
  production build's total is printed beside it;
* the native FMU loop and the FMI floor (three FMUs with the same interfaces and glue that compute
  nothing), in instructions per step of the loop alone and in wall time per step measured as the
  difference of a long and a short run (so that loading, which bench.py's figures include, cancels);
* the layers above the loop, in instructions per step of a whole process (differences of runs
  that add one thing at a time): the master's Python around the stepper, recording every signal
  in memory, writing the CSV, the summary sink, and the paper's criteria on the recording;
* a study's CPU per run: ``cosim robustness --engine core`` on a local Dask cluster and in
  process (``--scheduler none``), the difference being Dask's scheduling; and that difference
  split by process: the same batches of runs on a local cluster, each process's CPU read while it
  lives (the workers', the scheduler's and client's), beside the batches run in this process; the
  system's part of each (Dask's MALLOC_TRIM_THRESHOLD_ made it 13 ms a run); and a study's
  instructions per run in process, counted by callgrind (the marginal of 1 and 2 plants: about
  4 minutes under valgrind), beside the loop's.

With ``--study`` it prints only a study's CPU per run by part (no valgrind: issue 38's breakdown), each part the
marginal of two study sizes (``--study-sizes``, 10 and 30 plants): in process the loop, recording, criteria and
failure detection, setup, the rows' formatting, samples.csv's writing and the summary and report, their functions
timed with a CPU clock; on a local cluster of 2 workers each process's CPU (the workers beside the same batches in
this process, the scheduler's and client's process) and the pickling of the tasks and rows Dask ships.  The full
run ends with the same.

The baseline, commit 5d3711e before issue 23 (``--baseline``), is checked out in a git worktree,
built, and counted and timed beside this tree in the same run; then the issue's targets are printed as
the ratios they are to its baseline (1.2 of 2.6 us, 1.5 of 3.5 us, 30 of 64 ms), each measured here in
``--rounds`` turns of the two trees: the in-process loop's wall, the native FMU loop's (each tree's FMUs
under this tree's master) and a study's CPU per run (16 plants' batches in process, start-up excluded).  The issue's figures on a quiet machine:
2.6 us per step in process, 3.5 us native, a study's CPU 64 ms per run, ``cosim run`` 0.54 s of
wall for a 0.05 s loop (0.67 s measured here at 5d3711e).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: Wall times are the best of this many runs.
REPEAT = 5
#: The commit before issue 23, measured beside this tree by default.
BASELINE = "5d3711e"
#: The issue's targets as fractions of its baseline's figures on its machine: the in-process loop 1.2 of 2.6 us a
#: step, the native loop 1.5 of 3.5 us, a study's CPU 30 of 64 ms a run.  This machine's wall times differ from
#: that machine's and move by a third within minutes, so the baseline is measured here, in turns with this tree.
TARGET_RATIOS = {"in-process loop": 1.2 / 2.6, "native FMU loop": 1.5 / 3.5, "study's CPU a run": 30 / 64}
#: The plants of the study whose batches are timed beside the baseline's (8 runs each).
STUDY_PLANTS = 16
H = 1e-3
#: Parts of the in-process loop: a name and the functions whose inclusive counts make it (a leading
#: "-" subtracts).  Function names are those of the C sources; libm's are matched by pattern.
LOOP_PARTS = [
    ("reference", ["reference_step"]),
    ("controller, without its law", ["bs2_sample", "-hs_bs2_law"]),
    ("  its generated law", ["hs_bs2_law"]),
    ("plant", ["plant_step"]),
    ("  RODAS's own work", ["plant_integrate", "-hs_rodas_lu_factor", "-hs_rodas_lu_solve", "-rhs_*", "-jacobian_*",
                            "-hs_rodas_error_norm", "-outside_domain", "-beyond_stroke"]),
    ("  right-hand sides", ["rhs_*"]),
    ("  Jacobian", ["jacobian_*"]),
    ("  LU factorisation", ["hs_rodas_lu_factor"]),
    ("  LU solves", ["hs_rodas_lu_solve"]),
    ("  error norm and domain", ["hs_rodas_error_norm", "outside_domain", "beyond_stroke"]),
    ("  outputs and sensors", ["outputs_*", "sense"]),
    ("  of which libm's exp/log/pow", ["@libm"]),
    ("master bookkeeping", ["ffi_call", "-reference_step", "-bs2_sample", "-plant_step"]),
]


def _callgrind(command: list, out: Path, toggle: str | None = None, env=None) -> Path:
    args = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", "--dump-line=no"]
    if toggle:
        args.append(f"--toggle-collect={toggle}")
    result = subprocess.run(args + command, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise RuntimeError(f"callgrind failed: {result.stderr[-2000:]}")
    return out


def total(profile: Path) -> int:
    """The total instructions of a callgrind profile.

    Returns
    -------
    int
    """
    for line in profile.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise ValueError(f"{profile} has no totals")


def inclusive(profile: Path) -> dict:
    """Inclusive instructions of every function of a profile, as ``{(name, object): count}``.

    Returns
    -------
    dict
    """
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(profile)],
                          capture_output=True, text=True, check=True).stdout
    out = {}
    for line in text.splitlines():
        m = re.match(r"\s*([\d,]+)\s+(?:\([^)]*\)\s+)?(.*?)(?:\s+\[(.*)\])?\s*$", line)
        # the function list only (its lines name their object; the annotated sources' call lines do not)
        if not m or not m.group(3) or ":" not in m.group(2) or re.search(r"\(\S+x\)$", m.group(2)):
            continue
        # a function's clones and split parts (GCC's .isra.0, .constprop.0, .part.0, .cold) count as the function
        name = re.sub(r"\.(isra|constprop|part|cold)(\.\d+)*$", "", m.group(2).rsplit(":", 1)[1].strip())
        key = (name, Path(m.group(3) or "").name)
        out[key] = out.get(key, 0) + int(m.group(1).replace(",", ""))
    return out


def _part(counts: dict, names: list) -> int:
    value = 0
    for entry in names:
        sign, name = (-1, entry[1:]) if entry.startswith("-") else (1, entry)
        if name == "@libm":
            hits = [c for (f, obj), c in counts.items() if obj.startswith("libm") and re.search(r"exp|log|pow", f)
                    and not f.startswith("__")]
            hits = hits or [c for (f, obj), c in counts.items() if obj.startswith("libm") and re.search(r"exp|log|pow", f)]
        elif name.endswith("*"):
            hits = [c for (f, _), c in counts.items() if f.startswith(name[:-1])]
        else:
            hits = [c for (f, _), c in counts.items() if f == name]
        value += sign * sum(hits)
    return value


def profiling_libraries(folder: Path) -> dict:
    """The loop's models compiled as the core is, with inlining off and symbols kept.

    Returns
    -------
    dict
        Model name -> library path.
    """
    import fmus
    from hydroservo import sources
    out = {}
    for name in ("Reference", "BS2", "Plant"):
        spec = fmus.spec(name)
        files = sources.model_sources(spec, laws=sources.laws_of([spec]), digests=True)
        c_files = sources.write_sources(folder / name, files)
        path = folder / name / f"lib{name.lower()}.so"
        sources.compile_library(folder / name, c_files, path, sources.PLATFORMS["linux64"],
                                flags=("-fvisibility=default", "-gdwarf-4", "-fno-inline", "-fno-optimize-sibling-calls",
                                       "-DHS_PROFILE_PARTS"))
        out[name] = str(path)
    return out


def child(args) -> None:
    """One run in this process (what callgrind counts): ``--child WHAT``, of the tree ``--root``."""
    if args.root:
        sys.path.insert(0, args.root)
    from cosim.master import CoSimulation
    from hydrostudies.scenarios import Scenario
    libraries = json.loads(args.libraries) if args.libraries else None
    t_end = args.steps * H
    if args.child in ("native", "null"):
        from cosim.participant import FmuParticipant
        folder = Path(args.fmu_dir)
        stems = ["NullReference", "NullPI", "NullPlant"] if args.child == "null" else ["Reference", "BS2", "Plant"]
        names = ["Reference", "PI", "Plant"] if args.child == "null" else ["Reference", "BS2", "Plant"]
        CoSimulation([FmuParticipant(n, folder / f"{s}.fmu") for n, s in zip(names, stems)], H).run(t_end, record=())
        return
    if args.child == "wall":  # wall seconds per step of the loop alone, printed (as bench.per_step measures it)
        short = max(args.steps // 20, 10)
        best = {}
        for n in (args.steps, short):
            best[n] = math.inf
            for _ in range(REPEAT):
                simulation = Scenario("bs2", "sine", t_end=n * H, engine="core").simulation()
                t0 = time.perf_counter()
                simulation.run(n * H, record=())
                best[n] = min(best[n], time.perf_counter() - t0)
        print((best[args.steps] - best[short]) / (args.steps - short))
        return
    if args.child == "native-wall":  # wall seconds per step of the native FMU loop of --fmu-dir, under this master
        from bench import fmu_loop, per_step
        print(per_step(fmu_loop(Path(args.fmu_dir), ("Reference", "BS2", "Plant")), args.steps))
        return
    if args.child == "study-cpu":  # CPU seconds per run of a study's batches in this process, start-up excluded
        from hydrostudies.robustness import Spec, Study, draw, run_batch
        spec = Spec.read(None)
        tasks = Study(spec, STUDY_PLANTS, 0).tasks(draw(spec, STUDY_PLANTS, 0, "lhs"))
        runs = sum(len(t["samples"]) * len(t["controllers"]) * len(t["references"]) for t in tasks)
        run_batch(tasks[0])  # warm: the libraries loaded, as in a worker
        t0 = time.process_time()
        for task in tasks:
            run_batch(task)
        print((time.process_time() - t0) / runs)
        return
    scenario = Scenario("bs2", "sine", t_end=t_end, engine="core", libraries=libraries)
    simulation = scenario.simulation()
    if args.child == "setup":
        simulation.run(H, record=())
    elif args.child == "loop":
        simulation.run(t_end, record=())
    elif args.child == "memory":
        simulation.run(t_end)
    elif args.child in ("csv", "summary", "recorded", "criteria"):
        from cosim.recording import CsvSink
        from hydrostudies.scenarios import SummarySink
        sinks = [CsvSink(Path(args.out) / "run.csv", scenario.describe())]
        if args.child != "csv":
            sinks.append(SummarySink())
        recording = simulation.run(t_end, record=None if args.child in ("recorded", "criteria") else (),
                                   sinks=sinks)
        if args.child == "criteria":
            from hydrostudies import criteria
            run = criteria.Run(recording.time, recording["y_r"] - recording["y"], recording["x_v"], 5e-3)
            for t_s in (0.0, min(10.0, t_end / 2)):  # the comparison's two windows (the steady one from 10 s)
                criteria.run_criteria(run, t_s)


def _command(what: str, steps: int, tmp: Path, libraries=None, fmu_dir=None, root=None) -> tuple[list, dict]:
    command = [sys.executable, __file__, "--child", what, "--steps", str(steps), "--out", str(tmp)]
    if libraries:
        command += ["--libraries", json.dumps(libraries)]
    if fmu_dir:
        command += ["--fmu-dir", str(fmu_dir)]
    env = dict(os.environ, PYTHONHASHSEED="0", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    if root:
        command += ["--root", str(root)]
        env["PYTHONPATH"] = str(root)
    return command, env


def _process(what: str, steps: int, tmp: Path, libraries=None, fmu_dir=None, toggle=None, root=None) -> Path:
    command, env = _command(what, steps, tmp, libraries, fmu_dir, root)
    name = f"{what}-{toggle or 'all'}-{steps}-{'base' if root else 'now'}.out"
    return _callgrind(command, tmp / name, toggle, env)


def baseline_tree(commit: str, folder: Path) -> Path:
    """A checkout of ``commit`` with its compiled core and stepper built in place (a git worktree).

    Returns
    -------
    pathlib.Path
    """
    subprocess.run(["git", "worktree", "add", "--detach", str(folder), commit], cwd=ROOT, check=True,
                   capture_output=True)
    subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"], cwd=folder, check=True,
                   capture_output=True)
    return folder


def turns_beside(what: str, tmp: Path, base: Path, rounds: int, steps: int = 0, folders: dict | None = None) -> dict:
    """A child's figure for this tree and the baseline, in turns: ``wall`` and ``study-cpu`` each tree's own,
    ``native-wall`` each tree's FMUs (``folders``) under this tree's master.

    Returns
    -------
    dict
        ``{"now": [...], "base": [...]}``, one figure a round each.
    """
    out = {"now": [], "base": []}
    for _ in range(rounds):  # in turns, so that a slow phase of a shared machine hits both
        for key in out:
            root = base if key == "base" and folders is None else None
            command, env = _command(what, steps, tmp, fmu_dir=(folders or {}).get(key), root=root)
            result = subprocess.run(command, env=env, capture_output=True, text=True, check=True, cwd=root or ROOT)
            out[key].append(float(result.stdout.split()[-1]))
    return out


def _ratios(name: str, now: list, base: list, unit: str, scale: float) -> str:
    import statistics
    ratios = [a / b for a, b in zip(now, base)]
    return (f"  {name}: this tree {scale * min(now):.2f} best, {scale * statistics.median(now):.2f} median {unit}; the "
            f"baseline {scale * min(base):.2f} best, {scale * statistics.median(base):.2f} median; median ratio "
            f"{statistics.median(ratios):.2f} ({min(ratios):.2f} to {max(ratios):.2f}), the issue's target "
            f"{TARGET_RATIOS[name]:.2f}")


def study_cpu(samples: int, tmp: Path, scheduler: str | None) -> tuple[float, int, float]:
    """CPU seconds (this process's children, workers included), runs, and the system's part of the CPU seconds
    of a robustness study.

    Returns
    -------
    tuple
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = tmp / f"study-{scheduler or 'dask'}"
    shutil.rmtree(out, ignore_errors=True)
    command = [sys.executable, "-m", "hydrostudies", "robustness", "--samples", str(samples), "--engine", "core",
               "--out", str(out), "--workers", "2"] + (["--scheduler", scheduler] if scheduler else [])
    subprocess.run(command, check=True, capture_output=True, cwd=ROOT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    system = after.ru_stime - before.ru_stime
    cpu = (after.ru_utime - before.ru_utime) + system
    with open(out / "samples.csv") as f:
        runs = sum(1 for _ in f) - 1
    return cpu, runs, system


def dask_split(samples: tuple[int, int] = (10, 30)) -> dict:
    """What a local Dask cluster of 2 workers spends per run, by process, as the marginal of two study sizes.

    Returns
    -------
    dict
        ``workers``, ``scheduler_and_client`` (ms of CPU per run) and ``in_process`` (the same batches here).
        The cluster is :class:`hydrostudies.cluster.Cluster`'s, as the command line starts it.
    """
    import psutil

    from hydrostudies.cluster import Cluster
    from hydrostudies.robustness import Spec, Study, draw, run_batch
    spec = Spec.read(None)

    def batches(n):
        tasks = Study(spec, n, 0).tasks(draw(spec, n, 0, "lhs"))
        return tasks, sum(len(t["samples"]) * len(t["controllers"]) * len(t["references"]) for t in tasks)

    def cpu_by_process():
        out = {}
        for p in [psutil.Process()] + psutil.Process().children(recursive=True):
            try:
                times = p.cpu_times()
                out[p.pid] = times.user + times.system
            except psutil.Error:
                pass
        return out
    per = {}
    with Cluster("local", 2) as cluster:  # the command line's cluster, configured as it is
        client = cluster.client
        workers = set(client.run(os.getpid).values())
        # a task of one plant for each worker first: a worker's first task imports the study's modules (some 2 s),
        # which would fall on the smaller study alone
        warm = Study(spec, 2 * len(workers), 0).tasks(draw(spec, 2 * len(workers), 0, "lhs"), batch=1)
        client.gather(client.map(run_batch, warm, pure=False))
        for n in samples:
            tasks, runs = batches(n)
            before = cpu_by_process()
            client.gather(client.map(run_batch, tasks, pure=False))
            after = cpu_by_process()
            spent = {pid: after[pid] - before.get(pid, 0.0) for pid in after}
            per[n] = (runs, sum(v for pid, v in spent.items() if pid in workers),
                      sum(v for pid, v in spent.items() if pid not in workers))
    (r1, w1, o1), (r2, w2, o2) = per[samples[0]], per[samples[1]]
    tasks, runs = batches(samples[0])
    run_batch(tasks[0])  # warm: the library loaded, as in a worker
    t0 = time.process_time()
    for task in tasks:
        run_batch(task)
    here = (time.process_time() - t0) / runs
    return {"workers": 1e3 * (w2 - w1) / (r2 - r1), "scheduler_and_client": 1e3 * (o2 - o1) / (r2 - r1),
            "in_process": 1e3 * here}


#: A study's parts (--study): a name and the timed functions whose CPU makes it (a leading "-" subtracts), each
#: "module:qualified name" as :func:`_timed_study` wraps it.  What a run does in a worker, then what the study does
#: with its rows; the parts of Dask alone (serialisation, the scheduler, its workers' own work) are measured apart,
#: on the payloads and on a local cluster.
STUDY_PARTS = [
    ("the loop (the compiled stepper, the master's Python around it)",
     ["cosim.master:CoSimulation._loop", "cosim.master:CoSimulation._lanes_loop", "-cosim.master:_Columns.append"]),
    ("recording (the kept signals' rows copied, then joined into arrays)",
     ["cosim.master:_Columns.append", "cosim.master:_Columns.arrays"]),
    ("criteria and failure detection", ["hydrostudies.robustness:judged"]),
    ("setup (scenario, participants started or reset, the master)",
     ["hydrostudies.robustness:run_one", "hydrostudies.robustness:run_lanes", "-cosim.master:CoSimulation._loop",
      "-cosim.master:CoSimulation._lanes_loop", "-cosim.master:_Columns.arrays", "-hydrostudies.robustness:judged"]),
    ("the client's handling of rows (formatted as text)", ["hydrostudies.robustness:SampleTable.format"]),
    ("writing samples.csv (appended, then read back and sorted)",
     ["hydrostudies.robustness:SampleTable.append", "-hydrostudies.robustness:SampleTable.format",
      "hydrostudies.robustness:SampleTable.start", "hydrostudies.robustness:SampleTable.finish"]),
    ("the summary and report.md",
     ["hydrostudies.robustness_report:summarise", "hydrostudies.robustness_report:report"]),
]


def _timed_study(samples: int, folder: Path) -> tuple[dict, float, int]:
    """A default study of ``samples`` plants in this process (no figures), the functions of STUDY_PARTS wrapped
    with a CPU clock: (inclusive CPU seconds by function, the study's CPU, runs).  A wrapper costs a microsecond a
    call, some ten calls a run."""
    import functools
    import importlib

    from hydrostudies import robustness as R
    spent: dict = {}
    patched = []

    def timed(key, f):
        @functools.wraps(f)
        def wrapper(*args, **kwargs):
            start = time.process_time()
            try:
                return f(*args, **kwargs)
            finally:
                spent[key] = spent.get(key, 0.0) + time.process_time() - start
        return wrapper
    for key in sorted({name.lstrip("-") for _, names in STUDY_PARTS for name in names}):
        module, qualified = key.split(":")
        owner = importlib.import_module(module)
        *path, attribute = qualified.split(".")
        for part in path:
            owner = getattr(owner, part)
        original = owner.__dict__[attribute]
        patched.append((owner, attribute, original))
        setattr(owner, attribute, timed(key, original))
    try:
        shutil.rmtree(folder, ignore_errors=True)
        cpu = time.process_time()
        summary = R.study(R.Study(R.Spec.read(None), samples, 0), folder, scheduler="none", figures=False)
        total = time.process_time() - cpu
    finally:
        for owner, attribute, original in patched:
            setattr(owner, attribute, original)
    return spent, total, summary["runs"]


def _payloads(samples: int) -> tuple[float, int]:
    """(CPU of pickling and unpickling each task of a default study of ``samples`` plants and its rows, as Dask
    ships them between the client, the scheduler and a worker; runs)."""
    import pickle

    from hydrostudies import robustness as R
    plan = R.Study(R.Spec.read(None), samples, 0)
    tasks = plan.tasks(R.draw(plan.spec, samples, 0, "lhs"))
    rows = [R.run_batch(task) for task in tasks]
    cpu = time.process_time()
    for task, result in zip(tasks, rows):
        pickle.loads(pickle.dumps(task, protocol=5))
        pickle.loads(pickle.dumps(result, protocol=5))
    return time.process_time() - cpu, sum(len(r) for r in rows)


def study_breakdown(small: int, large: int) -> None:
    """Print a default study's CPU per run by part, each the marginal of a ``small`` and a ``large`` study, over
    the whole process tree of a study on the local cluster of 2 workers and in this process."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _timed_study(1, tmp / "warm")  # imports, libraries and the first instances, which cancel no marginal
        profiles = {n: _timed_study(n, tmp / f"study-{n}") for n in (small, large)}
        payloads = {n: _payloads(n) for n in (small, large)}
        on_cluster = {n: study_cpu(n, tmp, None) for n in (small, large)}
        in_process = {n: study_cpu(n, tmp, "none") for n in (small, large)}
        split = dask_split((small, large))
    runs = profiles[large][2] - profiles[small][2]

    def marginal(part: list) -> float:
        value = {n: sum((-1 if name.startswith("-") else 1) * profiles[n][0].get(name.lstrip("-"), 0.0)
                        for name in part) for n in (small, large)}
        return 1e3 * (value[large] - value[small]) / runs
    per = {name: marginal(part) for name, part in STUDY_PARTS}
    whole = 1e3 * (profiles[large][1] - profiles[small][1]) / runs
    ship = 1e3 * (payloads[large][0] - payloads[small][0]) / (payloads[large][1] - payloads[small][1])
    cluster = 1e3 * (on_cluster[large][0] - on_cluster[small][0]) / (on_cluster[large][1] - on_cluster[small][1])
    here = 1e3 * (in_process[large][0] - in_process[small][0]) / (in_process[large][1] - in_process[small][1])
    print(f"a default study's CPU per run by part, the marginal of {small} and {large} plants ({runs} runs more):")
    print(f"  in this process (--scheduler none), {whole:.1f} ms a run:")
    for name, _ in STUDY_PARTS:
        print(f"    {name:68} {per[name]:6.2f} ms  {100 * per[name] / whole:5.1f} %")
    rest = whole - sum(per.values())
    label = "the rest (the study's own Python between them)"
    print(f"    {label:68} {rest:6.2f} ms  {100 * rest / whole:5.1f} %")
    print("  on the local cluster of 2 workers (each process's CPU, the same batches; hydrostudies.cluster's):")
    for label, value in (
            ("the workers (their runs and Dask's work in them)", split["workers"]),
            ("  of which Dask's, beside the same batches in this process", split["workers"] - split["in_process"]),
            ("serialisation (each task and its rows pickled and unpickled once)", ship),
            ("the scheduler and Dask's client (their process)",
             split["scheduler_and_client"])):
        print(f"    {label:68} {value:6.2f} ms")
    print(f"  whole commands (cosim robustness, every process's CPU): {cluster:.1f} ms a run on the local cluster, "
          f"{here:.1f} ms in process")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20000, help="communication steps of each counted run")
    parser.add_argument("--samples", type=int, default=50, help="plants of the study whose CPU is measured")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--libraries", help=argparse.SUPPRESS)
    parser.add_argument("--fmu-dir", help=argparse.SUPPRESS)
    parser.add_argument("--baseline", default=BASELINE,
                        help=f"the commit whose in-process loop is measured beside this tree's (default {BASELINE}, "
                             "before issue 23; 'none' to skip)")
    parser.add_argument("--rounds", type=int, default=6,
                        help="turns of this tree and the baseline for the targets' ratios (0: skip them)")
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--root", help=argparse.SUPPRESS)
    parser.add_argument("--study", action="store_true",
                        help="only a study's CPU per run by part (no valgrind): the loop, recording, criteria, setup, "
                             "serialisation, the scheduler, the rows' handling, samples.csv")
    parser.add_argument("--study-sizes", type=int, nargs=2, default=(10, 30), metavar=("SMALL", "LARGE"),
                        help="the two studies' plants whose difference --study measures")
    args = parser.parse_args()
    if args.child:
        child(args)
        return
    if args.study:
        study_breakdown(*args.study_sizes)
        return
    if shutil.which("valgrind") is None:
        sys.exit("error: valgrind is not installed (tools/system-packages.sh installs it)")
    import build_fmus
    from fmus import build as fmu_build
    from bench import null_specs, per_step
    from cosim.participant import FmuParticipant
    from hydrostudies.scenarios import Scenario

    steps = args.steps
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        libs = profiling_libraries(tmp / "profiling")
        short = max(steps // 10, 10)
        counts = {}
        for n in (short, steps):
            counts[n] = inclusive(_process("loop", n, tmp, libs, toggle="ffi_call"))
        per = {name: (_part(counts[steps], parts) - _part(counts[short], parts)) / (steps - short)
               for name, parts in LOOP_PARTS}
        loop = (_part(counts[steps], ["ffi_call"]) - _part(counts[short], ["ffi_call"])) / (steps - short)
        production = (total(_process("loop", steps, tmp, toggle="ffi_call")) -
                      total(_process("loop", short, tmp, toggle="ffi_call"))) / (steps - short)
        core_wall = per_step(lambda: Scenario("bs2", "sine", engine="core").participants(), steps)
        print(f"in-process BS2 loop, sine, instructions per 1 ms step (callgrind; inlining off, {loop:,.0f} in all; "
              f"the production build: {production:,.0f}); wall {1e6 * core_wall:.2f} us per step (target 1.2 us; "
              "the issue's baseline 2.6 us)")
        if args.baseline != "none":
            try:
                base = baseline_tree(args.baseline, tmp / "baseline")
                base_count = (total(_process("loop", steps, tmp, toggle="ffi_call", root=base)) -
                              total(_process("loop", short, tmp, toggle="ffi_call", root=base))) / (steps - short)
                # one set of turns serves the best walls here and the in-process target's ratio below
                in_process = turns_beside("wall", tmp, base, max(args.rounds, 3), steps)
                print(f"  beside {args.baseline} on this machine: {production:,.0f} against {base_count:,.0f} "
                      f"instructions per step ({100 * (production / base_count - 1):+.0f} %), "
                      f"{1e6 * min(in_process['now']):.2f} against {1e6 * min(in_process['base']):.2f} us per step "
                      f"(best of {len(in_process['now'])} turns each)")
                if args.rounds:
                    # the targets as the ratios to its baseline, each measured here in turns with this tree
                    env = dict(os.environ, PYTHONPATH=str(base))
                    subprocess.run([sys.executable, "build_fmus.py"], cwd=base, env=env, check=True,
                                   capture_output=True)
                    import build_fmus
                    folders = {"now": build_fmus.build(ROOT / "build", quiet=True)["native"],
                               "base": base / "build" / "fmus-native"}
                    print(f"  the issue's targets as ratios to {args.baseline}, in {args.rounds} turns (wall of the "
                          "loop alone, best of 5 a turn; CPU of a study's batches in process, start-up excluded):")
                    print(_ratios("in-process loop", in_process["now"], in_process["base"], "us a step", 1e6))
                    native = turns_beside("native-wall", tmp, base, args.rounds, steps, folders)
                    print(_ratios("native FMU loop", native["now"], native["base"], "us a step", 1e6))
                    study = turns_beside("study-cpu", tmp, base, args.rounds)
                    print(_ratios("study's CPU a run", study["now"], study["base"], f"ms ({STUDY_PLANTS} plants' "
                                  "batches)", 1e3))
            finally:
                subprocess.run(["git", "worktree", "remove", "--force", str(tmp / "baseline")], cwd=ROOT,
                               capture_output=True)
        for name, _ in LOOP_PARTS:
            print(f"  {name:32} {per[name]:10,.0f}  {100 * per[name] / loop:5.1f} %")

        folders = build_fmus.build(ROOT / "build", quiet=True)
        native = folders["native"]
        nulls = null_specs(tmp)
        (tmp / "null").mkdir()
        for spec in nulls.values():
            fmu_build.build_native(spec, tmp / "null", tmp / "work")
        fmu_counts = {}
        for what, folder in (("native", native), ("null", tmp / "null")):
            fmu_counts[what] = (total(_process(what, steps, tmp, fmu_dir=folder, toggle="ffi_call")) -
                                total(_process(what, short, tmp, fmu_dir=folder, toggle="ffi_call"))) / (steps - short)
        native_wall = per_step(lambda: [FmuParticipant(n, native / f"{n}.fmu") for n in ("Reference", "BS2",
                                                                                              "Plant")], steps)
        null_wall = per_step(lambda: [FmuParticipant(n, tmp / "null" / f"Null{n}.fmu") for n in
                                           ("Reference", "PI", "Plant")], steps)
        print(f"native FMU BS2 loop: {fmu_counts['native']:,.0f} instructions and {1e6 * native_wall:.2f} us per step, "
              f"loading excluded (target 1.5 us; baseline 3.5 us with loading)")
        print(f"FMI floor (3 null native FMUs, 9 FMI calls a step): {fmu_counts['null']:,.0f} instructions and "
              f"{1e6 * null_wall:.3f} us per step, loading excluded (bench.py's 2.76 us included five loadings)")

        layers = {}
        for what in ("setup", "loop", "memory", "csv", "summary", "recorded", "criteria"):
            layers[what] = total(_process(what, steps, tmp))
        loop_process = layers["loop"] - layers["setup"]
        print(f"layers above the loop, instructions per step of a whole process (a {steps}-step run):")
        rows = [("the loop with the master's Python", loop_process),
                ("recording every signal in memory", layers["memory"] - layers["loop"]),
                ("writing the CSV", layers["csv"] - layers["loop"]),
                ("the summary sink", layers["summary"] - layers["csv"]),
                ("the criteria on the recording", layers["criteria"] - layers["recorded"])]
        for name, value in rows:
            print(f"  {name:36} {value / steps:10,.0f}")
        print(f"  (setting up: imports, libraries, instances: {layers['setup']:,} instructions once)")

        walls = []
        for _ in range(REPEAT):
            subprocess.run([sys.executable, "-m", "hydrostudies", "run", "--controller", "bs2", "--reference", "sine",
                            "--engine", "core", "--out", str(tmp / "run")], check=True, capture_output=True, cwd=ROOT)
            walls.append(json.loads((tmp / "run" / "bs2_sine.json").read_text())["summary"]["wall_time"])
        loop_wall = core_wall * 20000
        print(f"cosim run --engine core, BS2, sine, 20 s, every signal into the CSV: wall {min(walls):.3f} s (best of "
              f"{REPEAT}), {min(walls) / loop_wall:.1f} x its loop of {loop_wall:.3f} s (target 3 x; baseline 0.54 s, "
              "10 x)")

        for scheduler in (None, "none"):
            small, large = study_cpu(args.samples, tmp, scheduler), study_cpu(2 * args.samples, tmp, scheduler)
            marginal = (large[0] - small[0]) / (large[1] - small[1])
            system = (large[2] - small[2]) / (large[1] - small[1])
            print(f"study, {'local Dask cluster of 2 workers' if scheduler is None else 'in process (--scheduler none)'}: "
                  f"{1e3 * marginal:.1f} ms of CPU per run, {1e3 * system:.1f} of it the system's ({args.samples} plants "
                  f"more, {large[1] - small[1]} runs more); "
                  f"{1e3 * large[0] / large[1]:.1f} ms per run with the start-up of {2 * args.samples} plants "
                  "(target 30 ms; baseline 64 ms)")
        study_counts = {}
        for n in (1, 2):  # a study's instructions in process: the marginal of two sizes, per run
            out = tmp / f"counted-study-{n}"
            command = [sys.executable, "-m", "hydrostudies", "robustness", "--samples", str(n), "--engine", "core",
                       "--out", str(out), "--scheduler", "none"]
            env = dict(os.environ, PYTHONHASHSEED="0", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
            profile = _callgrind(command, tmp / f"study-{n}.out", env=env)
            with open(out / "samples.csv") as f:
                study_counts[n] = (total(profile), sum(1 for _ in f) - 1)
        (c1, r1), (c2, r2) = study_counts[1], study_counts[2]
        per_run = (c2 - c1) / (r2 - r1)
        print(f"  a study's instructions per run in process (callgrind, the marginal of 1 and 2 plants): {per_run:,.0f}, "
              f"{per_run / 20000:,.0f} per step of its 20 s runs, beside the loop's {production:,.0f}")
        split = dask_split()
        print(f"  Dask's part, by process (the same batches of runs, marginal of 10 and 30 plants): its 2 workers "
              f"{split['workers']:.1f} ms of CPU per run, its scheduler and the client {split['scheduler_and_client']:.1f}"
              f" ms; the same batches in this process {split['in_process']:.1f} ms per run")
    study_breakdown(*args.study_sizes)


if __name__ == "__main__":
    main()
