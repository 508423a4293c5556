"""pythonfmu glue shared by every pythonfmu FMU of the project (bundled into each FMU, renamed per build).

A pythonfmu FMU's class is ``class Plant(CoreSlave): model = "Plant"``: this
module turns pythonfmu's calls into calls of the compiled core bundled
beside it (``core.py`` is hydroservo's ctypes binding, ``linux64/`` and
``win64/`` the core built for the FMU's one model).  The core does
everything an FMU must: the life cycle, the checks of every value against
its physical range, the errors naming the culprit, the FMU state.  Its
messages go to pythonfmu's log queue with their status; the FMU's binary
(the status shim) then returns fmi2Error from a call during which an error
was logged, which pythonfmu alone cannot.

The modelDescription is the one the builder wrote for the model
(``modelDescription.xml`` in the bundle), the same as the native FMU's but
for the GUID and the generation tool.
"""
from __future__ import annotations

import ctypes
import sys
from pathlib import Path
from xml.etree.ElementTree import parse

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from .core import Instance, Library

#: The value reference no variable has on which the status shim hands this instance serialised bytes to check
#: (as hexadecimal text) before pythonfmu deserialises them: pythonfmu calls its deserialiser on the class, where
#: no instance can say why it refuses them (status_shim.c, fmi2DeSerializeFMUstate).
STATE_CHECK_VR = 0xFFFFFFFE
#: This bundle's name: unique to the model and the build, so a module of this name anywhere in the process is
#: this very code (imported perhaps from another FMU of the same build, whose folder a host may have deleted since).
BUNDLE = __name__.split(".")[0]
_LIBRARY = None


def _bundle(resources) -> Path:
    """This FMU's own copy of the bundle: files are read from there, never from where the module came from."""
    return Path(resources) / BUNDLE


def _library(resources) -> Library:
    global _LIBRARY
    if _LIBRARY is None:
        folder, name = ("win64", "hscore.dll") if sys.platform == "win32" else ("linux64", "libhscore.so")
        _LIBRARY = Library(_bundle(resources) / folder / name)
    return _LIBRARY


class CoreSlave(Fmi2Slave):
    """A pythonfmu slave over one instance of the core model :attr:`model`."""

    model: str = ""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = self.model
        self._core = Instance(self.model, name=self.instance_name, logger=self._forward, lib=_library(self.resources))
        self._core.instantiate()
        self._handle = self._core.handle
        self._dll = self._core.lib.dll
        n = len(self._core.info.variables)
        self._vr = (ctypes.c_uint * n)()
        self._reals = (ctypes.c_double * n)()
        self._integers = (ctypes.c_int * n)()
        self._strings = (ctypes.c_char_p * n)()

    # -- what pythonfmu's export library calls ------------------------------------------------
    def to_xml(self, model_options=None):
        return parse(_bundle(self.resources) / "modelDescription.xml").getroot()

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._call = "fmi2SetupExperiment"
        self._dll.hs_setup_experiment(self._handle, tolerance is not None, 0.0 if tolerance is None else tolerance,
                                      start_time, stop_time is not None, 0.0 if stop_time is None else stop_time)

    def enter_initialization_mode(self):
        self._call = "fmi2EnterInitializationMode"
        self._dll.hs_enter_initialization_mode(self._handle)

    def exit_initialization_mode(self):
        self._call = "fmi2ExitInitializationMode"
        self._dll.hs_exit_initialization_mode(self._handle)

    def do_step(self, current_time, step_size):
        self._call = "fmi2DoStep"
        return self._dll.hs_do_step(self._handle, current_time, step_size, 1) <= 1

    def terminate(self):
        self._call = "fmi2Terminate"
        self._dll.hs_terminate(self._handle)

    def get_real(self, vrs):
        self._call = "fmi2GetReal"
        n = self._fill(vrs)
        self._dll.hs_get_real(self._handle, self._vr, n, self._reals)
        return self._reals[:n]

    def set_real(self, vrs, values):
        self._call = "fmi2SetReal"
        n = self._fill(vrs)
        self._reals[:n] = values
        self._dll.hs_set_real(self._handle, self._vr, n, self._reals)

    def get_integer(self, vrs):
        self._call = "fmi2GetInteger"
        n = self._fill(vrs)
        self._dll.hs_get_integer(self._handle, self._vr, n, self._integers)
        return self._integers[:n]

    def set_integer(self, vrs, values):
        self._call = "fmi2SetInteger"
        n = self._fill(vrs)
        self._integers[:n] = values
        self._dll.hs_set_integer(self._handle, self._vr, n, self._integers)

    def get_boolean(self, vrs):
        self._call = "fmi2GetBoolean"
        n = self._fill(vrs)
        self._dll.hs_get_boolean(self._handle, self._vr, n, self._integers)
        return [False] * n

    def set_boolean(self, vrs, values):
        self._call = "fmi2SetBoolean"
        n = self._fill(vrs)
        self._dll.hs_set_boolean(self._handle, self._vr, n, self._integers)

    def get_string(self, vrs):
        self._call = "fmi2GetString"
        n = self._fill(vrs)
        self._dll.hs_get_string(self._handle, self._vr, n, self._strings)
        return [(s or b"").decode() for s in self._strings[:n]]

    def set_string(self, vrs, values):
        self._call = "fmi2SetString"
        if len(vrs) == 1 and vrs[0] & 0xFFFFFFFF == STATE_CHECK_VR:  # pythonfmu may pass it as a signed int
            self._call = "fmi2DeSerializeFMUstate"
            try:
                self._core.check_state(bytes.fromhex(values[0]))
            except Exception:
                pass  # the core has logged why: fmi2Error through the status shim
            return
        n = self._fill(vrs)
        self._strings[:n] = [str(v).encode() for v in values]
        self._dll.hs_set_string(self._handle, self._vr, n, self._strings)

    # FMU states are the core's serialised states, so serialising them is the identity; the core checks the bytes
    # as it would any state from outside, where they are deserialised and again where they are set, and logs why
    # it refuses them: fmi2Error through the status shim
    def _get_fmu_state(self):
        self._call = "fmi2GetFMUstate"
        return self._core.get_state()

    def _set_fmu_state(self, state):
        self._call = "fmi2SetFMUstate"
        try:
            self._core.set_state(bytes(state))
        except Exception:
            pass  # the core has logged why

    @staticmethod
    def _fmu_state_to_bytes(state):
        return bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state):
        return bytes(state)  # the status shim had this instance check them (STATE_CHECK_VR)

    def __del__(self):
        core = getattr(self, "_core", None)
        if core is not None:
            core.free_instance()

    # -- internals ---------------------------------------------------------------------------------
    def _fill(self, vrs) -> int:
        n = len(vrs)
        if n > len(self._vr):
            self._vr = (ctypes.c_uint * n)()
            self._reals = (ctypes.c_double * n)()
            self._integers = (ctypes.c_int * n)()
            self._strings = (ctypes.c_char_p * n)()
        self._vr[:n] = vrs
        return n

    def _forward(self, instance, status, message):
        # named in the text, as the native FMUs do, for hosts that print the text alone; the core names the
        # operation ("step refused: ..."), this glue the fmi2 function called
        call = getattr(self, "_call", "fmi2Instantiate")
        text = message if message.startswith(call) else f"{call}: {message}"
        self.log(f"{instance}: {text}".replace("%", " percent"), Fmi2Status(status))
