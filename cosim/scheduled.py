"""An FMI 3.0 Scheduled Execution FMU as a participant of the co-simulation: the master ticks its clock.

:class:`ScheduledParticipant` instantiates a Scheduled Execution FMU through FMPy and reads the
interval of its one periodic input clock after initialisation (``fmi3GetIntervalDecimal``).
The master's compiled stepping loop then activates that clock once per communication step
(``fmi3ActivateModelPartition`` at the step's start, its inputs set before and its outputs read
after), so the communication step must equal the clock's interval: the master refuses a loop
where it does not.  A controller sampled at T_s is then its co-simulation twin to the bit.

What a tool needs to run such an FMU by itself: Scheduled Execution, and a scheduler that
activates a periodic input clock of fixed interval at every tick, setting the clocked inputs
before and reading the clocked outputs after each activation.
"""
from __future__ import annotations

import ctypes
from pathlib import Path

from .participant import ABI_CLOCKED, CoSimulationError, FmuParticipant, _raw


class ScheduledParticipant(FmuParticipant):
    """One Scheduled Execution FMU instance, its periodic clock ticked by the master once per step.

    Parameters
    ----------
    name, path, parameters, logger, cache
        As for :class:`cosim.participant.FmuParticipant`.
    """

    interface_name = "Scheduled Execution"

    def __init__(self, name: str, path: Path, parameters: dict | None = None, logger=None, cache: Path | None = None):
        super().__init__(name, path, parameters, logger, cache)
        clocks = [v for v in self.md.modelVariables if v.type == "Clock" and v.causality == "input"]
        if len(clocks) != 1:
            raise ValueError(f"{self.path} has {len(clocks)} input clocks; a participant the master ticks has one")
        self.clock = clocks[0]
        #: the compiled loop activates the clock in place of fmi3DoStep
        self.stepper_abi = ABI_CLOCKED
        self.stepper_clock = self.clock.valueReference
        #: the clock's interval, known after initialisation
        self.clock_interval: float | None = None

    def _interface(self):
        return self.md.scheduledExecution

    def _fmu_class(self):
        from fmpy.fmi3 import FMU3ScheduledExecution
        return FMU3ScheduledExecution

    def _instantiate3(self, unzipdir: Path) -> None:
        from fmpy.fmi3 import fmi3ClockUpdateCallback, fmi3LockPreemptionCallback, fmi3LogMessageCallback, \
            fmi3UnlockPreemptionCallback
        self.fmu = self._fmu_class()(guid=self.guid, unzipDirectory=str(unzipdir),
                                     modelIdentifier=self._interface().modelIdentifier, instanceName=self.name)
        # the callbacks live as long as the participant: the FMU may call them at any time
        self._kept = (fmi3LogMessageCallback(self._log_message()), fmi3ClockUpdateCallback(lambda env: None),
                      fmi3LockPreemptionCallback(lambda: None), fmi3UnlockPreemptionCallback(lambda: None))
        resources = (str(Path(unzipdir) / "resources") + "/").encode()
        component = self.fmu.fmi3InstantiateScheduledExecution(
            self.name.encode(), self.guid.encode(), resources, False, False, None, *self._kept)
        if not component:
            raise CoSimulationError(self.name, 0.0, self.last_error("fmi3InstantiateScheduledExecution failed"),
                                    status=4)
        self.fmu.component = component
        self.component = component
        super()._bind3()

    def exit_initialization_mode(self, t: float = 0.0) -> None:
        """fmi3ExitInitializationMode, then the clock's interval."""
        super().exit_initialization_mode(t)
        f = _raw(self.fmu.dll, "fmi3GetIntervalDecimal", [ctypes.c_void_p] * 2 + [ctypes.c_size_t] +
                 [ctypes.c_void_p] * 2)
        interval, qualifier = ctypes.c_double(), ctypes.c_int()
        self._check(f(self.component, ctypes.byref(ctypes.c_uint32(self.clock.valueReference)), 1,
                      ctypes.byref(interval), ctypes.byref(qualifier)), "fmi3GetIntervalDecimal", t)
        if qualifier.value == 0 or not interval.value > 0.0:
            raise CoSimulationError(self.name, t, f"the clock {self.clock.name} has no interval after initialisation")
        self.clock_interval = interval.value

    def do_step(self, t: float, h: float) -> None:
        """One tick of the clock at ``t`` (``h`` must be its interval)."""
        if self.clock_interval is not None and abs(h - self.clock_interval) > 1e-9 * self.clock_interval:
            raise CoSimulationError(self.name, t, f"its clock ticks every {self.clock_interval:g} s, not {h:g} s")
        self._call("fmi3ActivateModelPartition", self.clock.valueReference, t, t=t)

    def stepper_calls(self) -> tuple[str, str, str]:
        """The compiled stepper activates the clock in place of fmi3DoStep.

        Returns
        -------
        tuple of str
        """
        return "fmi3SetFloat64", "fmi3GetFloat64", "fmi3ActivateModelPartition"
