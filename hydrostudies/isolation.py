"""Where the runs of a foreign controller happen: a sandbox of this process's own (:mod:`cosim.sandbox`).

Every run whose controller is a foreign FMU (:mod:`hydrostudies.contenders`) goes through :func:`call`: the
run, its FMUs and its recording live in one child process per worker, kept across runs (the FMU instantiated
once and reset between them), so that

* a segmentation fault in the FMU's binary ends the child, not the worker: the run is recorded as failed
  (``fmu_crashed``, with the signal), and the next run starts a fresh child;
* a ``doStep`` that never returns is cut off at the run's time limit (:data:`RUN_TIMEOUT`, ``--run-timeout``):
  ``fmu_hung``;
* an fmi2Error or fmi3Error is the run's own failure (``fmu_error``, with the FMU's message), as for any FMU.

The built-in controllers keep running in the worker itself: their code is this project's.
"""
from __future__ import annotations

import os

from cosim.sandbox import Crashed, Raised, Sandbox, TimedOut

#: Seconds a run of a foreign controller may take before it counts as hung (``--run-timeout``): a 20 s run of
#: a pythonfmu controller takes some 2 s, a native one some 0.1 s.
RUN_TIMEOUT = 300.0
#: Environment variable that carries ``--run-timeout`` to the workers of a study.
TIMEOUT_VARIABLE = "HYDROSERVO_RUN_TIMEOUT"

#: What a loop imports (FMPy, the master, the scenarios), imported when the sandbox starts.  The criteria and
#: their filters (scipy.signal, 1.4 s to import) are computed by the worker from the signals the sandbox returns.
PRELOAD = ("fmpy.fmi2", "fmpy.fmi3", "cosim.master", "hydrostudies.robustness", "hydrostudies.cli")

_SANDBOX: Sandbox | None = None


def sandbox() -> Sandbox:
    """This process's sandbox (started at its first call).

    Returns
    -------
    Sandbox
    """
    global _SANDBOX
    if _SANDBOX is None:
        # what a run imports, imported once when the sandbox starts: no run's time limit pays for it
        _SANDBOX = Sandbox(preload=PRELOAD)
    return _SANDBOX


def run_timeout(value: float | None = None) -> float:
    """The time limit of a run: ``value``, else the environment's, else :data:`RUN_TIMEOUT`.

    Returns
    -------
    float
    """
    if value is not None:
        return float(value)
    try:
        return float(os.environ.get(TIMEOUT_VARIABLE, RUN_TIMEOUT))
    except ValueError:
        return RUN_TIMEOUT


class RunFailed(RuntimeError):
    """A sandboxed run that did not return: ``status`` is its failure kind (``fmu_crashed``, ``fmu_hung`` or
    ``fmu_error``), the message names the FMU."""

    def __init__(self, status: str, message: str):
        super().__init__(message)
        self.status = status


def call(function, *args, who: str, timeout: float | None = None):
    """``function(*args)`` in the sandbox, within the run's time limit.

    Parameters
    ----------
    who : str
        The foreign FMU, for the message (``PD.fmu``).

    Returns
    -------
    object

    Raises
    ------
    RunFailed
    """
    limit = run_timeout(timeout)
    try:
        return sandbox().call(function, *args, timeout=limit)
    except Crashed as err:
        raise RunFailed("fmu_crashed", f"{who} crashed: {err}") from None
    except TimedOut:
        raise RunFailed("fmu_hung", f"{who} hung: the run did not end within its time limit of {limit:g} s "
                                    "(--run-timeout); its sandbox was killed") from None
    except Raised as err:
        raise RunFailed("fmu_error", f"{who}: {err.kind}: {err}") from None
