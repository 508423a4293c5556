"""A fixed-step co-simulation master for FMI 2.0 co-simulation FMUs.

The master knows FMUs and signal names, nothing of what they model:

* every input is connected to the one output of another FMU that has the
  same name (an input with no such output keeps its start value; an input
  with two candidate outputs is an error);
* all FMUs advance with one fixed communication step, in a fixed order;
* every output of every FMU is recorded at every communication point.

Coupling schemes
----------------
``"gauss-seidel"`` (default) steps the FMUs in the order given.  An FMU's
inputs take the values its sources had at the start of the step, with one
exception: an output declared ``variability="discrete"`` by an FMU that
comes earlier in the order (a sampled controller's zero-order-held command,
computed in that FMU's ``doStep`` from its inputs at the start of the step)
takes effect in the same step.  For the order reference, controller, plant
this is the usual sampled-data loop with zero computation delay: at t_k the
controller samples y(t_k) and y_r(t_k) and the plant is driven by the new
command over [t_k, t_k+1].

``"jacobi"`` steps every FMU on the values of the previous communication
point, as parallel masters do (libcosim's fixed-step algorithm among them);
the sampled command then reaches the plant one step later.

Recording
---------
Row k holds the signals at t_k.  A discrete output is recorded at the
communication point from which it drives its consumers (in Gauss-Seidel the
command computed at t_k is in row k; the last row repeats the held value).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import time
import weakref
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE)

SCHEMES = ("gauss-seidel", "jacobi")
STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


class CoSimulationError(RuntimeError):
    """An FMU refused a call.  ``recording`` holds the rows completed before it."""

    def __init__(self, fmu: str, time: float, message: str, recording=None, status: int | None = None):
        super().__init__(f"{fmu} at t = {time:g} s: {message}")
        self.fmu, self.time, self.message, self.recording, self.status = fmu, time, message, recording, status


def cache_dir() -> Path:
    """Where extracted FMUs are kept (``$HYDROSERVO_CACHE`` or ~/.cache/hydroservo)."""
    root = os.environ.get("HYDROSERVO_CACHE") or Path.home() / ".cache" / "hydroservo"
    return Path(root) / "fmus"


def extract_cached(path: Path) -> Path:
    """Extract ``path`` once per content into the cache and return the folder.

    Reusing one folder per FMU lets the FMUs keep files they write next to
    their sources (numba's compiled-code cache) from run to run.
    """
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    target = cache_dir() / f"{Path(path).stem}-{digest}"
    if (target / ".complete").exists():
        return target
    tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    with zipfile.ZipFile(path) as zf:
        zf.extractall(tmp)
    (tmp / ".complete").touch()
    try:
        tmp.rename(target)
    except OSError:  # another process was faster
        shutil.rmtree(tmp, ignore_errors=True)
    return target


@dataclass
class Signal:
    """A recorded output: FMU instance, variable name and unit."""

    fmu: str
    name: str
    unit: str
    discrete: bool


class Slave:
    """One FMU instance, driven through the raw FMI 2.0 C functions."""

    def __init__(self, name: str, path: Path, parameters: dict | None = None, logger=None):
        self.name = name
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        if self.md.coSimulation is None:
            raise ValueError(f"{self.path} is not a co-simulation FMU")
        self.guid = self.md.guid
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.inputs = [v for v in self.md.modelVariables if v.causality == "input" and v.type == "Real"]
        self.parameters = dict(parameters or {})
        for key in self.parameters:
            var = self.variables.get(key)
            if var is None or var.causality != "parameter":
                raise ValueError(f"{name}: {key} is not a parameter of {self.path.name}")
        self.messages: list[tuple[int, str]] = []
        self._logger = logger
        self.fmu = None
        self.fatal = False

    def defaults(self) -> dict:
        """Start values of the parameters as the model description declares them."""
        values = {}
        for v in self.md.modelVariables:
            if v.causality == "parameter" and v.start is not None:
                values[v.name] = float(v.start) if v.type == "Real" else v.start
        return values

    # -- life cycle ---------------------------------------------------------
    def instantiate(self, start_time: float, stop_time: float) -> None:
        unzipdir = extract_cached(self.path)
        self.fmu = FMU2Slave(guid=self.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name)
        self._callbacks = _callbacks_for(self)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        dll = self.fmu.dll
        self._c = self.fmu.component
        p, d, n, i = ctypes.c_void_p, ctypes.c_double, ctypes.c_size_t, ctypes.c_int
        self._do_step = _raw(dll, "fmi2DoStep", [p, d, d, i])
        self._get_real = _raw(dll, "fmi2GetReal", [p, p, n, p])
        self._set_real = _raw(dll, "fmi2SetReal", [p, p, n, p])
        self._set = {"Real": (_raw(dll, "fmi2SetReal", [p, p, n, p]), ctypes.c_double, float),
                     "Integer": (_raw(dll, "fmi2SetInteger", [p, p, n, p]), ctypes.c_int, int),
                     "Boolean": (_raw(dll, "fmi2SetBoolean", [p, p, n, p]), ctypes.c_int, lambda x: int(bool(x))),
                     "String": (_raw(dll, "fmi2SetString", [p, p, n, p]), ctypes.c_char_p, lambda x: str(x).encode())}
        self._set["Enumeration"] = self._set["Integer"]
        self.out_vr = (ctypes.c_uint32 * len(self.outputs))(*[v.valueReference for v in self.outputs])
        self._check(_raw(dll, "fmi2SetupExperiment", [p, i, d, d, i, d])(self._c, 0, 0.0, start_time, 1, stop_time),
                    "fmi2SetupExperiment", start_time)
        self._check(_raw(dll, "fmi2EnterInitializationMode", [p])(self._c), "fmi2EnterInitializationMode",
                    start_time)
        for key, value in self.parameters.items():
            self.set(key, value, start_time)

    def set(self, name: str, value, t: float) -> None:
        """Set one variable by name (Real, Integer, Boolean or String)."""
        var = self.variables[name]
        function, ctype, convert = self._set[var.type]
        status = function(self._c, (ctypes.c_uint32 * 1)(var.valueReference), 1, (ctype * 1)(convert(value)))
        self._check(status, f"setting {name} = {value!r}", t)

    def exit_initialization(self, t: float) -> None:
        self._check(_raw(self.fmu.dll, "fmi2ExitInitializationMode", [ctypes.c_void_p])(self._c),
                    "fmi2ExitInitializationMode", t)

    def free(self) -> None:
        """Terminate and free the instance; after fmi2Fatal the standard allows no further call."""
        if self.fmu is not None and not self.fatal:
            try:
                self.fmu.fmi2Terminate(self._c)
                self.fmu.freeInstance()
            except Exception:
                pass
        self.fmu = None

    # -- errors ---------------------------------------------------------------
    def log(self, status: int, text: str) -> None:
        self.messages.append((status, text))
        if self._logger is not None:
            self._logger(self.name, status, text)

    def _check(self, status: int, what: str, t: float) -> None:
        if status > 1:  # Discard, Error, Fatal
            raise self.error(status, what, t)

    def error(self, status: int, what: str, t: float) -> CoSimulationError:
        self.fatal = self.fatal or status >= 4
        return CoSimulationError(self.name, t, self.last_error(f"{what} returned fmi2{STATUS[status]}"),
                                 status=status)

    def last_error(self, fallback: str) -> str:
        for status, text in reversed(self.messages):
            if status >= 2:
                return text
        return fallback


def _raw(dll, name, argtypes):
    f = getattr(dll, name)
    f.argtypes = argtypes
    f.restype = ctypes.c_int
    return f


# FMU log messages.  fmpy's native proxy (which formats messages with their
# arguments) calls one Python logger for the whole process, so the callbacks
# are made once and each slave gets a copy whose componentEnvironment is its
# key in _LISTENERS.
_LISTENERS: dict[int, "weakref.ref"] = {}
_TEMPLATE = None


def _dispatch(env, instance, status, category, message):
    listener = _LISTENERS.get(env or 0)
    slave = listener() if listener is not None else None
    if slave is not None:
        slave.log(status, message.decode("utf-8", "replace") if message else "")


def _callbacks_for(slave) -> fmi2CallbackFunctions:
    global _TEMPLATE
    if _TEMPLATE is None:
        from fmpy import calloc, free
        _TEMPLATE = fmi2CallbackFunctions()
        _TEMPLATE.logger = fmi2CallbackLoggerTYPE(_dispatch)
        _TEMPLATE.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        _TEMPLATE.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(_TEMPLATE))
        except Exception:  # without the proxy, messages with format arguments arrive unformatted
            pass
    key = len(_LISTENERS) + 1
    _LISTENERS[key] = weakref.ref(slave)
    callbacks = fmi2CallbackFunctions()
    ctypes.pointer(callbacks)[0] = _TEMPLATE
    callbacks.componentEnvironment = key
    return callbacks


@dataclass
class Recording:
    """Signals at the communication points (row k at ``time[k]``)."""

    time: np.ndarray
    signals: list[Signal]
    data: np.ndarray
    metadata: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        """The column of a signal, by ``name`` or ``"FMU.name"``."""
        matches = [j for j, s in enumerate(self.signals) if name in (s.name, f"{s.fmu}.{s.name}")]
        if len(matches) != 1:
            raise KeyError(f"{name!r} names {len(matches)} recorded signals")
        return self.data[:, matches[0]]

    def names(self) -> list[str]:
        """Column names: the signal name, qualified by the FMU where two FMUs share it."""
        counts = {}
        for s in self.signals:
            counts[s.name] = counts.get(s.name, 0) + 1
        return [s.name if counts[s.name] == 1 else f"{s.fmu}.{s.name}" for s in self.signals]


def connect_by_name(signatures):
    """Connections between FMUs by signal name.

    ``signatures`` lists (instance, output names, input names).  Each input
    connects to the one output of another instance with its name; returns
    (connections as (source, output, target, input), unconnected inputs as
    "instance.input").  An input that matches outputs of two instances is an
    error.
    """
    by_name = {}
    for instance, outputs, _ in signatures:
        for name in outputs:
            by_name.setdefault(name, []).append(instance)
    connections, unconnected = [], []
    for instance, _, inputs in signatures:
        for name in inputs:
            sources = [src for src in by_name.get(name, []) if src != instance]
            if not sources:
                unconnected.append(f"{instance}.{name}")
            elif len(sources) > 1:
                raise ValueError(f"input {instance}.{name} matches outputs of {sources}")
            else:
                connections.append((sources[0], name, instance, name))
    return connections, unconnected


class CoSimulation:
    """FMUs connected by signal name, stepped together at a fixed rate.

    Parameters
    ----------
    slaves : list of Slave
        In stepping order.
    step_size : float
        Communication step [s], > 0.
    scheme : {"gauss-seidel", "jacobi"}
        Coupling scheme (see the module docstring).
    """

    def __init__(self, slaves: list[Slave], step_size: float, scheme: str = "gauss-seidel"):
        if not (step_size > 0.0 and np.isfinite(step_size)):
            raise ValueError(f"step size {step_size} s must be a positive number")
        if scheme not in SCHEMES:
            raise ValueError(f"scheme {scheme!r} is not one of {SCHEMES}")
        names = [s.name for s in slaves]
        if len(set(names)) != len(names):
            raise ValueError(f"FMU instance names {names} are not unique")
        self.slaves, self.step_size, self.scheme = slaves, float(step_size), scheme
        self.signals: list[Signal] = []
        self._column = {}
        for s in slaves:
            s.col0 = len(self.signals)
            for v in s.outputs:
                self._column[(s.name, v.name)] = len(self.signals)
                self.signals.append(Signal(s.name, v.name, v.unit or (v.declaredType.unit if v.declaredType else "")
                                           or "", v.variability == "discrete"))
        # (source FMU, output, destination FMU, input)
        self.connections, self.unconnected = connect_by_name(
            [(s.name, [v.name for v in s.outputs], [v.name for v in s.inputs]) for s in slaves])
        by_instance = {s.name: s for s in slaves}
        for s in slaves:
            s.in_vr, s.in_columns = [], []
        for source, output, target, input_ in self.connections:
            s = by_instance[target]
            s.in_vr.append(s.variables[input_].valueReference)
            s.in_columns.append(self._column[(source, output)])

    def run(self, t_end: float, t_start: float = 0.0, progress=None) -> Recording:
        """Simulate from ``t_start`` to ``t_end``; raise CoSimulationError with the partial recording."""
        h = self.step_size
        n_steps = int(round((t_end - t_start) / h))
        if n_steps < 1 or abs(t_start + n_steps * h - t_end) > 1e-9 * max(1.0, abs(t_end)):
            raise ValueError(f"the run of {t_end - t_start} s is not a whole number (>= 1) of steps of {h} s")
        # communication points on a grid of whole nanoseconds, as libcosim counts time: the same
        # times, to the last bit, in both tools
        h_ns, t0_ns = round(h * 1e9), round(t_start * 1e9)
        if abs(h_ns - h * 1e9) > 1e-6 * h * 1e9 or h_ns < 1:
            raise ValueError(f"step size {h} s is not a whole number of nanoseconds")
        times = (t0_ns + h_ns * np.arange(n_steps + 1, dtype=np.int64)) / 1e9
        ncol = len(self.signals)
        data = np.full((n_steps + 1, ncol), np.nan)
        meta = {"step_size": h, "t_start": t_start, "t_end": t_end, "scheme": self.scheme,
                "order": [s.name for s in self.slaves], "connections": [list(c) for c in self.connections],
                "unconnected_inputs": self.unconnected,
                "fmus": {s.name: {"file": str(s.path), "guid": s.guid, "parameters": s.parameters,
                                  "defaults": s.defaults()} for s in self.slaves}}
        self._done = -1  # rows 0.._done are complete; none before initialisation
        wall0 = time.perf_counter()
        try:
            for s in self.slaves:
                s.instantiate(t_start, t_end)
            for s in self.slaves:
                s.exit_initialization(t_start)
            for s in self.slaves:
                status = s._get_real(s._c, s.out_vr, len(s.outputs), data.ctypes.data + 8 * s.col0)
                s._check(status, "fmi2GetReal", t_start)
            self._done = 0
            self._loop(times, data, progress)
        except CoSimulationError as err:
            err.recording = self._recording(times, data, meta, wall0)
            raise
        finally:
            for s in self.slaves:
                s.free()
        return self._recording(times, data, meta, wall0)

    def _recording(self, times, data, meta, wall0) -> Recording:
        rows = self._done + 1
        meta = dict(meta, wall_time=time.perf_counter() - wall0, completed_steps=max(self._done, 0))
        return Recording(times[:rows].copy(), list(self.signals), data[:rows].copy(), meta)

    def _loop(self, times, data, progress) -> None:
        """Step every FMU over every communication interval, counting the completed ones in ``_done``.

        Inputs are read from row k.  In Gauss-Seidel a discrete output read
        after a step is copied from row k+1 into row k, so the FMUs later in
        the order read the new command within the same step.
        """
        gauss_seidel = self.scheme == "gauss-seidel"
        n_steps = len(times) - 1
        plan = []
        for s in self.slaves:
            n_in = len(s.in_vr)
            buf = np.zeros(n_in)
            discrete = [s.col0 + j for j, v in enumerate(s.outputs) if v.variability == "discrete"]
            plan.append((s, n_in, (ctypes.c_uint32 * n_in)(*s.in_vr), buf, buf.ctypes.data,
                         np.array(s.in_columns, dtype=np.intp), discrete if gauss_seidel else []))
        base = data.ctypes.data
        stride = data.strides[0]
        next_report = time.perf_counter() + 0.5
        for k in range(n_steps):
            t = times[k]
            # the step from one grid point to the next, so that an FMU's t + h is the next point exactly
            h = times[k + 1] - t
            now = data[k]
            row_next = base + (k + 1) * stride
            for s, n_in, in_vr, buf, buf_ptr, columns, discrete in plan:
                c = s._c
                if n_in:
                    np.take(now, columns, out=buf)
                    status = s._set_real(c, in_vr, n_in, buf_ptr)
                    if status > 1:
                        raise s.error(status, "fmi2SetReal", t)
                status = s._do_step(c, t, h, 1)
                if status > 1:
                    raise s.error(status, "fmi2DoStep", t)
                status = s._get_real(c, s.out_vr, len(s.outputs), row_next + 8 * s.col0)
                if status > 1:
                    raise s.error(status, "fmi2GetReal", t)
                if discrete:
                    data[k, discrete] = data[k + 1, discrete]
            self._done = k + 1
            if progress is not None and time.perf_counter() > next_report:
                progress(k + 1, n_steps)
                next_report = time.perf_counter() + 0.5
        if progress is not None:
            progress(n_steps, n_steps)
