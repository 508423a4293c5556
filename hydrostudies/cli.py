"""Command line of the studies of the hydraulic servo.

    cosim run --controller NAME|FMU [--map FILE] --reference sine|step|FILE [--t-end S] [--step-size S] [--out DIR] [--plot]
              [--scheme gauss-seidel|jacobi] [--fmu-dir DIR] [--engine fmu|core] [--params FILE ...]
              [--set FMU.parameter=value ...] [--plant FMU [--plant-map FILE]]
    cosim compare [--controller NAME|FMU ...] [--map FILE ...] [--out DIR] [--jobs N] [--fmu-dir DIR]
                  [--engine fmu|core] [--params FILE ...] [--tuned DIR] [--reference FILE ...]
                  [--plant FMU [--plant-map FILE]]
    cosim robustness [--controller NAME|FMU ...] --samples N [--design lhs|sobol] [--spec FILE] [--params FILE ...]
                     [--reference sine|step|FILE ...] [--plant FMU [--plant-map FILE]]
    cosim tune --controller NAME|FMU [--map FILE] [--space FILE] [--objective MPA] [--budget-per-dim K | --budget N]
               [--plants P] [--seeds S] [--seed S0] [--plant-seed S] ...

A controller is a registered one by its name or any controller FMU by its path (hydrostudies.contenders); the
plant is ours or, with ``--plant``, any plant FMU (hydrostudies.plants); a foreign FMU's runs happen in a sandbox
process, within ``--run-timeout`` seconds each.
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
import functools
import logging
import math
import re
import signal
import sys
from pathlib import Path

from cosim import recording as rec_io
from cosim.participant import CoSimulationError, Interrupted, coerce, declared_range, enumeration_items
from fmus.controller import CONTROLLERS

from .scenarios import DEFAULT_FMU_DIR, ENGINES, PACKAGES, REFERENCES, STEP_SIZE, T_END, Scenario, SummarySink

CONTROLLER_HELP = ("a registered controller (" + ", ".join(CONTROLLERS) + ") or the path of a controller FMU "
                   "(FMI 2.0 or 3.0 co-simulation, or pythonfmu), wired by its port names")
MAP_HELP = ("a TOML of the FMU's port names: their_name = \"our_name\", or {name = \"our_name\", scale = S} for "
            "another unit (S: ours per unit of theirs)")
TIMEOUT_HELP = "seconds a run of a controller FMU may take before it counts as hung (default 300)"
PLANT_HELP = ("a plant FMU from another tool (FMI 2.0 or 3.0 co-simulation, or pythonfmu) in place of ours: input "
              "i_v, output y (the criteria's position) and whatever the controllers read (y_m, p_L_m, ...)")
PLANT_MAP_HELP = ("a TOML of the plant FMU's port names: their_name = \"our_name\", or {name = \"our_name\", "
                  "scale = S} for another unit (S: ours per unit of theirs)")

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


def _step_size(text: str) -> float:
    """A communication step: positive, on the master's nanosecond clock (cosim.master counts time in ns)."""
    value = _positive_float(text)
    if not (value >= 1e-9 and abs(value * 1e9 - round(value * 1e9)) <= 1e-6 * value * 1e9):
        raise argparse.ArgumentTypeError(f"{text} s is not a whole number (>= 1) of nanoseconds")
    return value


def _folder(text: str) -> Path:
    """An existing folder (of FMUs)."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such folder")
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    return path


def _output_folder(text: str) -> Path:
    """A folder to write into: absent (it is made) or a folder, never a file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    return path


#: a number with a minus sign, which argparse would take for an option: "--step-size -1e-3" is read as
#: "--step-size=-1e-3", so that the option's own check says what is wrong with it
_NEGATIVE = re.compile(r"-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|-inf|-nan", re.IGNORECASE)


def _joined(argv: list[str]) -> list[str]:
    out = []
    for token in argv:
        if out and _NEGATIVE.fullmatch(token) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} must be at least 1")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if not 0 <= value < 2 ** 32:
        raise argparse.ArgumentTypeError(f"{text} must be within [0, 2**32)")
    return value


def _natural(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be 0 or more")
    return value


def _assignment(text: str) -> tuple[str, str, str]:
    target, sep, value = text.partition("=")
    fmu, dot, name = target.partition(".")
    if not (sep and dot and fmu and name):
        raise argparse.ArgumentTypeError(f"{text!r} is not of the form FMU.parameter=value")
    return fmu, name, value


class BenchController(argparse.Action):
    """A repeated ``--controller``: each one appended as [text, its map or None] to ``controller``."""

    def __call__(self, parser, namespace, value, option_string=None):
        # a new list each time, as argparse's append does: the default list is the parser's, and the parser is
        # made once per process
        setattr(namespace, self.dest, [*(getattr(namespace, self.dest) or []), [value, None]])


class BenchMap(argparse.Action):
    """``--map FILE`` after a repeated ``--controller``: the map of that controller FMU."""

    def __call__(self, parser, namespace, value, option_string=None):
        bench = getattr(namespace, "controller", [])
        if not bench:
            raise UsageError(f"--map {value}: give it after the --controller FMU it maps")
        if bench[-1][1] is not None:
            raise UsageError(f"--map {value}: --controller {bench[-1][0]} has a map already ({bench[-1][1]})")
        bench[-1][1] = Path(value)


@functools.cache  # 70-odd arguments, each help text through gettext: 6 ms a command line, once per process
def parser() -> Parser:
    """The command line's parser (made once per process; parsing leaves it as it was).

    Returns
    -------
    Parser
    """
    p = Parser(prog="cosim", description="Co-simulation studies of the hydraulic servo FMUs.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    run = sub.add_parser("run", help="run one closed loop and record every signal")
    run.add_argument("--controller", required=True, metavar="NAME|PATH", help=CONTROLLER_HELP)
    run.add_argument("--map", type=Path, default=None, metavar="FILE", help=MAP_HELP)
    run.add_argument("--run-timeout", type=_positive_float, default=None, metavar="S", help=TIMEOUT_HELP)
    run.add_argument("--plant", type=Path, default=None, metavar="PATH", help=PLANT_HELP)
    run.add_argument("--plant-map", type=Path, default=None, metavar="FILE", help=PLANT_MAP_HELP)
    run.add_argument("--reference", required=True, metavar="sine|step|FILE",
                     help="the sine, the point-to-point steps, or a CSV of time [s], position [m] (and velocity "
                          "[m/s]): a duty cycle, interpolated by a quintic spline (hydrostudies/duty_cycle.py)")
    run.add_argument("--check-feasible", action="store_true",
                     help="refuse a --reference FILE whose velocity exceeds what the valve delivers at full stroke")
    run.add_argument("--t-end", type=_positive_float, default=T_END, help=f"duration [s] (default {T_END})")
    run.add_argument("--step-size", type=_step_size, default=STEP_SIZE,
                     help=f"communication step = controller sample period [s] (default {STEP_SIZE})")
    run.add_argument("--scheme", choices=["gauss-seidel", "jacobi"], default="gauss-seidel")
    run.add_argument("--out", type=_output_folder, default=Path("out"), help="output folder (default out)")
    run.add_argument("--fmu-dir", type=_folder, default=DEFAULT_FMU_DIR, help=f"FMU folder (default {DEFAULT_FMU_DIR})")
    run.add_argument("--engine", choices=ENGINES, default="fmu",
                     help="fmu: the FMUs of --fmu-dir; core: the same compiled core in this process")
    run.add_argument("--plot", action="store_true", help="write PNG figures of tracking, error and valve input")
    run.add_argument("--set", type=_assignment, action="append", default=[], metavar="FMU.NAME=VALUE",
                     help="set a parameter, e.g. --set Plant.p_s=4e6 (repeatable; after --params)")
    run.add_argument("--params", type=Path, action="append", default=[], metavar="FILE",
                     help="a TOML file of [FMU] tables of name = value, as cosim tune writes (repeatable)")
    comp = sub.add_parser("compare", help="run every controller on both references and compare them (section 5.2)")
    comp.add_argument("--controller", action=BenchController, default=[], metavar="NAME|PATH",
                      help=CONTROLLER_HELP + "; repeatable (default: every registered controller)")
    comp.add_argument("--map", action=BenchMap, metavar="FILE", help=MAP_HELP + ", of the --controller it follows")
    comp.add_argument("--run-timeout", type=_positive_float, default=None, metavar="S", help=TIMEOUT_HELP)
    comp.add_argument("--plant", type=Path, default=None, metavar="PATH",
                      help=PLANT_HELP + "; its runs are the nominal ones (the paired study: cosim robustness --plant)")
    comp.add_argument("--plant-map", type=Path, default=None, metavar="FILE", help=PLANT_MAP_HELP)
    comp.add_argument("--reference", action="append", default=[], metavar="FILE",
                      help="a CSV duty cycle (as cosim run --reference FILE) every controller also runs on, beside "
                           "the paper's sine and step (repeatable)")
    comp.add_argument("--plants", type=_natural, default=None, metavar="N",
                      help="plants of the paired study whose verdict opens the report (default 64, the default spec, "
                           "seeded; 0: the nominal plant alone; with --plant: 0)")
    comp.add_argument("--seed", type=_seed, default=0, help="seed of the paired study's plants (default 0)")
    comp.add_argument("--out", type=_output_folder, default=Path("out") / "compare", help="output folder (default out/compare)")
    comp.add_argument("--jobs", type=_positive_int, default=None, help="parallel processes (default: one per CPU)")
    comp.add_argument("--fmu-dir", type=_folder, default=DEFAULT_FMU_DIR, help=f"FMU folder (default {DEFAULT_FMU_DIR})")
    comp.add_argument("--engine", choices=ENGINES, default="fmu")
    comp.add_argument("--params", type=Path, action="append", default=[], metavar="FILE",
                      help="a TOML file of [FMU] tables of name = value applied to every run (repeatable)")
    comp.add_argument("--tuned", type=Path, default=None, metavar="DIR",
                      help="a folder of cosim tune results: every controller with a DIR/<name>.toml also runs tuned, "
                           "and both on the references the tuning never saw")
    comp.add_argument("--no-figures", dest="figures", action="store_false",
                      help="write the tables and the report without the PNG figures (about half the time)")
    rob = sub.add_parser("robustness", help="every controller on many plants drawn around Table 1 (Monte Carlo)")
    rob.add_argument("--controller", action=BenchController, default=[], metavar="NAME|PATH",
                     help=CONTROLLER_HELP + "; repeatable (default: every registered controller)")
    rob.add_argument("--map", action=BenchMap, metavar="FILE", help=MAP_HELP + ", of the --controller it follows")
    rob.add_argument("--run-timeout", type=_positive_float, default=None, metavar="S", help=TIMEOUT_HELP)
    rob.add_argument("--plant", type=Path, default=None, metavar="PATH",
                     help=PLANT_HELP + "; --spec names its own parameters, each a factor on its start value")
    rob.add_argument("--plant-map", type=Path, default=None, metavar="FILE", help=PLANT_MAP_HELP)
    rob.add_argument("--samples", type=_positive_int, required=True,
                     help="lhs: plants, sample 0 the nominal one and the others a Latin hypercube; sobol: the base "
                          "size N of Saltelli's design (a power of 2), N x (factors + 2) plants and the nominal one")
    rob.add_argument("--design", choices=["lhs", "sobol"], default="lhs",
                     help="lhs (default): a Latin hypercube; sobol: Saltelli's design, with Sobol indices of MPA")
    rob.add_argument("--seed", type=_seed, default=0, help="seed of the design (default 0)")
    rob.add_argument("--out", type=_output_folder, default=Path("out") / "robustness",
                     help="output folder (default out/robustness)")
    rob.add_argument("--spec", type=Path, default=None,
                     help="TOML or JSON file of what varies (Plant parameters, sensors, references) and of the "
                          "failure criteria (default: docs/studies.md)")
    rob.add_argument("--engine", choices=ENGINES, default="core",
                     help="core (default): the compiled core in each worker; fmu: the FMUs of --fmu-dir")
    rob.add_argument("--fmu-dir", type=_folder, default=DEFAULT_FMU_DIR, help=f"FMU folder (default {DEFAULT_FMU_DIR})")
    rob.add_argument("--scheduler", default=None,
                     help="a Dask scheduler's address (tcp://HOST:PORT); 'none' runs in this process; "
                          "default: a local Dask cluster")
    rob.add_argument("--workers", type=_positive_int, default=None,
                     help="processes of the local Dask cluster (default: one per CPU)")
    rob.add_argument("--resume", action="store_true", help="continue the study in --out where it stopped")
    rob.add_argument("--reference", action="append", default=[], metavar="sine|step|FILE",
                     help="a reference of the study (repeat it; default sine and step): a name, or a CSV duty cycle "
                          "(as cosim run --reference FILE)")
    rob.add_argument("--parquet", action="store_true",
                     help="also write samples.parquet (pyarrow: pip install 'hydroservo[parquet]'), for large studies")
    rob.add_argument("--t-end", type=_positive_float, default=T_END, help=f"duration of each run [s] (default {T_END})")
    rob.add_argument("--batch", type=_positive_int, default=None, help="plants per Dask task (default 8)")
    rob.add_argument("--params", type=Path, action="append", default=[], metavar="FILE",
                     help="a TOML file of the controllers' parameters, [FMU] tables of name = value (repeatable)")
    tune = sub.add_parser("tune", help="tune one controller with the equal budget (differential evolution)")
    tune.add_argument("--controller", required=True, metavar="NAME|PATH", help=CONTROLLER_HELP)
    tune.add_argument("--map", type=Path, default=None, metavar="FILE", help=MAP_HELP)
    tune.add_argument("--space", type=Path, default=None, metavar="FILE",
                      help="a TOML of name = {low = ..., high = ..., scale = \"linear\"|\"log\"}: the parameters to "
                           "search (default: the registry's, or a foreign FMU's Real parameters with a finite range)")
    tune.add_argument("--run-timeout", type=_positive_float, default=None, metavar="S", help=TIMEOUT_HELP)
    tune.add_argument("--objective", default="MPA", help="a run criterion (APA, MPA, WPA, SAT; default MPA)")
    tune.add_argument("--budget-per-dim", type=_positive_int, default=None, metavar="K",
                      help="evaluations per tunable parameter for each seed (default 20): the same effort per "
                           "dimension for every controller")
    tune.add_argument("--budget", type=_positive_int, default=None, metavar="N",
                      help="evaluations for each seed in all, in place of --budget-per-dim")
    tune.add_argument("--plants", type=_natural, default=8,
                      help="plants of the robustness spec per candidate (default 8; 0: the nominal plant only); as "
                           "many again are held out")
    tune.add_argument("--seeds", type=_positive_int, default=3, help="optimiser seeds (default 3): --seed, --seed + 1, ...")
    tune.add_argument("--seed", type=_seed, default=0, help="the first optimiser seed (default 0)")
    tune.add_argument("--plant-seed", type=_seed, default=None,
                      help="seed of the search and held-out plants, the same for every controller (default 20261)")
    tune.add_argument("--scheduler", default=None,
                      help="a Dask scheduler's address; 'none' runs in this process; default: a local Dask cluster")
    tune.add_argument("--workers", type=_positive_int, default=None, help="processes of the local Dask cluster")
    tune.add_argument("--out", type=_output_folder, default=Path("out") / "tune", help="output folder (default out/tune)")
    tune.add_argument("--t-end", type=_positive_float, default=T_END, help=f"duration of each run [s] (default {T_END})")
    describe = sub.add_parser("describe", help="print markdown tables of the variables of FMUs")
    describe.add_argument("fmus", nargs="+", type=Path)
    return p


def progress_bar(stream=None, unit: str = "", every: float = 5.0):
    """A progress callback ``show(done, total)``: on a terminal a bar redrawn in place; otherwise one line at most
    every ``every`` seconds with the count, the rate and the time left (none for what ends sooner, and a last line
    at the end after any other).  ``stream``: sys.stderr as it is when the callback is made (not when this module
    was imported: a notebook or a caller's redirect_stderr replaces it).

    Returns
    -------
    callable
    """
    import time
    stream = sys.stderr if stream is None else stream
    tty = stream.isatty()
    first, last = {}, {"t": None, "shown": False}

    def show(done: int, total: int) -> None:
        now = time.perf_counter()
        first.setdefault("t", now)
        first.setdefault("done", done)
        if last["t"] is None:
            last["t"] = now  # the first line after ``every`` seconds: a short run shows none
        elapsed, progressed = now - first["t"], done - first["done"]
        text = f"{100 * done / total:5.1f} % {done}/{total} {unit or 'steps'}"
        if elapsed > 0.5 and progressed > 0:
            rate = progressed / elapsed
            left = (total - done) / rate
            text += (f", {rate:.3g} {unit or 'steps'}/s, " +
                     (f"{left / 60:.1f} min left" if left >= 60 else f"{left:.0f} s left"))
        if tty:
            width = 30
            filled = int(width * done / total)
            stream.write(f"\r[{'#' * filled}{' ' * (width - filled)}] {text}".ljust(90))
            if done == total:
                stream.write("\r" + " " * 90 + "\r")
        elif (done == total and last["shown"]) or (done < total and now - last["t"] >= every):
            stream.write(f"progress: {text}\n")
            last["t"], last["shown"] = now, True
        stream.flush()
    return show


def parameters_of(assignments, scenario: Scenario) -> dict:
    """``--set`` and ``--params`` values, each checked against its FMU's declared type and range before anything
    runs.

    Parameters
    ----------
    assignments : iterable of tuple
        (fmu, name, text) from ``--set``, or (fmu, name, text, file) from a ``--params`` file.

    Returns
    -------
    dict
        ``{FMU: {name: value}}``, each value of the variable's type.
    """
    participants = {s.name: s for s in scenario.participants()}
    out: dict = {}
    for fmu, name, text, *source in assignments:
        where = f"--params {source[0]}: {fmu}.{name}" if source else f"--set {fmu}.{name}"
        participant = participants.get(fmu)
        if participant is None:
            raise UsageError(f"{where}: no FMU named {fmu!r} in the loop ({', '.join(participants)})")
        variables = participant.variables if hasattr(participant, "variables") else participant.info.by_name
        var = variables.get(name)
        if var is None or var.causality != "parameter":
            known = ", ".join(sorted(n for n, v in variables.items() if v.causality == "parameter"))
            raise UsageError(f"{where}: {fmu} has no parameter {name!r} (its parameters: {known})")
        items = enumeration_items(var) if hasattr(var, "declaredType") else _core_items(var)
        shown = f"{where}={text}" if not source else f"{where} = {text}"
        try:
            value = coerce(var.type, f"{fmu}.{name}", text, items)
        except ValueError as err:
            raise UsageError(f"{shown}: {err} ({var.type} parameter of {fmu})") from None
        low, high = declared_range(var)
        if var.type == "Real" and not math.isfinite(value):
            raise UsageError(f"{shown}: {fmu}.{name} = {value} is not a finite number")
        if var.type in ("Real", "Integer") and low is not None and not low <= value <= high:
            unit = f" {var.unit}" if getattr(var, "unit", "") not in ("", "1", None) else ""
            raise UsageError(f"{shown}: {value!r}{unit} lies outside the physical range of "
                             f"{fmu}.{name}, [{low:.10g}, {high:.10g}]{unit}")
        out.setdefault(fmu, {})[name] = value
    return out


def file_assignments(paths) -> list:
    """The entries of ``--params`` files, as :func:`parameters_of` takes them.

    Returns
    -------
    list of tuple
    """
    from .parameter_files import ParameterFileError, assignments
    try:
        return assignments(paths)
    except ParameterFileError as err:
        raise UsageError(str(err)) from None


def checked_parameters(paths, contenders, engine: str, fmu_dir: Path, allowed=None, plant=None) -> dict:
    """``--params`` files for a study of several controllers: every entry checked against the FMU it names, in a
    loop of the first controller that has that FMU (the Plant and the Reference are in every loop).

    Parameters
    ----------
    contenders : list of hydrostudies.contenders.Contender
    allowed : collection of str, optional
        The FMUs a file may set (all of the loops' by default).
    plant : hydrostudies.plants.ForeignPlant, optional
        A foreign plant in the loops (its own parameters, for a ``[Plant]`` table).

    Returns
    -------
    dict
        FMU -> name -> value.
    """
    entries = file_assignments(paths)
    out: dict = {}
    for entry in entries:
        fmu = entry[0]
        if allowed is not None and fmu not in allowed:
            raise UsageError(f"--params {entry[3]}: [{fmu}] cannot be set here (only {', '.join(sorted(allowed))})")
        owner = next((c for c in contenders if c.fmu == fmu), contenders[0])
        scenario = Scenario.of(owner, "sine", fmu_dir=fmu_dir, engine=engine,
                               plant=plant.plain() if plant is not None else None)
        for key, values in parameters_of([entry], scenario).items():
            out.setdefault(key, {}).update(values)
    return out


def _core_items(var) -> dict | None:
    """An Enumeration of the core's table (``"0 = linear, 1 = lugre"``) as items, name -> value."""
    if var.type != "Enumeration" or not var.choices:
        return None
    return {pair.split(" = ")[1]: int(pair.split(" = ")[0]) for pair in var.choices.split(", ")}


def _contender(text: str, map_file: Path | None = None, space_file: Path | None = None):
    """``--controller NAME|PATH`` (with ``--map`` and ``--space``) as a contender; a bad one a usage error."""
    from .contenders import ContenderError, resolve
    try:
        return resolve(text, map_file, space_file)
    except ContenderError as err:
        raise UsageError(str(err)) from None


def _plant(args, contenders):
    """``--plant PATH`` (with ``--plant-map FILE``) as a foreign plant wired to every contender, or None (ours);
    a bad one a usage error."""
    from .plants import PlantError, check_wiring, resolve
    if args.plant is None:
        if args.plant_map is not None:
            raise UsageError(f"--plant-map {args.plant_map}: a port map is for a --plant FMU, and none is given")
        return None
    try:
        plant = resolve(args.plant, args.plant_map)
        check_wiring(plant, contenders)
    except PlantError as err:
        raise UsageError(str(err)) from None
    return plant


def _bench(args):
    """The contenders of a study's repeated ``--controller``, each with the ``--map`` that follows it (every
    registered one where none is given)."""
    from .contenders import ContenderError, bench
    try:
        return bench(args.controller or ())
    except ContenderError as err:
        raise UsageError(str(err)) from None


def record_run(plain: dict, csv_path: str, show_progress: bool) -> dict:
    """One recorded run of ``Scenario(**plain)``: the CSV and its sidecar as it goes, the summary at the end.

    It is what ``cosim run`` does, here or in a sandbox (a foreign controller): plain data in and out.

    Returns
    -------
    dict
        ``result`` (the summary), or ``error``, ``rows`` and, for an interruption, ``signal``.
    """
    scenario = Scenario(**plain)
    path = Path(csv_path)
    sink, summary = rec_io.CsvSink(path, scenario.describe(), PACKAGES), SummarySink()
    try:
        # the rows go to disk and into the summary as they come: nothing of the run is held
        scenario.simulation().run(scenario.t_end, record=(), sinks=[sink, summary],
                                  progress=progress_bar() if show_progress else None)
    except Interrupted as err:
        return {"error": str(err), "rows": sink.rows, "signal": int(err.signal)}
    except CoSimulationError as err:
        from .failures import crash_kind
        return {"error": str(err), "rows": sink.rows, "status": crash_kind(str(err), scenario.controller_fmu)}
    from .robustness import reference_period
    result = summary.result()
    result["status"], result["status_figure"] = summary.status(reference_period(scenario.parameters,
                                                                                scenario.reference))
    rec_io.add_summary(path, result)
    return {"result": result}


def _kept_after_crash(csv_path: Path, simulation, scenario: Scenario, error: str) -> int:
    """After a sandboxed run died: the CSV without a torn last row, and a sidecar that records the failure.

    Returns
    -------
    int
        The rows kept.
    """
    rows = 0
    if csv_path.exists():
        data = csv_path.read_bytes()
        whole = data[:data.rfind(b"\n") + 1]
        if whole != data:
            csv_path.write_bytes(whole)
        rows = max(whole.count(b"\n") - 1, 0)
    meta = {"step_size": scenario.step_size, "t_end": scenario.t_end, "scheme": scenario.scheme,
            "order": list(scenario.names), "fmus": {}}
    rec_io.write_sidecar(csv_path, simulation.signals, meta, scenario.describe(), error, packages=PACKAGES)
    return rows


def run(args) -> int:
    """``cosim run``.

    Returns
    -------
    int
        The exit status.
    """
    contender = _contender(args.controller, args.map)
    plant = _plant(args, [contender])
    options = dict(t_end=args.t_end, step_size=args.step_size, scheme=args.scheme, fmu_dir=args.fmu_dir,
                   engine=args.engine, plant=plant.plain() if plant is not None else None)
    reference, duty = args.reference, None
    if reference not in REFERENCES:  # a duty cycle from a file
        from . import duty_cycle
        try:
            duty = duty_cycle.read(Path(reference))
        except duty_cycle.DutyCycleError as err:
            raise UsageError(str(err)) from None
        reference = duty.name
        options.update(reference_table=duty.parameters(), reference_file=duty.describe())
    elif args.check_feasible:
        raise UsageError("--check-feasible checks a --reference FILE; sine and step are feasible by design")
    base = Scenario.of(contender, reference, **options)
    scenario = Scenario.of(contender, reference, **options,
                           parameters=parameters_of([*file_assignments(args.params), *args.set], base))
    if duty is not None and args.check_feasible:
        from fmus.plant import PLANT
        from . import duty_cycle
        values = {**(PLANT.defaults() if plant is None else {k: v[0] for k, v in plant.parameters.items()}),
                  **scenario.parameter_sets()["Plant"]}
        missing = [k for k in duty_cycle.VALVE if k not in values]
        if missing:
            raise UsageError(f"--check-feasible: the plant {plant.name} has no parameter {missing[0]} (the check reads "
                             f"its valve and cylinder: {', '.join(duty_cycle.VALVE)})")
        try:
            duty.check_feasible(values)
        except duty_cycle.DutyCycleError as err:
            raise UsageError(str(err)) from None
    h = args.step_size
    n_whole = round(args.t_end / h)
    if n_whole < 1 or abs(n_whole * h - args.t_end) > 1e-9 * max(1.0, args.t_end):
        raise UsageError(f"--step-size {h:g} s does not divide --t-end {args.t_end:g} s into whole steps "
                         f"({args.t_end / h:.6g} of them)")
    simulation = scenario.simulation()
    n_steps = simulation.grid(scenario.t_end)[0]
    if n_steps > MAX_STEPS:
        raise UsageError(f"--t-end {args.t_end:g} s at --step-size {args.step_size:g} s is {n_steps:.3g} steps; a run "
                         f"can have at most {MAX_STEPS:.0e} (its CSV alone would fill a disk)")
    csv_path = args.out / f"{scenario.label}.csv"
    rec_io.check_writable(csv_path)
    if scenario.foreign:
        from . import isolation
        try:
            outcome = isolation.call(record_run, scenario.plain(), str(csv_path), n_steps > 2000,
                                     who=scenario.who, timeout=args.run_timeout)
        except isolation.RunFailed as err:
            kept = _kept_after_crash(csv_path, simulation, scenario, str(err))
            print(f"error: {err}; kept {kept} rows in {csv_path} (its sidecar says it is incomplete; status: "
                  f"{err.status})", file=sys.stderr)
            return 1
    else:
        outcome = record_run(scenario.plain(), str(csv_path), n_steps > 2000)
    if "signal" in outcome:
        print(f"error: {outcome['error']}; kept {outcome['rows']} rows in {csv_path} (its sidecar says it is "
              "incomplete)", file=sys.stderr)
        return 128 + outcome["signal"]
    if "error" in outcome:
        kept = f"; kept {outcome['rows']} rows in {csv_path}" if outcome["rows"] else ""
        print(f"error: {outcome['error']}{kept} (status: {outcome['status']})", file=sys.stderr)
        return 1
    result = outcome["result"]
    if args.plot:
        from .plots import plot_run
        plot_run(rec_io.read(csv_path), args.out, scenario.label)
    print(f"{scenario.label}: APA {1e3 * result['max_error']:.4g} mm, MPA {1e3 * result['mean_error']:.4g} mm, "
          f"RMS error {1e3 * result['rms_error']:.4g} mm (entire run), "
          + (f"max |x_v| {1e3 * result['max_spool_opening']:.3f} mm" if math.isfinite(result["max_spool_opening"])
             else "max |x_v| not measured (the plant gives no x_v and x_v_max)")
          + f"{' (saturated)' if result['spool_saturated'] else ''}, wall {result['wall_time']:.2f} s, "
          f"real-time factor {result['real_time_factor']:.1f} -> {csv_path}")
    print(f"status: {result['status']}" + (f" {result['status_figure']}" if result["status_figure"] else ""))
    return 0


def _references(given: list[str]) -> tuple[tuple, dict, dict]:
    """The references of a study: the names given, or the built-in two; a CSV's table and its description by its
    name (hydrostudies.duty_cycle).

    Returns
    -------
    tuple
        (names, tables, files)
    """
    from . import duty_cycle
    names, tables, files = [], {}, {}
    for text in given or list(REFERENCES):
        if text in REFERENCES:
            name = text
        else:
            try:
                cycle = duty_cycle.read(Path(text))
            except duty_cycle.DutyCycleError as err:
                raise UsageError(str(err)) from None
            name = cycle.name
            if name in REFERENCES:
                raise UsageError(f"--reference {text}: its name {name!r} is a built-in reference's; rename the file")
            tables[name], files[name] = cycle.parameters(), cycle.describe()
        if name in names:
            raise UsageError(f"--reference {text}: given twice")
        names.append(name)
    return tuple(names), tables, files


class Terminated(KeyboardInterrupt):
    """A signal that ends a study as Ctrl-C does (``signal``: its number)."""

    def __init__(self, number: int):
        super().__init__(signal.Signals(number).name)
        self.signal = number


def _terminated(number, frame):
    # the Dask client may be waiting in distributed's sync(), whose cancellation after an interruption logs a
    # NameError of its own through tornado (distributed.utils.sync): the study ends cleanly, and says so once
    logging.getLogger("tornado.application").setLevel(logging.CRITICAL)
    raise Terminated(number)


def robustness(args) -> int:
    """``cosim robustness``.

    Returns
    -------
    int
        The exit status.
    """
    from .robustness import BATCH, Spec, Study, StudyError, study
    contenders = _bench(args)
    plant = _plant(args, contenders)
    parameters = checked_parameters(args.params, contenders, args.engine, args.fmu_dir,
                                    allowed={c.fmu for c in contenders}) if args.params else {}
    # SIGTERM (a scheduler's, a kill) ends the study as Ctrl-C does, and both alike: the cluster shut down (no
    # worker, semaphore or socket left behind), the finished rows kept, and one line saying so
    previous = {number: signal.signal(number, _terminated) for number in (signal.SIGTERM, signal.SIGINT)}
    try:
        spec = Spec.read(args.spec, plant)
        references, tables, files = _references(args.reference)
        plan = Study(spec, args.samples, args.seed, args.engine, args.fmu_dir, args.t_end, controllers=contenders,
                     design=args.design, parameters=parameters, run_timeout=args.run_timeout,
                     references=references, reference_tables=tables, reference_files=files, plant=plant)
        summary = study(plan, args.out, resume=args.resume, scheduler=args.scheduler, workers=args.workers,
                        batch=args.batch or BATCH, progress=progress_bar(unit="plants"), parquet=args.parquet)
    except StudyError as err:
        raise UsageError(str(err)) from None
    except KeyboardInterrupt as err:
        number = getattr(err, "signal", signal.SIGINT)
        by = "the user" if number == signal.SIGINT else signal.Signals(number).name
        print(f"error: interrupted by {by}; the finished samples are in {args.out / 'samples.csv'} "
              f"(continue with --resume)", file=sys.stderr)
        return 128 + number
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    cells = summary["controllers"]
    labels = {c.key: c.label for c in contenders}
    failed = ", ".join(f"{labels[c]} " + " / ".join(f"{cells[c][r]['failures']}" for r in cells[c]) for c in cells)
    print(f"robustness: {summary['plants']} plants, {summary['runs']} runs in {summary['wall_time']:.1f} s; failed "
          f"runs ({' / '.join(next(iter(cells.values())))}): {failed}; report: {args.out / 'report.md'}")
    return 0


def tuned_values(folder: Path, contenders, engine: str, fmu_dir: Path) -> dict:
    """``--tuned DIR``: controller -> its tuned values, from every DIR/<controller>.toml, checked.

    Returns
    -------
    dict
    """
    if not folder.is_dir():
        raise UsageError(f"--tuned {folder}: no such folder (cosim tune --out writes one)")
    out = {}
    for c in contenders:
        path = folder / f"{c.key}.toml"
        if path.exists():
            values = checked_parameters([path], [c], engine, fmu_dir, allowed={c.fmu})
            out[c.key] = values.get(c.fmu, {})
    if not out:
        raise UsageError(f"--tuned {folder}: holds no <controller>.toml ({', '.join(f'{c.key}.toml' for c in contenders)})")
    return out


def tune(args) -> int:
    """``cosim tune``.

    Returns
    -------
    int
        The exit status.
    """
    from .tune import TuneError, Tuning, tune as run_tuning
    contender = _contender(args.controller, args.map, args.space)
    try:
        from .tune import BUDGET_PER_DIM, PLANT_SEED
        if args.budget is not None and args.budget_per_dim is not None:
            raise UsageError("--budget and --budget-per-dim: give one (a total, or evaluations per dimension)")
        tuning = Tuning(contender, args.objective, args.budget, args.plants, args.seed, args.t_end,
                        run_timeout=args.run_timeout, budget_per_dim=args.budget_per_dim or BUDGET_PER_DIM,
                        seeds=args.seeds, plant_seed=PLANT_SEED if args.plant_seed is None else args.plant_seed)
        result = run_tuning(tuning, args.out, args.scheduler, args.workers, progress=progress_bar(unit="candidates"))
    except TuneError as err:
        raise UsageError(str(err)) from None
    except KeyboardInterrupt:
        print("error: interrupted by the user; nothing was written", file=sys.stderr)
        return 130

    def text(x):
        return f"{1e3 * x:.4g} mm" if math.isfinite(x) and args.objective != "SAT" else (
            f"{x:.4g}" if math.isfinite(x) else "infeasible")
    held = result["checks"].get("held_out_plants")
    held_text = (f"; held-out plants {text(held['default']['objective'])} -> {text(held['tuned']['objective'])}"
                 if held else "")
    spread = result["spread"]["search"]
    chosen = "the published values kept" if result["kept_published"] else f"seed {result['chosen_seed']} chosen"
    print(f"tune {contender.label}: {args.objective} {text(result['objective_default'])} -> "
          f"{text(result['objective_tuned'])} in {result['evaluations']} evaluations ({result['seeds_count']} seeds "
          f"of {result['budget']}: {text(spread[0])} to {text(spread[1])}, "
          f"{chosen})"
          f"{held_text}; {args.out / (contender.key + '.toml')}")
    return 0


def compare(args) -> int:
    """``cosim compare``.

    Returns
    -------
    int
        The exit status.
    """
    from .compare import PLANTS, claims, compare as run_comparison, split_tuned
    contenders = _bench(args)
    plant = _plant(args, contenders)
    if plant is not None and args.plants:
        raise UsageError(f"--plants {args.plants}: the paired study draws our Plant's parameters; with --plant "
                         f"{args.plant} compare runs the nominal plant, and cosim robustness --plant --spec FILE "
                         "draws the plant's own")
    plants = (0 if plant is not None else PLANTS) if args.plants is None else args.plants
    for text in args.reference:
        if text in REFERENCES:
            raise UsageError(f"--reference {text}: compare runs the paper's sine and step always; --reference adds a "
                             "CSV duty cycle")
    _, tables, files = _references(args.reference) if args.reference else ((), {}, {})
    parameters = checked_parameters(args.params, contenders, args.engine, args.fmu_dir, plant=plant) \
        if args.params else {}
    tuned = tuned_values(args.tuned, contenders, args.engine, args.fmu_dir) if args.tuned is not None else None
    table, results = run_comparison(args.out, args.jobs, args.fmu_dir, progress=progress_bar(unit="runs"),
                                    engine=args.engine, controllers=contenders,
                                    parameters=parameters, tuned=tuned, run_timeout=args.run_timeout,
                                    plants=plants, seed=args.seed, plant=plant, reference_tables=tables,
                                    reference_files=files, figures=args.figures)
    failed = [r for r in results if r["error"]]
    published, tuned_table = split_tuned(table)
    verdicts = claims(published)
    text = f"{sum(v['reproduced'] for v in verdicts)} of {len(verdicts)} claims of the paper reproduced"
    if not verdicts:  # they compare BS2, BS1 and PI: without one of them there is nothing to judge
        text = "the paper's claims not judged (they need PI, BS1 and BS2 among the controllers)"
    if plant is not None:
        text = f"on the plant {plant.name} (the paper's claims are about its own plant)"
    elif tuned_table:
        again = claims({c: tuned_table.get(c, v) for c, v in published.items()})
        text += f" ({sum(v['reproduced'] for v in again)} with the tuned gains)"
    labels = list(dict.fromkeys(r["label"] for r in results))
    print(f"compared {', '.join(labels)} in {len(results)} runs; {text}; report: {args.out / 'report.md'}")
    for r in failed:
        print(f"error: {r['job']}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


def _check_fmu(path: Path, where: str) -> None:
    """Refuse, naming it, a file that is no FMU: missing, not a zip archive, or without a modelDescription.xml."""
    import zipfile
    if not path.is_file():
        raise UsageError(f"{where} {path}: no such file" if not path.exists() else f"{where} {path}: not a file")
    if not zipfile.is_zipfile(path):
        raise UsageError(f"{where} {path}: not an FMU (an FMU is a zip archive; this file is not one)")
    with zipfile.ZipFile(path) as archive:
        if "modelDescription.xml" not in archive.namelist():
            raise UsageError(f"{where} {path}: not an FMU (its archive has no modelDescription.xml)")


def main(argv=None) -> int:
    """The command line: one line on stderr and a non-zero status for every failure, never a traceback.

    Returns
    -------
    int
        The exit status.
    """
    try:
        args = parser().parse_args(_joined(list(sys.argv[1:] if argv is None else argv)))
        if args.command == "run":
            return run(args)
        if args.command == "compare":
            return compare(args)
        if args.command == "robustness":
            return robustness(args)
        if args.command == "tune":
            return tune(args)
        from cosim.describe import tables
        for path in args.fmus:
            _check_fmu(path, "describe")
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
