"""Command line of the studies of the hydraulic servo.

    cosim run --controller NAME --reference sine|step [--t-end S] [--step-size S] [--out DIR] [--plot]
              [--scheme gauss-seidel|jacobi] [--fmu-dir DIR] [--engine fmu|core] [--set FMU.parameter=value ...]
    cosim compare [--out DIR] [--jobs N] [--fmu-dir DIR] [--engine fmu|core]
    cosim describe FMU...

``run`` prints one summary line and writes ``<out>/<controller>_<reference>.csv``
(growing as the run goes) with its JSON sidecar (and PNG figures with ``--plot``).
Everything that can be checked is checked before the simulation starts (the
output folder, the FMUs, every ``--set``).  Every failure is one line on
stderr and a non-zero exit status: 2 for a bad command line, 1 for a run that
failed (its CSV keeps every row done, the sidecar says why it is incomplete),
130 for Ctrl-C (likewise).  Never a traceback.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from cosim import recording as rec_io
from cosim.participant import CoSimulationError, Interrupted, coerce, enumeration_items
from fmus.controller import CONTROLLERS

from .scenarios import DEFAULT_FMU_DIR, ENGINES, PACKAGES, REFERENCES, STEP_SIZE, T_END, Scenario, SummarySink

#: The longest run the command line starts: beyond it the CSV alone would fill a disk.
MAX_STEPS = 10 ** 8


class UsageError(Exception):
    """A bad command line (exit status 2)."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors."""

    def error(self, message):
        raise UsageError(message)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text} must be a positive number")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} must be at least 1")
    return value


def _assignment(text: str) -> tuple[str, str, str]:
    target, sep, value = text.partition("=")
    fmu, dot, name = target.partition(".")
    if not (sep and dot and fmu and name):
        raise argparse.ArgumentTypeError(f"{text!r} is not of the form FMU.parameter=value")
    return fmu, name, value


def parser() -> Parser:
    """The command line's parser.

    Returns
    -------
    Parser
    """
    p = Parser(prog="cosim", description="Co-simulation studies of the hydraulic servo FMUs.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    run = sub.add_parser("run", help="run one closed loop and record every signal")
    run.add_argument("--controller", choices=sorted(CONTROLLERS), required=True)
    run.add_argument("--reference", choices=sorted(REFERENCES), required=True)
    run.add_argument("--t-end", type=_positive_float, default=T_END, help=f"duration [s] (default {T_END})")
    run.add_argument("--step-size", type=_positive_float, default=STEP_SIZE,
                     help=f"communication step = controller sample period [s] (default {STEP_SIZE})")
    run.add_argument("--scheme", choices=["gauss-seidel", "jacobi"], default="gauss-seidel")
    run.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    run.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR, help=f"FMU folder (default {DEFAULT_FMU_DIR})")
    run.add_argument("--engine", choices=ENGINES, default="fmu",
                     help="fmu: the FMUs of --fmu-dir; core: the same compiled core in this process")
    run.add_argument("--plot", action="store_true", help="write PNG figures of tracking, error and valve input")
    run.add_argument("--set", type=_assignment, action="append", default=[], metavar="FMU.NAME=VALUE",
                     help="set a parameter, e.g. --set Plant.p_s=4e6 (repeatable)")
    comp = sub.add_parser("compare", help="run every controller on both references and compare them (section 5.2)")
    comp.add_argument("--out", type=Path, default=Path("out") / "compare", help="output folder (default out/compare)")
    comp.add_argument("--jobs", type=_positive_int, default=None, help="parallel processes (default: one per CPU)")
    comp.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR, help=f"FMU folder (default {DEFAULT_FMU_DIR})")
    comp.add_argument("--engine", choices=ENGINES, default="fmu")
    rob = sub.add_parser("robustness", help="every controller on many plants drawn around Table 1 (Monte Carlo)")
    rob.add_argument("--samples", type=_positive_int, required=True,
                     help="plants, sample 0 the nominal one; the others a Latin hypercube")
    rob.add_argument("--seed", type=int, default=0, help="seed of the Latin hypercube (default 0)")
    rob.add_argument("--out", type=Path, default=Path("out") / "robustness",
                     help="output folder (default out/robustness)")
    rob.add_argument("--spec", type=Path, default=None,
                     help="TOML or JSON file of the varied Plant parameters and their distributions (default: "
                          "section 5.1's ten at +-20 %%, friction and leakage at +-50 %%)")
    rob.add_argument("--engine", choices=ENGINES, default="core",
                     help="core (default): the compiled core in each worker; fmu: the FMUs of --fmu-dir")
    rob.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR, help=f"FMU folder (default {DEFAULT_FMU_DIR})")
    rob.add_argument("--scheduler", default=None,
                     help="a Dask scheduler's address (tcp://HOST:PORT); 'none' runs in this process; "
                          "default: a local Dask cluster")
    rob.add_argument("--workers", type=_positive_int, default=None,
                     help="processes of the local Dask cluster (default: one per CPU)")
    rob.add_argument("--resume", action="store_true", help="continue the study in --out where it stopped")
    rob.add_argument("--t-end", type=_positive_float, default=T_END, help=f"duration of each run [s] (default {T_END})")
    rob.add_argument("--batch", type=_positive_int, default=None, help="plants per Dask task (default 8)")
    describe = sub.add_parser("describe", help="print markdown tables of the variables of FMUs")
    describe.add_argument("fmus", nargs="+", type=Path)
    return p


def progress_bar(stream=sys.stderr, unit: str = ""):
    """A progress callback ``show(done, total)`` when ``stream`` is a terminal: the bar, the rate, the time left.

    Returns
    -------
    callable or None
    """
    if not stream.isatty():
        return None
    import time
    first = {}

    def show(done: int, total: int) -> None:
        now = time.perf_counter()
        first.setdefault("t", now)
        first.setdefault("done", done)
        width = 30
        filled = int(width * done / total)
        text = f"\r[{'#' * filled}{' ' * (width - filled)}] {100 * done / total:5.1f} %"
        elapsed, progressed = now - first["t"], done - first["done"]
        if unit:
            text += f" {done}/{total} {unit}"
        if elapsed > 0.5 and progressed > 0:
            rate = progressed / elapsed
            left = (total - done) / rate
            text += (f", {rate:.3g} {unit or 'steps'}/s, " +
                     (f"{left / 60:.1f} min left" if left >= 60 else f"{left:.0f} s left"))
        stream.write(text.ljust(90))
        if done == total:
            stream.write("\r" + " " * 90 + "\r")
        stream.flush()
    return show


def parameters_of(assignments, scenario: Scenario) -> dict:
    """``--set`` values, each checked against its FMU's declared type before anything runs.

    Returns
    -------
    dict
        ``{FMU: {name: value}}``, each value of the variable's type.
    """
    participants = {s.name: s for s in scenario.participants()}
    out: dict = {}
    for fmu, name, text in assignments:
        participant = participants.get(fmu)
        if participant is None:
            raise UsageError(f"--set {fmu}.{name}: no FMU named {fmu!r} in the loop ({', '.join(participants)})")
        variables = participant.variables if hasattr(participant, "variables") else participant.info.by_name
        var = variables.get(name)
        if var is None or var.causality != "parameter":
            known = ", ".join(sorted(n for n, v in variables.items() if v.causality == "parameter"))
            raise UsageError(f"--set {fmu}.{name}: {fmu} has no parameter {name!r} (its parameters: {known})")
        items = enumeration_items(var) if hasattr(var, "declaredType") else _core_items(var)
        try:
            value = coerce(var.type, f"{fmu}.{name}", text, items)
        except ValueError as err:
            raise UsageError(f"--set {fmu}.{name}={text}: {err} ({var.type} parameter of {fmu})") from None
        low, high = declared_range(var)
        if var.type == "Real" and not math.isfinite(value):
            raise UsageError(f"--set {fmu}.{name}={text}: {fmu}.{name} = {value} is not a finite number")
        if var.type in ("Real", "Integer") and low is not None and not low <= value <= high:
            unit = f" {var.unit}" if getattr(var, "unit", "") not in ("", "1", None) else ""
            raise UsageError(f"--set {fmu}.{name}={text}: {value!r}{unit} lies outside the physical range of "
                             f"{fmu}.{name}, [{low:.10g}, {high:.10g}]{unit}")
        out.setdefault(fmu, {})[name] = value
    return out


def declared_range(var) -> tuple[float | None, float | None]:
    """The range a variable declares, from fmpy's model description or the core's table.

    Returns
    -------
    tuple
    """
    low, high = getattr(var, "min", None), getattr(var, "max", None)
    declared = getattr(var, "declaredType", None)
    if low is None and declared is not None:
        low, high = getattr(declared, "min", None), getattr(declared, "max", None)
    return (None, None) if low is None or high is None else (float(low), float(high))


def _core_items(var) -> dict | None:
    """An Enumeration of the core's table (``"0 = linear, 1 = lugre"``) as items, name -> value."""
    if var.type != "Enumeration" or not var.choices:
        return None
    return {pair.split(" = ")[1]: int(pair.split(" = ")[0]) for pair in var.choices.split(", ")}


def run(args) -> int:
    """``cosim run``.

    Returns
    -------
    int
        The exit status.
    """
    base = Scenario(args.controller, args.reference, args.t_end, args.step_size, args.scheme, args.fmu_dir,
                    engine=args.engine)
    scenario = Scenario(args.controller, args.reference, args.t_end, args.step_size, args.scheme, args.fmu_dir,
                        parameters_of(args.set, base), args.engine)
    simulation = scenario.simulation()
    n_steps = simulation.grid(scenario.t_end)[0]
    if n_steps > MAX_STEPS:
        raise UsageError(f"--t-end {args.t_end:g} s at --step-size {args.step_size:g} s is {n_steps:.3g} steps; a run "
                         f"can have at most {MAX_STEPS:.0e} (its CSV alone would fill a disk)")
    csv_path = args.out / f"{scenario.label}.csv"
    sink, summary = rec_io.CsvSink(csv_path, scenario.describe(), PACKAGES), SummarySink()
    try:
        # the rows go to disk and into the summary as they come: nothing of the run is held
        simulation.run(scenario.t_end, record=(), sinks=[sink, summary],
                       progress=progress_bar() if n_steps > 2000 else None)
    except Interrupted as err:
        print(f"error: {err}; kept {sink.rows} rows in {csv_path} (its sidecar says it is incomplete)",
              file=sys.stderr)
        return 128 + int(err.signal)
    except CoSimulationError as err:
        kept = f"; kept {sink.rows} rows in {csv_path}" if sink.rows else ""
        print(f"error: {err}{kept}", file=sys.stderr)
        return 1
    result = summary.result()
    rec_io.add_summary(csv_path, result)
    if args.plot:
        from .plots import plot_run
        plot_run(rec_io.read(csv_path), args.out, scenario.label)
    print(f"{scenario.label}: RMS error {result['rms_error']:.3e} m, max error {result['max_error']:.3e} m, "
          f"max |x_v| {1e3 * result['max_spool_opening']:.3f} mm"
          f"{' (saturated)' if result['spool_saturated'] else ''}, wall {result['wall_time']:.2f} s, "
          f"real-time factor {result['real_time_factor']:.1f} -> {csv_path}")
    return 0


def robustness(args) -> int:
    """``cosim robustness``.

    Returns
    -------
    int
        The exit status.
    """
    from .robustness import BATCH, Spec, StudyError, study
    try:
        spec = Spec.read(args.spec)
        summary = study(spec, args.out, args.samples, args.seed, args.engine, args.fmu_dir, args.scheduler,
                        args.workers, args.resume, args.t_end, args.batch or BATCH,
                        progress=progress_bar(unit="samples"))
    except StudyError as err:
        raise UsageError(str(err)) from None
    except KeyboardInterrupt:
        print(f"error: interrupted by the user; the finished samples are in {args.out / 'samples.csv'} "
              f"(continue with --resume)", file=sys.stderr)
        return 130
    failures = {c: sum(summary["controllers"][c][r]["failures"] for r in summary["controllers"][c])
                for c in summary["controllers"]}
    print(f"robustness: {summary['samples']} plants, {summary['runs']} runs in {summary['wall_time']:.1f} s; "
          f"failed runs: " + ", ".join(f"{CONTROLLERS[c].label} {n}" for c, n in failures.items()) +
          f"; report: {args.out / 'report.md'}")
    return 0


def compare(args) -> int:
    """``cosim compare``.

    Returns
    -------
    int
        The exit status.
    """
    from .compare import claims, compare as run_comparison
    table, results = run_comparison(args.out, args.jobs, args.fmu_dir, progress=progress_bar(), engine=args.engine)
    failed = [r for r in results if r["error"]]
    verdicts = claims(table)
    print(f"compared {', '.join(CONTROLLERS[c].label for c in table)} in {len(results)} runs; "
          f"{sum(v['reproduced'] for v in verdicts)} of {len(verdicts)} claims of the paper reproduced; "
          f"report: {args.out / 'report.md'}")
    for r in failed:
        print(f"error: {r['job']}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


def main(argv=None) -> int:
    """The command line: one line on stderr and a non-zero status for every failure, never a traceback.

    Returns
    -------
    int
        The exit status.
    """
    try:
        args = parser().parse_args(argv)
        if args.command == "run":
            return run(args)
        if args.command == "compare":
            return compare(args)
        if args.command == "robustness":
            return robustness(args)
        from cosim.describe import tables
        print(tables(args.fmus), end="")
        return 0
    except UsageError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted by the user", file=sys.stderr)
        return 130
    except (CoSimulationError, OSError, ValueError, KeyError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except Exception as err:  # never a traceback: one line naming what went wrong
        print(f"error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
