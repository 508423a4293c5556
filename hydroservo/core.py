"""The compiled core from Python, through ctypes.

The core (``hydroservo/csrc``, compiled into ``hydroservo/_core`` by ``pip
install``) holds the physics and the laws.  This module calls it:

* :class:`Instance`: one model instance with the FMI-shaped life cycle of the
  core's component layer (instantiate, setup, enter and exit initialisation,
  step, terminate, reset, state).  The co-simulation master drives it like an
  FMU (:meth:`Instance.stepper_functions`), which is how the in-process studies
  run the same code as the FMUs;
* :class:`Law`: a generated control law, evaluated on arrays.

A model's own functions are bound in its folder (the Plant's equations: :mod:`fmus.plant.binding`);
the libraries built on demand for models the installed core does not hold are :mod:`hydroservo.ondemand`'s.

ctypes rather than a compiled extension: the same library, without any Python
API in it, is bundled into the pythonfmu FMUs, and one binary then serves
every Python version.

A call that the core refuses raises :class:`CoreError` with the core's
message, which names the culprit.
"""
from __future__ import annotations

import ctypes
import functools
import importlib.machinery
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal")
TYPES = ("Real", "Integer", "Enumeration", "String")
CAUSALITIES = ("parameter", "input", "output", "local")
MODES = ("instantiated", "initialization", "step", "terminated", "error")


class CoreError(RuntimeError):
    """The core refused a call; ``message`` is its text, ``status`` the fmi2Status code."""

    def __init__(self, message: str, status: int = 3):
        super().__init__(message)
        self.message, self.status = message, status


class _Variable(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("type", ctypes.c_int), ("causality", ctypes.c_int),
                ("discrete", ctypes.c_int), ("index", ctypes.c_int), ("start", ctypes.c_double),
                ("min", ctypes.c_double), ("max", ctypes.c_double), ("start_string", ctypes.c_char_p),
                ("unit", ctypes.c_char_p), ("description", ctypes.c_char_p), ("choices", ctypes.c_char_p)]


class _Model(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("n_variables", ctypes.c_int), ("variables", ctypes.POINTER(_Variable)),
                ("n_real", ctypes.c_int), ("n_integer", ctypes.c_int), ("n_string", ctypes.c_int),
                ("state_size", ctypes.c_size_t), ("initialize", ctypes.c_void_p), ("step", ctypes.c_void_p),
                ("sample", ctypes.c_void_p)]


class _Law(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("n_gains", ctypes.c_int), ("gains", ctypes.POINTER(ctypes.c_char_p)),
                ("n_inputs", ctypes.c_int), ("inputs", ctypes.POINTER(ctypes.c_char_p)),
                ("n_outputs", ctypes.c_int), ("outputs", ctypes.POINTER(ctypes.c_char_p)),
                ("n_constants", ctypes.c_int), ("constants", ctypes.c_void_p), ("evaluate", ctypes.c_void_p),
                ("evaluate_lanes", ctypes.c_void_p)]


LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
_LAW_CONSTANTS = ctypes.CFUNCTYPE(None, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double))
_LAW_EVALUATE = ctypes.CFUNCTYPE(None, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double),
                                 ctypes.POINTER(ctypes.c_double))


class VariableInfo:
    """A model variable as the core declares it (name, type, causality, range, ...)."""

    __slots__ = ("name", "value_reference", "type", "causality", "discrete", "index", "start", "min", "max", "unit",
                 "description", "choices")

    def __init__(self, vr: int, v: _Variable):
        self.name = v.name.decode()
        self.value_reference = vr
        self.type = TYPES[v.type]
        self.causality = CAUSALITIES[v.causality]
        self.discrete = bool(v.discrete)
        self.index = v.index
        self.start = v.start_string.decode() if self.type == "String" else (
            int(v.start) if self.type in ("Integer", "Enumeration") else v.start)
        self.min, self.max = v.min, v.max
        self.unit = v.unit.decode()
        self.description = v.description.decode()
        self.choices = v.choices.decode() if v.choices else None

    def __repr__(self):
        return f"<{self.causality} {self.type} {self.name}>"


class ModelInfo:
    """A model of the core library: its name and variables."""

    def __init__(self, pointer):
        m = pointer.contents
        self.pointer = pointer
        self.name = m.name.decode()
        self.variables = [VariableInfo(i, m.variables[i]) for i in range(m.n_variables)]
        self.by_name = {v.name: v for v in self.variables}

    def of(self, causality: str) -> list[VariableInfo]:
        """The variables of one causality, in value-reference order.

        Returns
        -------
        list of VariableInfo
        """
        return [v for v in self.variables if v.causality == causality]


@functools.cache  # a process loads the library once: its path is asked per call of the bindings (stat: 10 us)
def library_path() -> Path:
    """The core library of this package (built by ``pip install``).

    Returns
    -------
    pathlib.Path
    """
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = HERE / f"_core{suffix}"
        if path.exists():
            return path
    raise FileNotFoundError(f"the compiled core is missing from {HERE} (install the package: pip install -e .)")


class Library:
    """A core library (the package's own, or one bundled into an FMU) with its functions declared."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        self.dll = ctypes.CDLL(str(self.path))
        d, p, n, i, u = ctypes.c_double, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.POINTER(ctypes.c_uint)
        declarations = {
            "hs_model_at": (ctypes.POINTER(_Model), [i]),
            "hs_law_at": (ctypes.POINTER(_Law), [i]),
            "hs_law_lanes_done": (ctypes.c_int64, []),
            "hs_instantiate": (p, [ctypes.c_char_p, ctypes.c_char_p, LOGGER, p, i]),
            "hs_free_instance": (None, [p]),
            "hs_set_debug_logging": (i, [p, i]),
            "hs_setup_experiment": (i, [p, i, d, d, i, d]),
            "hs_enter_initialization_mode": (i, [p]),
            "hs_exit_initialization_mode": (i, [p]),
            "hs_terminate": (i, [p]),
            "hs_reset": (i, [p]),
            "hs_do_step": (i, [p, d, d, i]),
            "hs_do_step_lanes": (i, [ctypes.POINTER(p), n, d, d, ctypes.POINTER(i)]),
            "hs_get_real": (i, [p, u, n, ctypes.POINTER(d)]),
            "hs_set_real": (i, [p, u, n, ctypes.POINTER(d)]),
            "hs_get_integer": (i, [p, u, n, ctypes.POINTER(i)]),
            "hs_set_integer": (i, [p, u, n, ctypes.POINTER(i)]),
            "hs_get_boolean": (i, [p, u, n, ctypes.POINTER(i)]),
            "hs_set_boolean": (i, [p, u, n, ctypes.POINTER(i)]),
            "hs_get_string": (i, [p, u, n, ctypes.POINTER(ctypes.c_char_p)]),
            "hs_set_string": (i, [p, u, n, ctypes.POINTER(ctypes.c_char_p)]),
            "hs_state_size": (n, [p]),
            "hs_get_state": (i, [p, p]),
            "hs_set_state": (i, [p, p]),
            "hs_serialized_size": (n, [p]),
            "hs_serialize": (i, [p, p, ctypes.c_char_p, n]),
            "hs_deserialize": (i, [p, ctypes.c_char_p, n, p]),
            "hs_serialized_checksum": (ctypes.c_uint64, [ctypes.c_char_p, n]),
            "hs_mode": (i, [p]),
            "hs_last_message": (ctypes.c_char_p, [p]),
        }
        for name, (restype, argtypes) in declarations.items():
            f = getattr(self.dll, name)
            f.restype, f.argtypes = restype, argtypes
        self.models = {}
        self.digests = {}
        digests = None
        if hasattr(self.dll, "hs_model_digests"):  # an array of strings: its address is that of the first
            first = ctypes.c_char_p.in_dll(self.dll, "hs_model_digests")
            digests = ctypes.cast(ctypes.addressof(first), ctypes.POINTER(ctypes.c_char_p))
        k = 0
        while True:
            pointer = self.dll.hs_model_at(k)
            if not pointer:
                break
            info = ModelInfo(pointer)
            self.models[info.name] = info
            if digests is not None:
                self.digests[info.name] = digests[k].decode()
            k += 1

    def model(self, name: str) -> ModelInfo:
        """The model called ``name``.

        Returns
        -------
        ModelInfo
        """
        try:
            return self.models[name]
        except KeyError:
            raise KeyError(f"the core has no model {name!r} (it has {', '.join(self.models)})") from None

    def address(self, function: str) -> int:
        """The address of one of the core's functions (for the co-simulation stepper).

        Returns
        -------
        int
        """
        return ctypes.cast(getattr(self.dll, function), ctypes.c_void_p).value


@functools.cache
def load(path: str) -> Library:
    """The core library at ``path``, loaded once per process.

    Returns
    -------
    Library
    """
    return Library(path)


def library() -> Library:
    """This package's core library, loaded once.

    Returns
    -------
    Library
    """
    return load(str(library_path()))


class Instance:
    """One instance of a model of the core, in the life cycle of an FMI 2.0 co-simulation slave.

    Parameters
    ----------
    model : str
        ``Plant``, ``Reference``, ``PI``, ``BS1``, ``BS2``, ...
    name : str, optional
        Instance name (in messages); the model's name by default.
    parameters : dict, optional
        Values set by :meth:`start` before initialisation.
    logger : callable, optional
        ``logger(instance, status, message)`` for every message the instance logs.
    lib : Library, optional
        The core library (this package's by default).
    """

    def __init__(self, model: str, name: str | None = None, parameters: dict | None = None, logger=None,
                 lib: Library | None = None):
        self.lib = lib or library()
        self.info = self.lib.model(model)
        self.name = name or model
        self.parameters = dict(parameters or {})
        for key in self.parameters:
            v = self.info.by_name.get(key)
            if v is None or v.causality != "parameter":
                raise ValueError(f"{self.name}: {key} is not a parameter of {model}")
        self.messages: list[tuple[int, str]] = []
        self._logger = logger
        self._callback = LOGGER(self._log)
        self._handle = None
        self.outputs = [v for v in self.info.variables if v.causality == "output" and v.type == "Real"]
        self.inputs = [v for v in self.info.variables if v.causality == "input" and v.type == "Real"]
        self._out_vr = (ctypes.c_uint * len(self.outputs))(*[v.value_reference for v in self.outputs])
        self._out = np.zeros(len(self.outputs))

    @property
    def handle(self) -> int:
        """The instance's address in the core; a :class:`CoreError` naming the instance before
        :meth:`instantiate` and after :meth:`free_instance` (the core would be handed a null pointer).

        Returns
        -------
        int
        """
        if not self._handle:
            raise CoreError(f"{self.name}: the {self.info.name} instance does not exist in the core (not instantiated "
                            "yet, or freed): call instantiate() or start() first")
        return self._handle

    @property
    def instantiated(self) -> bool:
        """Whether the instance exists in the core (instantiated and not freed)."""
        return bool(self._handle)

    # -- life cycle (FMPy's names) -------------------------------------------------------
    def instantiate(self) -> None:
        """Create the instance in the core."""
        self._handle = self.lib.dll.hs_instantiate(self.info.name.encode(), self.name.encode(), self._callback, None,
                                                   0)
        if not self._handle:
            raise CoreError(f"{self.name}: the core could not create an instance of {self.info.name}", 4)

    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """fmi2SetupExperiment."""
        self._check(self.lib.dll.hs_setup_experiment(self.handle, 0, 0.0, start_time, stop_time is not None,
                                                     0.0 if stop_time is None else stop_time))

    def enter_initialization_mode(self) -> None:
        """fmi2EnterInitializationMode."""
        self._check(self.lib.dll.hs_enter_initialization_mode(self.handle))

    def exit_initialization_mode(self) -> None:
        """fmi2ExitInitializationMode: the model checks its parameters and builds its state."""
        self._check(self.lib.dll.hs_exit_initialization_mode(self.handle))

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep from ``t`` over ``h``."""
        self._check(self.lib.dll.hs_do_step(self.handle, t, h, 1))

    def terminate(self) -> None:
        """fmi2Terminate."""
        self._check(self.lib.dll.hs_terminate(self.handle))

    def reset(self) -> None:
        """fmi2Reset: back to the start values."""
        self._check(self.lib.dll.hs_reset(self.handle))

    def free_instance(self) -> None:
        """fmi2FreeInstance."""
        if self._handle:
            self.lib.dll.hs_free_instance(self._handle)
        self._handle = None

    def __del__(self):
        try:
            self.free_instance()
        except Exception:
            pass

    def start(self, start_time: float = 0.0, stop_time: float | None = None, parameters: dict | None = None) -> None:
        """Instantiate (if needed), set up, set the parameters and initialise: ready to step.

        Parameters
        ----------
        parameters : dict, optional
            Values beyond those given at construction.
        """
        if not self._handle:
            self.instantiate()
        self.setup_experiment(start_time, stop_time)
        self.enter_initialization_mode()
        for key, value in {**self.parameters, **(parameters or {})}.items():
            self.set(key, value)
        self.exit_initialization_mode()

    def restart(self, parameters: dict, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """Reset the instance (fmi2Reset: its start values, its state built anew at initialisation) and start it
        with ``parameters`` in place of those it had: a study's next run on the same instance, which gives what a
        fresh instance gives, to the bit (tests/test_robustness.py)."""
        for key in parameters:
            v = self.info.by_name.get(key)
            if v is None or v.causality != "parameter":
                raise ValueError(f"{self.name}: {key} is not a parameter of {self.info.name}")
        self.reset()
        self.parameters = dict(parameters)
        self.messages.clear()
        self.start(start_time, stop_time)

    # -- variables -------------------------------------------------------------------------
    def set(self, name: str, value) -> None:
        """Set one variable by name (its type decides the call)."""
        v = self._variable(name)
        vr = (ctypes.c_uint * 1)(v.value_reference)
        if v.type == "Real":
            status = self.lib.dll.hs_set_real(self.handle, vr, 1, (ctypes.c_double * 1)(float(value)))
        elif v.type in ("Integer", "Enumeration"):
            status = self.lib.dll.hs_set_integer(self.handle, vr, 1, (ctypes.c_int * 1)(int(value)))
        else:
            status = self.lib.dll.hs_set_string(self.handle, vr, 1, (ctypes.c_char_p * 1)(str(value).encode()))
        self._check(status)

    def get(self, name: str):
        """The value of one variable by name.

        Returns
        -------
        float, int or str
        """
        v = self._variable(name)
        vr = (ctypes.c_uint * 1)(v.value_reference)
        if v.type == "Real":
            out = (ctypes.c_double * 1)()
            self._check(self.lib.dll.hs_get_real(self.handle, vr, 1, out))
            return out[0]
        if v.type in ("Integer", "Enumeration"):
            out = (ctypes.c_int * 1)()
            self._check(self.lib.dll.hs_get_integer(self.handle, vr, 1, out))
            return out[0]
        out = (ctypes.c_char_p * 1)()
        self._check(self.lib.dll.hs_get_string(self.handle, vr, 1, out))
        return out[0].decode()

    def output_values(self) -> np.ndarray:
        """Every Real output, in value-reference order (:attr:`outputs`).

        Returns
        -------
        numpy.ndarray
        """
        self._check(self.lib.dll.hs_get_real(self.handle, self._out_vr, len(self.outputs),
                                             self._out.ctypes.data_as(ctypes.POINTER(ctypes.c_double))))
        return self._out.copy()

    def mode(self) -> str:
        """Where the instance is in its life cycle.

        Returns
        -------
        str
        """
        return MODES[self.lib.dll.hs_mode(self.handle)]

    # -- state -------------------------------------------------------------------------------
    def get_state(self) -> bytes:
        """Everything that evolves, serialised (fmi2GetFMUstate then fmi2SerializeFMUstate).

        Returns
        -------
        bytes
        """
        dll = self.lib.dll
        state = ctypes.create_string_buffer(dll.hs_state_size(self.handle))
        self._check(dll.hs_get_state(self.handle, state))
        size = dll.hs_serialized_size(self.handle)
        out = ctypes.create_string_buffer(size)
        self._check(dll.hs_serialize(self.handle, state, out, size))
        return out.raw

    def check_state(self, blob: bytes) -> None:
        """Refuse (raise :class:`CoreError`, the core logging why) serialised bytes that are no valid state of this
        instance's model (fmi2DeSerializeFMUstate, the state kept)."""
        state = ctypes.create_string_buffer(self.lib.dll.hs_state_size(self.handle))
        self._check(self.lib.dll.hs_deserialize(self.handle, blob, len(blob), state))

    def set_state(self, blob: bytes) -> None:
        """Restore a state from :meth:`get_state` (fmi2DeSerializeFMUstate then fmi2SetFMUstate)."""
        dll = self.lib.dll
        state = ctypes.create_string_buffer(dll.hs_state_size(self.handle))
        self._check(dll.hs_deserialize(self.handle, blob, len(blob), state))
        self._check(dll.hs_set_state(self.handle, state))

    # -- the co-simulation master's participant protocol ---------------------------------------
    def output_signals(self) -> list[VariableInfo]:
        """The Real outputs (name, value_reference, unit, discrete).

        Returns
        -------
        list of VariableInfo
        """
        return self.outputs

    def input_signals(self) -> list[VariableInfo]:
        """The Real inputs.

        Returns
        -------
        list of VariableInfo
        """
        return self.inputs

    def get_real(self, value_references) -> list[float]:
        """The Real values of ``value_references``.

        Returns
        -------
        list of float
        """
        n = len(value_references)
        out = (ctypes.c_double * n)()
        self._check(self.lib.dll.hs_get_real(self.handle, (ctypes.c_uint * n)(*value_references), n, out))
        return list(out)

    def describe(self) -> dict:
        """What a recording's metadata says of this instance.

        Returns
        -------
        dict
        """
        return {"core": str(self.lib.path), "model": self.info.name, "parameters": self.parameters,
                "defaults": self.defaults()}

    def defaults(self) -> dict:
        """Start values of the parameters.

        Returns
        -------
        dict
        """
        return {v.name: v.start for v in self.info.variables if v.causality == "parameter"}

    def last_error(self, fallback: str = "") -> str:
        """The last message of status Discard or worse, else ``fallback``.

        Returns
        -------
        str
        """
        for status, text in reversed(self.messages):
            if status >= 2:
                return text
        return fallback

    def stepper_functions(self) -> tuple[int, int, int, int]:
        """(component, fmi2SetReal, fmi2GetReal, fmi2DoStep) addresses of this instance.

        Returns
        -------
        tuple of int
        """
        return (self.handle, self.lib.address("hs_set_real"), self.lib.address("hs_get_real"),
                self.lib.address("hs_do_step"))

    def stepper_lanes(self) -> int:
        """The address of the core's batched step (``hs_do_step_lanes``), which steps several instances from one
        communication point at once, each as ``hs_do_step`` would (the master's :meth:`run_lanes`).

        Returns
        -------
        int
        """
        return self.lib.address("hs_do_step_lanes")

    def note_status(self, status: int) -> None:
        """A call returned ``status``: the core keeps its own mode, nothing to note (the participant contract)."""

    def last_message(self) -> str:
        """The last message the instance logged.

        Returns
        -------
        str
        """
        return self.lib.dll.hs_last_message(self.handle).decode("utf-8", "replace")

    # -- internals ----------------------------------------------------------------------------
    def _variable(self, name: str) -> VariableInfo:
        try:
            return self.info.by_name[name]
        except KeyError:
            raise KeyError(f"{self.info.name} has no variable {name!r}") from None

    def _log(self, env, instance, status, category, message):
        # the core names the instance in the text and escapes '%' (an FMI logger formats the message)
        text = (message.decode("utf-8", "replace") if message else "").removeprefix(f"{self.name}: ").replace("%%", "%")
        self.messages.append((status, text))
        if self._logger is not None:
            self._logger(self.name, status, text)

    def _check(self, status: int) -> None:
        if status > 1:
            raise CoreError(f"{self.name}: {self.last_message()}", status)


#: the instances a batched step takes in the lanes of one vector (hs_lanes.h)
LANES = 4


def _aligned(values) -> np.ndarray:
    """A C-contiguous copy of ``values`` whose first element is on a 32-byte boundary (a vector of the lanes)."""
    values = np.asarray(values, dtype=float)
    store = np.empty(values.size + 4)
    start = (-store.ctypes.data % 32) // 8
    out = store[start:start + values.size].reshape(values.shape)
    out[...] = values
    return out


def law_lanes_done(lib: Library | None = None) -> int:
    """How many samples the core's batched step took with their law in lanes in this process (-1: a core
    without lanes): the tests' proof that the controllers' laws were evaluated in lanes.

    Returns
    -------
    int
    """
    return int((lib or library()).dll.hs_law_lanes_done())


class Law:
    """A generated control law of the core: named gains, inputs and outputs over arrays.

    Parameters
    ----------
    name : str
        ``bs1_law``, ``bs2_law``, ``bs2_law_branch``, ...
    """

    def __init__(self, name: str, lib: Library | None = None):
        self.lib = lib or library()
        k = 0
        while True:
            pointer = self.lib.dll.hs_law_at(k)
            if not pointer:
                raise KeyError(f"the core has no law {name!r}")
            if pointer.contents.name.decode() == name:
                break
            k += 1
        law = pointer.contents
        self.name = name
        self.gains = [law.gains[i].decode() for i in range(law.n_gains)]
        self.inputs = [law.inputs[i].decode() for i in range(law.n_inputs)]
        self.output_names = [law.outputs[i].decode() for i in range(law.n_outputs)]
        self.n_constants = law.n_constants
        self._constants = _LAW_CONSTANTS(law.constants)
        self._evaluate = _LAW_EVALUATE(law.evaluate)
        self._evaluate_lanes = _LAW_EVALUATE(law.evaluate_lanes) if law.evaluate_lanes else None

    def constants(self, *gains: float) -> np.ndarray:
        """The hoisted constants from the gains (in :attr:`gains` order).

        Returns
        -------
        numpy.ndarray
        """
        if len(gains) != len(self.gains):
            raise TypeError(f"{self.name} takes the gains {self.gains}")
        g = np.array(gains, dtype=float)
        out = np.zeros(max(self.n_constants, 1))
        self._constants(doubles(g), doubles(out))
        return out[:self.n_constants]

    def evaluate(self, inputs, constants) -> np.ndarray:
        """The outputs (in :attr:`output_names` order) for ``inputs`` (in :attr:`inputs` order).

        Returns
        -------
        numpy.ndarray
        """
        x = np.ascontiguousarray(inputs, dtype=float)
        c = np.ascontiguousarray(constants, dtype=float)
        if x.shape != (len(self.inputs),):
            raise TypeError(f"{self.name} takes the inputs {self.inputs}")
        out = np.zeros(len(self.output_names))
        self._evaluate(doubles(x), doubles(c), doubles(out))
        return out

    def evaluate_lanes(self, inputs, constants) -> np.ndarray:
        """:meth:`evaluate` of 4 points at once, in the core's lanes (the batched step's): row l of the result is
        the outputs of row l of ``inputs`` with row l of ``constants``.

        Raises
        ------
        RuntimeError
            where the core has no lanes (a build without them, a machine without AVX2)
        """
        if self._evaluate_lanes is None:
            raise RuntimeError(f"{self.name}: this core evaluates no law in lanes")
        x = np.asarray(inputs, dtype=float)
        c = np.asarray(constants, dtype=float)
        if x.shape != (LANES, len(self.inputs)) or c.shape != (LANES, self.n_constants):
            raise TypeError(f"{self.name} in lanes takes {LANES} rows of the inputs {self.inputs} and of its "
                            f"{self.n_constants} constants")
        # lane-minor ([value][lane]) and 32-byte aligned, as the lanes' vectors are
        vin, vc = _aligned(x.T), _aligned(c.T)
        out = _aligned(np.zeros((len(self.output_names), LANES)))
        self._evaluate_lanes(doubles(vin), doubles(vc), doubles(out))
        return out.T.copy()

    def __call__(self, inputs: dict, constants) -> dict:
        """The outputs by name, for inputs by name.

        Returns
        -------
        dict
        """
        return dict(zip(self.output_names, self.evaluate([inputs[n] for n in self.inputs], constants)))


def doubles(array: np.ndarray):
    """A contiguous float64 array as the ``double *`` a core function takes (the array must outlive the call).

    Returns
    -------
    ctypes.POINTER(ctypes.c_double)
    """
    return array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def simulate(model: str, step_size: float, n_steps: int, parameters: dict | None = None, inputs=None,
             start_time: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Run one model alone on the grid t_k = start + k h, its inputs given for each step.

    Parameters
    ----------
    inputs : callable, optional
        ``inputs(k) -> {name: value}`` before step k.

    Returns
    -------
    times : numpy.ndarray
        The n_steps + 1 communication points.
    outputs : numpy.ndarray
        The Real outputs (in :attr:`Instance.outputs` order) at each point.
    """
    instance = Instance(model, parameters=parameters)
    instance.start(start_time)
    h_ns, t0_ns = round(step_size * 1e9), round(start_time * 1e9)
    times = (t0_ns + h_ns * np.arange(n_steps + 1, dtype=np.int64)) / 1e9
    out = np.empty((n_steps + 1, len(instance.outputs)))
    out[0] = instance.output_values()
    for k in range(n_steps):
        for name, value in (inputs(k) if inputs else {}).items():
            instance.set(name, value)
        instance.do_step(times[k], times[k + 1] - times[k])
        out[k + 1] = instance.output_values()
    instance.free_instance()
    return times, out
