"""A catalogue of bad input, generated from the modelDescriptions, each case run in a forked process.

A case is a short script of FMI calls (through fmpy's low-level API) or a command line.  It
runs in a child forked from the test process, with a time limit, and reports what happened:
the first call that did not return fmi2OK and the messages the FMU logged, whether any call
that returned fmi2OK left a non-finite output, or, for a command line, the exit status and
what it printed.  The parent kills a child that runs past its limit: that is a hang.

Forking per case keeps the cases independent (a crash or a hang costs one case) at a few
milliseconds each, against the second it costs to start a Python process.
"""
from __future__ import annotations

import contextlib
import ctypes
import importlib
import io
import json
import math
import os
import select
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

FMI2_OK, FMI2_ERROR, FMI2_FATAL = 0, 3, 4
INT32 = (-2 ** 31, 2 ** 31 - 1)
BAD_STRINGS = ("", "x", "nan", "inf -inf", "1e308 -1e308 1e308", "0,,1", "0 1 2 3 4 5 6 7 8 9 10 " * 30)
STEP = 1e-3


@dataclass(frozen=True)
class Case:
    """FMI calls on one FMU: ``calls`` are (function, *arguments), ``culprit`` the text the error must name.

    ``legal`` cases use values within every declared range: they may succeed (with finite
    outputs) or fail with a named error, but never hang or return a non-finite output with fmi2OK.
    """

    name: str
    fmu: str
    calls: tuple
    culprit: str
    legal: bool = False


@dataclass(frozen=True)
class CommandLine:
    """``cosim`` arguments; it must exit non-zero with one line naming ``culprit`` and no traceback."""

    name: str
    argv: tuple
    culprit: str
    prepare: tuple = field(default=())  # (kind, path, source) files to make first, in the case's folder
    exit: int | None = None             # the exit status wanted (2: a bad command line), or any non-zero


def _bad_reals(v) -> list[float]:
    """Not a number, infinities, and beyond each bound it has (a side no physics bounds declares none)."""
    lo = -math.inf if v.min is None else float(v.min)
    hi = math.inf if v.max is None else float(v.max)
    values = [math.nan, math.inf, -math.inf, 1e300, -1e300]
    values += [lo - max(1.0, abs(lo))] if math.isfinite(lo) else []
    values += [hi + max(1.0, abs(hi))] if math.isfinite(hi) else []
    seen, out = set(), []
    for x in values:
        if (not math.isfinite(x) or not lo <= x <= hi) and repr(x) not in seen:
            seen.add(repr(x))
            out.append(x)
    return out


def _start_value(v):
    if v.type == "Real":
        return float(v.start)
    if v.type in ("Integer", "Enumeration"):
        return int(v.start)
    return v.start


def fmu_cases(path: Path, set_name: str) -> list[Case]:
    """Every case for one FMU, generated from its modelDescription.

    Returns
    -------
    list of Case
    """
    md = read_model_description(str(path))
    model = md.coSimulation.modelIdentifier
    fmu = str(path)
    cases = []

    def add(what, calls, culprit, legal=False):
        cases.append(Case(f"{set_name}/{model}: {what}", fmu, tuple(calls), culprit, legal))

    init = [("init",)]
    steps = [("step", k * STEP, STEP) for k in range(3)]
    for v in md.modelVariables:
        kind = v.causality
        if kind == "parameter" and v.type == "Real":
            for x in _bad_reals(v):
                add(f"parameter {v.name} = {x!r}", [("set", v.name, x), *init, *steps], v.name)
            add(f"parameter {v.name} set after initialisation", [*init, ("set", v.name, _start_value(v))], v.name)
            for corner in (float(v.min), float(v.max)):
                add(f"parameter {v.name} = {corner!r} (its bound)",
                    [("set", v.name, corner), *init, *[("step", k * 0.01, 0.01) for k in range(5)]], v.name,
                    legal=True)
        elif kind == "parameter" and v.type in ("Integer", "Enumeration"):
            lo, hi = int(v.min if v.min is not None else v.declaredType.items[0].value), \
                int(v.max if v.max is not None else v.declaredType.items[-1].value)
            for x in sorted(x for x in {lo - 1, hi + 1, *INT32} if not lo <= x <= hi):
                add(f"parameter {v.name} = {x}", [("set", v.name, x), *init, *steps], v.name)
            add(f"parameter {v.name} set after initialisation", [*init, ("set", v.name, _start_value(v))], v.name)
        elif kind == "parameter" and v.type == "String":
            for text in BAD_STRINGS:
                add(f"parameter {v.name} = {text[:24]!r}", [("set", v.name, text), *init, *steps], v.name)
            add(f"parameter {v.name} set after initialisation", [*init, ("set", v.name, v.start)], v.name)
        elif kind == "input":
            for x in _bad_reals(v):
                add(f"input {v.name} = {x!r}", [*init, ("step", 0.0, STEP), ("set", v.name, x),
                                                ("step", STEP, STEP)], v.name)
        elif kind == "output":
            add(f"output {v.name} set", [*init, ("set", v.name, 0.0)], v.name)
    for h in (0.0, -STEP, math.nan, math.inf):
        add(f"communication step {h!r}", [*init, ("step", 0.0, h)], "step size")
    # legal steps of any length return within the time limit: with the result or a named error
    sampled = "T_s" in {v.name for v in md.modelVariables}
    for h in (1e2, 1e6, 1e9, 1e300):
        add(f"a step of {h:g} s", [*init, ("step", 0.0, h)], "sample instants" if sampled and h > 1e2 else "",
            legal=not (sampled and h > 1e2))
    if sampled:
        add("1000 s at T_s = 1e-6", [("set", "T_s", 1e-6), *init, ("step", 0.0, 1000.0)], "sample instants")
    add("doStep past the stop time", [("init_stop", 0.0025), *steps], "stop time")
    for tolerance in (math.nan, -1.0, 0.0, math.inf):
        add(f"tolerance {tolerance!r}", [("setup_tolerance", tolerance)], "tolerance")
    for function in ("GetReal", "SetReal", "GetInteger", "SetInteger", "GetBoolean", "SetBoolean", "GetString",
                     "SetString"):
        for missing in ("vr", "value"):
            add(f"fmi2{function} of one value with a null {missing} array", [*init, ("null", function, missing)],
                "null array")
    add("doStep before initialisation", [("step", 0.0, STEP)], "fmi2DoStep")
    add("doStep after terminate", [*init, ("step", 0.0, STEP), ("terminate",), ("step", STEP, STEP)], "fmi2DoStep")
    add("doStep at a skipped communication point", [*init, ("step", 0.0, STEP), ("step", 0.5, STEP)],
        "communication point")
    add("initialisation left twice", [*init, ("exit_init",)], "fmi2ExitInitializationMode")
    return cases


# -- running a case in a forked child -------------------------------------------------------------

def _execute(case: Case) -> dict:
    """In the child: the calls, their statuses and the messages (and any non-finite output after fmi2OK)."""
    from fmpy import calloc, extract, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)
    messages = []

    def logger(env, instance, status, category, message):
        messages.append(message.decode("utf-8", "replace") if message else "")

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    with contextlib.suppress(Exception):
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(callbacks))
    md = _description(case.fmu)
    variables = {v.name: v for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    slave = _UNINSTANTIATED.get(case.fmu)  # a forked child's own copy of the parent's
    if slave is None:
        unzipped = _UNZIPPED.get(case.fmu) or extract(case.fmu)
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="catalogue")
    slave.instantiate(callbacks=callbacks, loggingOn=False)
    result = {"status": FMI2_OK, "call": None, "nonfinite": [], "messages": messages}
    for call, *args in case.calls:
        try:
            if call == "init":
                slave.setupExperiment(startTime=0.0)
                slave.enterInitializationMode()
                slave.exitInitializationMode()
            elif call == "init_stop":
                slave.setupExperiment(startTime=0.0, stopTime=args[0])
                slave.enterInitializationMode()
                slave.exitInitializationMode()
            elif call == "setup_tolerance":
                slave.setupExperiment(tolerance=args[0], startTime=0.0)
            elif call == "null":  # one value asked with a null array of references or of values
                function, missing = args
                f = getattr(slave, f"fmi2{function}")
                vr = (ctypes.c_uint * 1)(0)
                value = (ctypes.c_double * 1)() if "Real" in function else (ctypes.c_int * 1)() \
                    if "String" not in function else (ctypes.c_char_p * 1)()
                f(slave.component, None if missing == "vr" else vr, 1, None if missing == "value" else value)
            elif call == "exit_init":
                slave.exitInitializationMode()
            elif call == "terminate":
                slave.terminate()
            elif call == "sleep":  # for the harness's own test: a call that hangs
                time.sleep(args[0])
            elif call == "step":
                slave.doStep(args[0], args[1])
            elif call == "set":
                v, value = variables[args[0]], args[1]
                if v.type == "Real":
                    slave.setReal([v.valueReference], [value])
                elif v.type in ("Integer", "Enumeration"):
                    slave.setInteger([v.valueReference], [value])
                else:
                    slave.setString([v.valueReference], [value])
        except FMICallException as err:
            result.update(status=int(err.status), call=call)
            break
        if call in ("init", "step") and outputs:
            values = slave.getReal(outputs)
            bad = [vr for vr, x in zip(outputs, values) if not math.isfinite(x)]
            if bad:
                result["nonfinite"].append([call, *args, [v.name for v in md.modelVariables
                                                          if v.valueReference in bad and v.type == "Real"]])
    return result


_UNZIPPED: dict[str, str] = {}
#: per FMU, its binding with every function looked up, not instantiated: fmpy's FMU2Slave() declares 50-odd ctypes
#: functions, each with inspect.signature (3.6 ms); made once in the parent, each forked child instantiates its copy
_UNINSTANTIATED: dict = {}
_DESCRIPTIONS: dict = {}
_WARM: list = []


def _description(fmu: str):
    if fmu not in _DESCRIPTIONS:
        _DESCRIPTIONS[fmu] = read_model_description(fmu)
    return _DESCRIPTIONS[fmu]


def prepare(cases) -> None:
    """Extract each FMU once, in the parent, keep one instance of it stepped there, and its binding to instantiate.

    The children share the folder, and find the FMU's library loaded (and a pythonfmu FMU's
    modules imported) and its functions declared: a case then costs milliseconds.
    """
    from fmpy import extract
    for case in cases:
        if isinstance(case, Case) and case.fmu not in _UNZIPPED:
            _UNZIPPED[case.fmu] = extract(case.fmu)
            md = _description(case.fmu)
            slave = FMU2Slave(guid=md.guid, unzipDirectory=_UNZIPPED[case.fmu],
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="warm")
            slave.instantiate(loggingOn=False)
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            slave.doStep(0.0, STEP)
            _WARM.append(slave)
            _UNINSTANTIATED[case.fmu] = FMU2Slave(guid=md.guid, unzipDirectory=_UNZIPPED[case.fmu],
                                                  modelIdentifier=md.coSimulation.modelIdentifier,
                                                  instanceName="catalogue")


def _run_command_line(case: CommandLine, folder: Path) -> dict:
    """In the child: ``cosim`` with its output captured, in ``folder``."""
    from hydrostudies import cli
    os.chdir(folder)
    for kind, path, source in case.prepare:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        if kind == "file":
            Path(path).write_bytes(source.encode() if isinstance(source, str) else source)
        elif kind == "copy":
            Path(path).write_bytes(Path(source).read_bytes())
        elif kind == "folder_of":
            Path(path).mkdir(parents=True, exist_ok=True)
            for fmu in Path(source).glob("*.fmu"):
                (Path(path) / fmu.name).write_bytes(fmu.read_bytes())
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(list(case.argv))
        except SystemExit as stop:
            code = stop.code if isinstance(stop.code, int) else 1
        except BaseException as exc:  # the command line let an exception escape: a traceback
            import traceback
            traceback.print_exc()
            code = f"escaped {type(exc).__name__}"
    return {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}


def _child(case, folder) -> None:
    """The forked child: run the case, write the report to stdout's replacement, exit."""
    try:
        report = _execute(case) if isinstance(case, Case) else _run_command_line(case, folder)
    except BaseException as exc:  # noqa: BLE001 (reported, judged by the parent)
        report = {"harness": f"{type(exc).__name__}: {exc}"}
    return report


def run_all(cases, timeout: float, folders=None, workers: int = 2) -> list[dict]:
    """Run every case in a forked child, ``workers`` at a time; ``{"hang": True}`` past ``timeout`` s.

    Returns
    -------
    list of dict
        What each child reported, with ``seconds``; ``{"crash": status}`` if one died without reporting.
    """
    prepare(cases)
    reports = [None] * len(cases)
    pending = list(range(len(cases)))[::-1]
    running = {}  # read fd -> (index, pid, started, chunks)
    while pending or running:
        while pending and len(running) < workers:
            index = pending.pop()
            read_end, write_end = os.pipe()
            pid = os.fork()
            if pid == 0:
                os.close(read_end)
                report = _child(cases[index], folders[index] if folders else None)
                with os.fdopen(write_end, "w") as pipe:
                    pipe.write(json.dumps(report, default=repr))
                os._exit(0)
            os.close(write_end)
            running[read_end] = (index, pid, time.perf_counter(), [])
        now = time.perf_counter()
        wait = max(0.0, min(started + timeout - now for _, _, started, _ in running.values()))
        ready, _, _ = select.select(list(running), [], [], wait)
        for fd in ready:
            chunk = os.read(fd, 1 << 16)
            index, pid, started, chunks = running[fd]
            if chunk:
                chunks.append(chunk)
                continue
            os.close(fd)
            del running[fd]
            _, status = os.waitpid(pid, 0)
            text = b"".join(chunks).decode()
            report = json.loads(text) if text else {"crash": status}
            report["seconds"] = time.perf_counter() - started
            reports[index] = report
        now = time.perf_counter()
        for fd, (index, pid, started, _) in list(running.items()):
            if now - started > timeout:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                os.close(fd)
                del running[fd]
                reports[index] = {"hang": True, "seconds": now - started}
    return reports


def main(argv) -> None:
    """``python tests/catalogue.py CASES RESULTS``: run the pickled cases in this lean process.

    Forking from a small process (fmpy, the command line and the FMUs' libraries) costs a
    fraction of forking the test process.
    """
    import pickle
    cases, timeout, folders = pickle.loads(Path(argv[0]).read_bytes())
    lines = [c for c in cases if isinstance(c, CommandLine) and not c.prepare]
    if lines:
        # one case run here first imports what the command line imports as it goes (the FMI binding, the
        # stepper, the recording), so that each child finds it imported: a case then costs some 20 ms, not 100
        import tempfile
        here = os.getcwd()
        with tempfile.TemporaryDirectory() as folder:
            _run_command_line(lines[0], Path(folder))
            os.chdir(here)
    import gc
    gc.freeze()  # the children then copy none of the parent's pages to collect its garbage
    Path(argv[1]).write_bytes(pickle.dumps(run_all(cases, timeout, folders)))


def run_in_server(cases, timeout: float, scratch: Path, folders=None) -> list[dict]:
    """:func:`run_all` in a fresh ``python tests/catalogue.py`` process.

    Returns
    -------
    list of dict
    """
    import pickle
    import subprocess
    import sys
    scratch.mkdir(parents=True, exist_ok=True)
    (scratch / "cases.pkl").write_bytes(pickle.dumps((cases, timeout, folders)))
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(Path(__file__).parent),
                                                        os.environ.get("PYTHONPATH", "")]))
    subprocess.run([sys.executable, __file__, str(scratch / "cases.pkl"), str(scratch / "results.pkl")],
                   check=True, env=env, timeout=3600)
    return pickle.loads((scratch / "results.pkl").read_bytes())


def verdict(case, report: dict) -> str | None:
    """None if the outcome is the one wanted, else what is wrong.

    Returns
    -------
    str or None
    """
    if report.get("hang"):
        return "hang"
    if "crash" in report or "harness" in report:
        return f"the child died: {report}"
    if isinstance(case, CommandLine):
        lines = [line for line in report["stderr"].splitlines() if line.strip()]
        if "Traceback" in report["stderr"] or "escaped" in str(report["code"]):
            return f"traceback: {report['stderr'][-400:]}"
        if report["code"] in (0, None):
            return f"exit status {report['code']}"
        if len(lines) != 1 or not lines[0].startswith("error:"):
            return f"not one error line: {lines}"
        if case.exit is not None and report["code"] != case.exit:
            return f"exit status {report['code']} (wanted {case.exit}): {lines[0]}"
        if case.culprit not in lines[0]:
            return f"does not name {case.culprit!r}: {lines[0]}"
        return None
    if report["nonfinite"]:
        return f"non-finite outputs with fmi2OK: {report['nonfinite']}"
    if case.legal and report["status"] == FMI2_OK:
        return None
    if report["status"] != FMI2_ERROR:
        return f"status {report['status']} from {report['call']} (wanted fmi2Error)"
    text = " | ".join(report["messages"])
    if case.legal and text.strip():  # a legal corner the model cannot run: any message that says why
        return None
    if case.culprit not in text:
        return f"messages do not name {case.culprit!r}: {text[:300]}"
    return None


if __name__ == "__main__":
    import sys

    import catalogue  # the module the cases were pickled from, not this __main__
    catalogue.main(sys.argv[1:])
