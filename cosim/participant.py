"""A participant of a co-simulation: the contract the master calls, and an FMU that keeps it.

:class:`Participant` is the protocol :class:`cosim.master.CoSimulation` drives; an
:class:`FmuParticipant` is an FMI 2.0 or 3.0 co-simulation FMU behind it, extracted once per
content into a cache, instantiated through FMPy, its messages kept with their status.
FMUs of both versions mix in one loop: the master sees the same signals and the same calls
(FMI 3's Float64, Int32 and Int64 are FMI 2's Real, Integer and Enumeration here).
:class:`CoSimulationError` is what a refused call becomes, naming the participant.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import sys
import weakref
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

#: The shapes of a participant's functions the compiled stepper calls (its ``stepper_abi``; stepper.c's cs_abi):
#: fmi2's; fmi3's; fmi3's with its clock's activation in place of its step (Scheduled Execution).
ABI_FMI2, ABI_FMI3, ABI_CLOCKED = 2, 3, 4
STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
#: FMI 3's types under the FMI 2 names the master uses
TYPE_NAMES = {"Float64": "Real", "Int32": "Integer"}


def kind_of(variable) -> str:
    """A variable's type under FMI 2's names (Real, Integer, Enumeration, Boolean, String), whatever its FMI version.

    Returns
    -------
    str
    """
    return TYPE_NAMES.get(variable.type, variable.type)


class CoSimulationError(RuntimeError):
    """A participant refused a call, or the run was interrupted.  ``recording`` holds the rows completed before."""

    def __init__(self, fmu: str, time: float, message: str, recording=None, status: int | None = None):
        super().__init__(f"{fmu} at t = {time:g} s: {message}")
        self.fmu, self.time, self.message, self.recording, self.status = fmu, time, message, recording, status


class Interrupted(CoSimulationError):
    """The run was interrupted (Ctrl-C, SIGTERM or SIGHUP: ``signal``); ``recording`` holds the rows completed before."""

    signal = 2  # SIGINT


def default_cache() -> Path:
    """Where FMUs are extracted unless a participant is told otherwise (``$COSIM_CACHE`` or ~/.cache/cosim/fmus).

    Returns
    -------
    pathlib.Path
    """
    root = os.environ.get("COSIM_CACHE") or Path.home() / ".cache" / "cosim"
    return Path(root) / "fmus"


#: model descriptions parsed, by the sha256 of their FMU's bytes
_DESCRIPTIONS: dict = {}


def model_description(path: Path):
    """The model description of the FMU ``path``, parsed once per content in a process (a comparison opens each
    of its FMUs for every run: parsing its XML takes milliseconds, hashing its bytes a fraction of one).  Callers
    read it and never change it.

    Returns
    -------
    fmpy.model_description.ModelDescription
    """
    from fmpy import read_model_description
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    if digest not in _DESCRIPTIONS:
        if len(_DESCRIPTIONS) >= 256:  # a study of many foreign FMUs: forget the oldest
            del _DESCRIPTIONS[next(iter(_DESCRIPTIONS))]
        _DESCRIPTIONS[digest] = read_model_description(str(path))
    return _DESCRIPTIONS[digest]


def extract_cached(path: Path, cache: Path) -> Path:
    """Extract the FMU ``path`` once per content into the folder ``cache`` and return its folder there.

    Returns
    -------
    pathlib.Path
    """
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    target = Path(cache) / f"{Path(path).stem}-{digest}"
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


def _platform() -> str:
    import platform as host
    machine = "64" if host.machine().endswith("64") else "32"
    return {"win32": "win", "darwin": "darwin"}.get(sys.platform, "linux") + machine


def _platform_tuple() -> str:
    """FMI 3's platform folder of this machine (x86_64-linux, x86_64-windows, ...)."""
    import platform as host
    machine = host.machine().lower()
    machine = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    return f"{machine}-" + {"win32": "windows", "darwin": "darwin"}.get(sys.platform, "linux")


def _suffix() -> str:
    return {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")


def binary_problem(path: Path) -> str | None:
    """Why the shared library ``path`` cannot be loaded safely, or None: missing, or an ELF file whose headers point
    past its end (a truncated binary, which the loader would map and fault on, SIGBUS).

    Returns
    -------
    str or None
    """
    import struct
    path = Path(path)
    if not path.is_file():
        return f"it has no binary for this platform ({path.parent.name}/{path.name})"
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(64)
        if head[:4] != b"\x7fELF":
            return None  # not ELF: the loader's own error is enough
        if len(head) < 64 or head[4] != 2:
            return f"its binary {path.name} is truncated or not a 64-bit ELF library ({size} bytes)"
        endian = "<" if head[5] == 1 else ">"
        phoff, shoff = struct.unpack_from(endian + "QQ", head, 32)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(endian + "HHHH", head, 54)
        if phoff + phnum * phentsize > size or shoff + shnum * shentsize > size:
            return f"its binary {path.name} is truncated ({size} bytes; its headers reach beyond its end)"
        f.seek(phoff)
        for _ in range(phnum):
            entry = f.read(phentsize)
            kind, _, offset, _, _, filesz = struct.unpack_from(endian + "IIQQQQ", entry, 0)
            if kind == 1 and offset + filesz > size:  # PT_LOAD
                return f"its binary {path.name} is truncated ({size} bytes; a segment reaches to {offset + filesz})"
    return None


@dataclass(frozen=True)
class Port:
    """An input or output of a participant, as the master sees it.

    ``scale`` is the connection's value per unit of the participant's own (1 but for a port renamed into
    another unit, :class:`Rename`): the master multiplies an output by it and divides an input by it.
    """

    name: str
    value_reference: int
    unit: str = ""
    discrete: bool = False
    scale: float = 1.0


@dataclass(frozen=True)
class Rename:
    """An FMU's port under another name in the loop, where the FMU's names are not the loop's.

    Parameters
    ----------
    name : str
        Its name in the loop (what the master connects by).
    scale : float
        The loop's value per unit of the FMU's (0.001 for a port in mm in a loop in m).
    unit : str, optional
        Its unit in the loop (the FMU's own where None).
    """

    name: str
    scale: float = 1.0
    unit: str | None = None

    def __post_init__(self):
        if not (isinstance(self.scale, (int, float)) and np.isfinite(self.scale) and self.scale != 0.0):
            raise ValueError(f"the scale of {self.name} must be a finite, non-zero number (not {self.scale!r})")


class Participant(Protocol):
    """What the master calls of a participant: an FMU (:class:`FmuParticipant`) or anything that acts as one.

    The stepping loop calls the participant's own fmi2SetReal, fmi2GetReal and fmi2DoStep
    (:meth:`stepper_functions`) from compiled code; everything else goes through these methods.
    """

    name: str

    def input_signals(self) -> list:
        """The Real inputs (objects with ``name``, ``value_reference``, ``unit``), in declaration order."""

    def output_signals(self) -> list:
        """The Real outputs (with ``discrete`` too), in declaration order."""

    def start(self, start_time: float, stop_time: float | None) -> None:
        """Instantiate if needed, set up, set the parameters and initialise: ready to step."""

    def stepper_functions(self) -> tuple[int, int, int, int]:
        """(component, fmi2SetReal, fmi2GetReal, fmi2DoStep) addresses (their FMI 3 counterparts where the
        participant's ``stepper_abi`` is ABI_FMI3)."""

    def get_real(self, value_references) -> list[float]:
        """The Real values of ``value_references``."""

    def describe(self) -> dict:
        """What a recording's metadata says of this participant."""

    def last_error(self, fallback: str = "") -> str:
        """The last message of status Discard or worse, else ``fallback``."""

    def note_status(self, status: int) -> None:
        """A call of the stepping loop returned ``status`` (Discard or worse)."""

    def free_instance(self) -> None:
        """Free the instance (terminating it where the standard allows)."""


class FmuParticipant:
    """One FMU instance, driven through the FMI 2.0 or 3.0 C functions, with FMPy's names for the life cycle.

    Parameters
    ----------
    name : str
        Instance name, unique in a co-simulation.
    path : path
        The .fmu file.
    parameters : dict, optional
        Values set by :meth:`start` in initialisation mode.
    logger : callable, optional
        ``logger(instance, status, message)`` for every message the FMU logs.
    cache : path, optional
        Where the FMU is extracted, once per content (:func:`default_cache` by default).
    ports : dict, optional
        The FMU's inputs and outputs that the loop knows by other names (or in other units): the FMU's name ->
        :class:`Rename`.
    """

    def __init__(self, name: str, path: Path, parameters: dict | None = None, logger=None, cache: Path | None = None,
                 ports: dict | None = None):
        self.name = name
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path} not found")
        try:
            self.md = model_description(self.path)
        except Exception as err:
            raise ValueError(f"{self.path} is not a readable FMU ({type(err).__name__}: {err})") from None
        if self._interface() is None:
            raise ValueError(f"{self.path} is not a {self.interface_name} FMU")
        self.fmi_version = 3 if self.md.fmiVersion.startswith("3") else 2
        #: which calls the compiled stepper makes (fmi2 or fmi3 shapes)
        self.stepper_abi = ABI_FMI3 if self.fmi_version == 3 else ABI_FMI2
        self.guid = self.md.guid
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.parameters = dict(parameters or {})
        for key in self.parameters:
            var = self.variables.get(key)
            if var is None or var.causality != "parameter":
                raise ValueError(f"{name}: {key} is not a parameter of {self.path.name}")
        self.messages: list[tuple[int, str]] = []
        self._logger = logger
        self.fmu = None
        self.fatal = False
        self.cache = Path(cache) if cache is not None else default_cache()
        self.ports = dict(ports or {})
        for key in self.ports:
            var = self.variables.get(key)
            if var is None or var.causality not in ("input", "output") or kind_of(var) != "Real":
                raise ValueError(f"{name}: {key} is not a Real input or output of {self.path.name}")

    #: the FMI interface this participant drives (a subclass drives Model Exchange)
    interface_name = "co-simulation"

    def _interface(self):
        return self.md.coSimulation

    def _fmu_class(self):
        if self.fmi_version == 3:
            from fmpy.fmi3 import FMU3Slave
            return FMU3Slave
        from fmpy.fmi2 import FMU2Slave
        return FMU2Slave

    # -- the participant protocol ---------------------------------------------------------
    def output_signals(self) -> list[Port]:
        """The Real outputs, in model-description order.

        Returns
        -------
        list of Port
        """
        return [self._port(v) for v in self.md.modelVariables if v.causality == "output" and kind_of(v) == "Real"]

    def input_signals(self) -> list[Port]:
        """The Real inputs, in model-description order.

        Returns
        -------
        list of Port
        """
        return [self._port(v) for v in self.md.modelVariables if v.causality == "input" and kind_of(v) == "Real"]

    def _port(self, v) -> Port:
        """A variable as the master sees it: under its name in the loop (:attr:`ports`), else its own."""
        discrete = v.causality == "output" and v.variability == "discrete"
        renamed = self.ports.get(v.name)
        if renamed is None:
            return Port(v.name, v.valueReference, declared_unit(v), discrete)
        return Port(renamed.name, v.valueReference, renamed.unit if renamed.unit is not None else declared_unit(v), discrete,
                    float(renamed.scale))

    def describe(self) -> dict:
        """What the recording's metadata says of this participant.

        Returns
        -------
        dict
        """
        out = {"file": str(self.path), "guid": self.guid, "parameters": self.parameters, "defaults": self.defaults()}
        if self.ports:
            out["ports"] = {k: {"name": r.name, "scale": r.scale} for k, r in self.ports.items()}
        return out

    def defaults(self) -> dict:
        """Start values of the parameters as the model description declares them.

        Returns
        -------
        dict
        """
        values = {}
        for v in self.md.modelVariables:
            if v.causality == "parameter" and v.start is not None:
                values[v.name] = float(v.start) if kind_of(v) == "Real" else (
                    int(v.start) if kind_of(v) in ("Integer", "Enumeration") else v.start)
        return values

    def start(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """Instantiate, set up the experiment, set the parameters and initialise: ready to step."""
        self.instantiate()
        self._initialise(start_time, stop_time)

    def restart(self, parameters: dict, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """fmi2Reset the instance (instantiated once) and initialise it anew with ``parameters``."""
        for key in parameters:
            var = self.variables.get(key)
            if var is None or var.causality != "parameter":
                raise ValueError(f"{self.name}: {key} is not a parameter of {self.path.name}")
        self.reset()
        self.parameters = dict(parameters)
        self._initialise(start_time, stop_time)

    def _initialise(self, start_time: float, stop_time: float | None) -> None:
        self.setup_experiment(start_time, stop_time)
        self.enter_initialization_mode()
        for key, value in self.parameters.items():
            self.set(key, value, start_time)
        self.exit_initialization_mode(start_time)

    def stepper_functions(self) -> tuple[int, int, int, int]:
        """(component, fmi2SetReal, fmi2GetReal, fmi2DoStep) addresses, for the compiled stepper.

        Returns
        -------
        tuple of int
        """
        dll = self.fmu.dll
        return (self.component, *(ctypes.cast(getattr(dll, f), ctypes.c_void_p).value for f in self.stepper_calls()))

    def stepper_calls(self) -> tuple[str, str, str]:
        """The names of the functions the compiled stepper calls: set the inputs, get the outputs, step.

        Returns
        -------
        tuple of str
        """
        if self.fmi_version == 3:
            return "fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep"
        return "fmi2SetReal", "fmi2GetReal", "fmi2DoStep"

    # -- life cycle -----------------------------------------------------------------------------
    def instantiate(self) -> None:
        """fmi2Instantiate or fmi3InstantiateCoSimulation (the FMU extracted once per content into :attr:`cache`)."""
        unzipdir = extract_cached(self.path, self.cache)
        folder = unzipdir / "binaries" / (_platform() if self.fmi_version == 2 else _platform_tuple())
        identifier = self._interface().modelIdentifier
        binary = folder / f"{identifier}{_suffix()}"
        # the FMU's binary and any library beside it that it may load (a pythonfmu FMU's export library)
        for library in [binary, *sorted(p for p in folder.glob(f"*{_suffix()}") if p != binary)]:
            problem = binary_problem(library)
            if problem:
                raise CoSimulationError(self.name, 0.0, f"{self.path}: {problem}", status=4)
        if self.fmi_version == 3:
            self._instantiate3(unzipdir)
            return
        self.fmu = self._fmu_class()(guid=self.guid, unzipDirectory=str(unzipdir), modelIdentifier=identifier,
                                     instanceName=self.name)
        self._callbacks = _callbacks_for(self)
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        except Exception as err:
            raise CoSimulationError(self.name, 0.0, self.last_error(f"fmi2Instantiate failed ({err})"), status=4)
        self.component = self.fmu.component
        p, d, n, i = ctypes.c_void_p, ctypes.c_double, ctypes.c_size_t, ctypes.c_int
        dll = self.fmu.dll
        self._functions = {
            "fmi2SetupExperiment": _raw(dll, "fmi2SetupExperiment", [p, i, d, d, i, d]),
            "fmi2EnterInitializationMode": _raw(dll, "fmi2EnterInitializationMode", [p]),
            "fmi2ExitInitializationMode": _raw(dll, "fmi2ExitInitializationMode", [p]),
            "fmi2DoStep": _raw(dll, "fmi2DoStep", [p, d, d, i]) if hasattr(dll, "fmi2DoStep") else None,
            "fmi2Terminate": _raw(dll, "fmi2Terminate", [p]),
            "fmi2Reset": _raw(dll, "fmi2Reset", [p]),
            "Real": (_raw(dll, "fmi2SetReal", [p, p, n, p]), ctypes.c_double),
            "Integer": (_raw(dll, "fmi2SetInteger", [p, p, n, p]), ctypes.c_int),
            "Boolean": (_raw(dll, "fmi2SetBoolean", [p, p, n, p]), ctypes.c_int),
            "String": (_raw(dll, "fmi2SetString", [p, p, n, p]), ctypes.c_char_p),
            "fmi2GetReal": _raw(dll, "fmi2GetReal", [p, p, n, p]),
        }
        self._functions["Enumeration"] = self._functions["Integer"]

    def _instantiate3(self, unzipdir: Path) -> None:
        self.fmu = self._fmu_class()(guid=self.guid, unzipDirectory=str(unzipdir),
                                     modelIdentifier=self._interface().modelIdentifier, instanceName=self.name)
        try:
            self.fmu.instantiate(loggingOn=False, logMessage=self._log_message())
        except Exception as err:
            raise CoSimulationError(self.name, 0.0, self.last_error(f"fmi3Instantiate failed ({err})"), status=4)
        self.component = self.fmu.component
        self._bind3()

    def _log_message(self):
        """An FMI 3 log callback that keeps the FMU's messages here (the participant held weakly)."""
        me = weakref.ref(self)

        def log_message(env, status, category, message):
            participant = me()
            if participant is not None:
                participant.log(status, message.decode("utf-8", "replace") if message else "")
        return log_message

    def _bind3(self) -> None:
        """The FMI 3 functions the participant calls, with their argument types."""
        p, d, n, b = ctypes.c_void_p, ctypes.c_double, ctypes.c_size_t, ctypes.c_bool
        dll = self.fmu.dll
        self._functions = {
            "fmi3EnterInitializationMode": _raw(dll, "fmi3EnterInitializationMode", [p, b, d, d, b, d]),
            "fmi3ExitInitializationMode": _raw(dll, "fmi3ExitInitializationMode", [p]),
            "fmi3DoStep": _raw(dll, "fmi3DoStep", [p, d, d, b, p, p, p, p]) if hasattr(dll, "fmi3DoStep") else None,
            "fmi3Terminate": _raw(dll, "fmi3Terminate", [p]),
            "fmi3Reset": _raw(dll, "fmi3Reset", [p]),
            "Real": (_raw(dll, "fmi3SetFloat64", [p, p, n, p, n]), ctypes.c_double),
            "Integer": (_raw(dll, "fmi3SetInt32", [p, p, n, p, n]), ctypes.c_int32),
            "Enumeration": (_raw(dll, "fmi3SetInt64", [p, p, n, p, n]), ctypes.c_int64),
            "Boolean": (_raw(dll, "fmi3SetBoolean", [p, p, n, p, n]), ctypes.c_bool),
            "String": (_raw(dll, "fmi3SetString", [p, p, n, p, n]), ctypes.c_char_p),
            "fmi3GetFloat64": _raw(dll, "fmi3GetFloat64", [p, p, n, p, n]),
            "fmi3ActivateModelPartition": _raw(dll, "fmi3ActivateModelPartition", [p, ctypes.c_uint32, d])
            if hasattr(dll, "fmi3ActivateModelPartition") else None,
        }
        self._flags = (ctypes.c_bool * 3)()
        self._last_time = ctypes.c_double()

    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """fmi2SetupExperiment (FMI 3: kept for fmi3EnterInitializationMode, which takes the experiment)."""
        if self.fmi_version == 3:
            self._experiment = (start_time, stop_time)
            return
        self._call("fmi2SetupExperiment", 0, 0.0, start_time, stop_time is not None,
                   0.0 if stop_time is None else stop_time, t=start_time)

    def enter_initialization_mode(self, t: float = 0.0) -> None:
        """fmi2EnterInitializationMode (fmi3EnterInitializationMode with the experiment)."""
        if self.fmi_version == 3:
            start, stop = getattr(self, "_experiment", (t, None))
            self._call("fmi3EnterInitializationMode", False, 0.0, start, stop is not None,
                       0.0 if stop is None else stop, t=t)
            return
        self._call("fmi2EnterInitializationMode", t=t)

    def exit_initialization_mode(self, t: float = 0.0) -> None:
        """fmi2ExitInitializationMode."""
        self._call(f"fmi{self.fmi_version}ExitInitializationMode", t=t)

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep from ``t`` over ``h``."""
        if self.fmi_version == 3:
            flags, last = self._flags, ctypes.byref(self._last_time)
            self._call("fmi3DoStep", t, h, True, ctypes.byref(flags, 0), ctypes.byref(flags, 1),
                       ctypes.byref(flags, 2), last, t=t)
            return
        self._call("fmi2DoStep", t, h, 1, t=t)

    def terminate(self, t: float = 0.0) -> None:
        """fmi2Terminate."""
        self._call(f"fmi{self.fmi_version}Terminate", t=t)

    def reset(self) -> None:
        """fmi2Reset: the instance is back at its start values, ready for :meth:`setup_experiment`."""
        self._call(f"fmi{self.fmi_version}Reset", t=0.0)

    def free_instance(self) -> None:
        """Terminate and free the instance; after fmi2Fatal the standard allows no further call."""
        if self.fmu is not None and not self.fatal:
            try:
                if self.fmi_version == 3:
                    self.fmu.fmi3Terminate(self.component)
                else:
                    self.fmu.fmi2Terminate(self.component)
                self.fmu.freeInstance()
            except Exception:
                pass
        self.fmu = None

    # -- variables ---------------------------------------------------------------------------------
    def set(self, name: str, value, t: float = 0.0) -> None:
        """Set one variable by name (Real, Integer, Enumeration, Boolean or String).

        An Integer or Enumeration must be given a whole number within 32 bits: the master refuses
        anything else with an error naming the variable, before the FMU sees it.
        """
        var = self.variables.get(name)
        if var is None:
            raise ValueError(f"{self.name}: {self.path.name} has no variable {name!r}")
        kind = kind_of(var)
        value = coerce(kind, name, value, enumeration_items(var))
        function, ctype = self._functions[kind]
        raw = value.encode() if kind == "String" else value
        counts = (1,) if self.fmi_version == 3 else ()
        status = function(self.component, (ctypes.c_uint32 * 1)(var.valueReference), 1, (ctype * 1)(raw), *counts)
        self._check(status, f"setting {name} = {value!r}", t)

    def get_real(self, value_references) -> list[float]:
        """fmi2GetReal of ``value_references``.

        Returns
        -------
        list of float
        """
        n = len(value_references)
        out = (ctypes.c_double * n)()
        vr = (ctypes.c_uint32 * n)(*value_references)
        if self.fmi_version == 3:
            self._check(self._functions["fmi3GetFloat64"](self.component, vr, n, out, n), "fmi3GetFloat64", 0.0)
        else:
            self._check(self._functions["fmi2GetReal"](self.component, vr, n, out), "fmi2GetReal", 0.0)
        return list(out)

    # -- errors -----------------------------------------------------------------------------------
    def log(self, status: int, text: str) -> None:
        """Keep a message the FMU logged (and pass it to the logger given at construction).

        A message that begins with the instance's name (FMUs that name themselves in the text, for hosts that
        print the text alone) is kept without it: the errors name the participant anyway.
        """
        text = text.removeprefix(f"{self.name}: ")
        self.messages.append((status, text))
        if self._logger is not None:
            self._logger(self.name, status, text)

    def note_status(self, status: int) -> None:
        """A call returned ``status``: after fmi2Fatal the standard allows no further call but freeing."""
        self.fatal = self.fatal or status >= 4

    def error(self, status: int, what: str, t: float) -> CoSimulationError:
        """The error of a call that returned ``status``, with the FMU's last message.

        Returns
        -------
        CoSimulationError
        """
        self.note_status(status)
        return CoSimulationError(self.name, t, self.last_error(f"{what} returned fmi{self.fmi_version}{STATUS[status]}"),
                                 status=status)

    def last_error(self, fallback: str = "") -> str:
        """The FMU's last message of status Discard or worse, else ``fallback``.

        Returns
        -------
        str
        """
        for status, text in reversed(self.messages):
            if status >= 2:
                return text
        return fallback

    def _call(self, function: str, *args, t: float) -> None:
        self._check(self._functions[function](self.component, *args), function, t)

    def _check(self, status: int, what: str, t: float) -> None:
        if status > 1:  # Discard, Error, Fatal
            raise self.error(status, what, t)


def coerce(kind: str, name: str, value, items=None):
    """``value`` as the FMI type ``kind`` needs it, or ValueError naming ``name``.

    Parameters
    ----------
    items : dict, optional
        An Enumeration's items, name -> value: its value may be given by name, and a value that is none of
        them is refused with their list.

    Returns
    -------
    float, int, bool or str
    """
    if kind == "Enumeration" and items:
        if isinstance(value, str) and value in items:
            return int(items[value])
        listing = ", ".join(f"{v} = {k}" for k, v in items.items())
        try:
            number = coerce("Integer", name, value)
        except ValueError:
            raise ValueError(f"{name} = {value!r} is not one of {listing}") from None
        if number not in items.values():
            raise ValueError(f"{name} = {value!r} is not one of {listing}")
        return number
    if kind == "Real":
        try:
            return float(value if not isinstance(value, str) else _decimal(value))
        except (TypeError, ValueError):
            raise ValueError(f"{name} = {value!r} is not a number") from None
    if kind in ("Integer", "Enumeration"):
        try:
            number = float(value if not isinstance(value, str) else _decimal(value))
        except (TypeError, ValueError):
            raise ValueError(f"{name} = {value!r} is not an integer") from None
        if not (np.isfinite(number) and number == int(number)):
            raise ValueError(f"{name} = {value!r} is not an integer")
        if not -2 ** 31 <= int(number) < 2 ** 31:
            raise ValueError(f"{name} = {value!r} does not fit an FMI Integer (32 bits)")
        return int(number)
    if kind == "Boolean":
        if value in (True, False, 0, 1, "true", "false", "0", "1"):
            return value in (True, 1, "true", "1")
        raise ValueError(f"{name} = {value!r} is not a Boolean")
    return str(value)


_DECIMAL = re.compile(r"\s*[+-]?((\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?|inf|infinity|nan)\s*", re.IGNORECASE)


def _decimal(text: str) -> str:
    """``text`` if it is a decimal number as people write them (Python's float() also takes "4_1" as 41)."""
    if not _DECIMAL.fullmatch(text):
        raise ValueError(text)
    return text


def enumeration_items(variable) -> dict | None:
    """An Enumeration variable's items (fmpy's model description), name -> value; None for other types.

    Returns
    -------
    dict or None
    """
    declared = getattr(variable, "declaredType", None)
    if variable.type != "Enumeration" or declared is None:
        return None
    return {item.name: int(item.value) for item in declared.items}


def declared_unit(variable) -> str:
    """The unit an FMU's variable declares (its own, else its declared type's; "" for none).

    Returns
    -------
    str
    """
    declared = getattr(variable, "declaredType", None)
    return variable.unit or (declared.unit if declared is not None else "") or ""


def declared_range(variable) -> tuple[float | None, float | None]:
    """The (min, max) a variable declares, its own or its declared type's (fmpy's model description, or the core's
    table); (None, None) where it declares not both.

    Returns
    -------
    tuple
    """
    low, high = getattr(variable, "min", None), getattr(variable, "max", None)
    declared = getattr(variable, "declaredType", None)
    if low is None and declared is not None:
        low, high = getattr(declared, "min", None), getattr(declared, "max", None)
    return (None, None) if low is None or high is None else (float(low), float(high))


def _raw(dll, name, argtypes):
    f = getattr(dll, name)
    f.argtypes = argtypes
    f.restype = ctypes.c_int
    return f


# FMU log messages.  fmpy's native proxy (which formats messages with their
# arguments) calls one Python logger for the whole process, so the callbacks
# are made once and each participant gets a copy whose componentEnvironment is its
# key in _LISTENERS.
_LISTENERS: dict[int, "weakref.ref"] = {}
_TEMPLATE = None


def _dispatch(env, instance, status, category, message):
    listener = _LISTENERS.get(env or 0)
    participant = listener() if listener is not None else None
    if participant is not None:
        participant.log(status, message.decode("utf-8", "replace") if message else "")


def _callbacks_for(participant):
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)
    global _TEMPLATE
    if _TEMPLATE is None:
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
    _LISTENERS[key] = weakref.ref(participant)
    callbacks = fmi2CallbackFunctions()
    ctypes.pointer(callbacks)[0] = _TEMPLATE
    callbacks.componentEnvironment = key
    return callbacks
