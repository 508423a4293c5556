"""Command line of the co-simulation master.

    cosim run --controller pi --reference sine [--t-end S] [--step-size S] [--out DIR] [--plot]
              [--scheme gauss-seidel|jacobi] [--fmu-dir DIR] [--set FMU.parameter=value ...]
    cosim compare [--out DIR] [--jobs N] [--fmu-dir DIR]
    cosim describe FMU...

prints one summary line and writes ``<out>/<controller>_<reference>.csv``
with its JSON sidecar (and PNG figures with ``--plot``).  A failure prints
one line naming the FMU, the time and the FMU's message, keeps what was
recorded so far, and exits with status 1.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from . import recording as rec_io
from .master import CoSimulationError
from .scenarios import CONTROLLERS, DEFAULT_FMU_DIR, REFERENCES, STEP_SIZE, T_END, Scenario, summary



def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text} must be a positive number")
    return value


def _assignment(text: str) -> tuple[str, str, str]:
    target, sep, value = text.partition("=")
    fmu, dot, name = target.partition(".")
    if not (sep and dot and fmu and name):
        raise argparse.ArgumentTypeError(f"{text!r} is not of the form FMU.parameter=value")
    return fmu, name, value


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cosim", description="Co-simulation of the hydraulic servo FMUs.")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one closed loop and record every signal")
    run.add_argument("--controller", choices=sorted(CONTROLLERS), required=True)
    run.add_argument("--reference", choices=sorted(REFERENCES), required=True)
    run.add_argument("--t-end", type=_positive_float, default=T_END, help=f"duration [s] (default {T_END})")
    run.add_argument("--step-size", type=_positive_float, default=STEP_SIZE,
                     help=f"communication step = controller sample period [s] (default {STEP_SIZE})")
    run.add_argument("--scheme", choices=["gauss-seidel", "jacobi"], default="gauss-seidel")
    run.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    run.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR, help=f"FMU folder (default {DEFAULT_FMU_DIR})")
    run.add_argument("--plot", action="store_true", help="write PNG figures of tracking, error and valve input")
    run.add_argument("--set", type=_assignment, action="append", default=[], metavar="FMU.NAME=VALUE",
                     help="set a parameter, e.g. --set Plant.p_s=4e6 (repeatable)")
    comp = sub.add_parser("compare", help="run PI, BS1 and BS2 on both references and compare them (section 5.2)")
    comp.add_argument("--out", type=Path, default=Path("out") / "compare", help="output folder (default out/compare)")
    comp.add_argument("--jobs", type=int, default=None, help="parallel processes (default: one per CPU)")
    comp.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR, help=f"FMU folder (default {DEFAULT_FMU_DIR})")
    describe = sub.add_parser("describe", help="print markdown tables of the variables of FMUs")
    describe.add_argument("fmus", nargs="+", type=Path)
    return p


def progress_bar(stream=sys.stderr):
    """A progress callback for CoSimulation.run when ``stream`` is a terminal, else None."""
    if not stream.isatty():
        return None

    def show(done: int, total: int) -> None:
        width = 30
        filled = int(width * done / total)
        stream.write(f"\r[{'#' * filled}{' ' * (width - filled)}] {100 * done / total:5.1f} %")
        if done == total:
            stream.write("\r" + " " * (width + 10) + "\r")
        stream.flush()
    return show


def run(args) -> int:
    parameters: dict = {}
    for fmu, name, value in args.set:
        parameters.setdefault(fmu, {})[name] = _value(value)
    scenario = Scenario(args.controller, args.reference, args.t_end, args.step_size, args.scheme,
                        args.fmu_dir, parameters)
    csv_path = args.out / f"{scenario.label}.csv"
    try:
        recording = scenario.run(progress=progress_bar() if args.t_end / args.step_size > 2000 else None)
    except CoSimulationError as err:
        if err.recording is not None:
            rec_io.write(err.recording, csv_path, scenario.describe(), error=str(err))
            kept = f"; kept {len(err.recording.time)} recorded rows in {csv_path}"
        else:
            kept = ""
        print(f"error: {err}{kept}", file=sys.stderr)
        return 1
    result = summary(recording)
    rec_io.write(recording, csv_path, scenario.describe(), summary=result)
    if args.plot:
        from .plots import plot_run
        plot_run(recording, args.out, scenario.label)
    print(f"{scenario.label}: RMS error {result['rms_error']:.3e} m, max error {result['max_error']:.3e} m, "
          f"max |x_v| {1e3 * result['max_spool_opening']:.3f} mm"
          f"{' (saturated)' if result['spool_saturated'] else ''}, wall {result['wall_time']:.2f} s, "
          f"real-time factor {result['real_time_factor']:.1f} -> {csv_path}")
    return 0


def compare(args) -> int:
    from .compare import claims, compare as run_comparison
    if args.jobs is not None and args.jobs < 1:
        print(f"error: --jobs {args.jobs} must be at least 1", file=sys.stderr)
        return 2
    table, results = run_comparison(args.out, args.jobs, args.fmu_dir, progress=progress_bar())
    failed = [r for r in results if r["error"]]
    verdicts = claims(table)
    print(f"compared PI, BS1 and BS2 in {len(results)} runs; {sum(v['reproduced'] for v in verdicts)} of "
          f"{len(verdicts)} claims of the paper reproduced; report: {args.out / 'report.md'}")
    for r in failed:
        print(f"error: {r['job']}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.command == "run":
            return run(args)
        if args.command == "compare":
            return compare(args)
        if args.command == "describe":
            from .describe import tables
            print(tables(args.fmus), end="")
            return 0
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 2


if __name__ == "__main__":
    sys.exit(main())
