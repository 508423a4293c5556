"""A Model Exchange FMU as a participant of the co-simulation: the master integrates it.

:class:`ExchangeParticipant` drives an FMI 2.0 or 3.0 Model Exchange FMU through FMPy's
bindings and integrates its continuous states between communication points with scipy's
stiff BDF solver (relative tolerance ``rtol``, absolute tolerances ``rtol`` times the FMU's
nominals, the Jacobian from the FMU's directional derivatives where it provides them), the
inputs held over each step.  At every communication point it runs an event iteration (the
inputs may have stepped), and where an event indicator changed sign over a step it locates
the crossing and handles the event there, so the solver restarts behind every switch of
the model.

To the compiled stepping loop it looks like any co-simulation participant: its
fmi2SetReal, fmi2GetReal and fmi2DoStep are C callbacks into this module, so a loop may
mix it with co-simulation FMUs of either FMI version.  It is slower than a co-simulation
FMU that integrates itself (Python calls the model's functions at every solver stage): it is
there to run a plant offered only as Model Exchange, and to check one against its
co-simulation twin.
"""
from __future__ import annotations

import ctypes

import numpy as np

from .participant import ABI_FMI2, CoSimulationError, FmuParticipant, _raw

_SET = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32), ctypes.c_size_t,
                        ctypes.POINTER(ctypes.c_double))
_GET = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32), ctypes.c_size_t,
                        ctypes.POINTER(ctypes.c_double))
_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


class ExchangeParticipant(FmuParticipant):
    """One Model Exchange FMU instance, integrated by the master between communication points.

    Parameters
    ----------
    name, path, parameters, logger, cache
        As for :class:`cosim.participant.FmuParticipant`.
    rtol : float
        Relative tolerance of the integration.
    """

    interface_name = "Model Exchange"

    def __init__(self, name, path, parameters=None, logger=None, cache=None, rtol: float = 1e-8):
        super().__init__(name, path, parameters, logger, cache)
        self.stepper_abi = ABI_FMI2  # its callbacks have fmi2's shapes, whatever the FMU's version
        self.rtol = float(rtol)
        self._error: str | None = None

    def _interface(self):
        return self.md.modelExchange

    def _fmu_class(self):
        if self.fmi_version == 3:
            from fmpy.fmi3 import FMU3Model
            return FMU3Model
        from fmpy.fmi2 import FMU2Model
        return FMU2Model

    # -- life cycle ------------------------------------------------------------------------------
    def instantiate(self) -> None:
        super().instantiate()
        dll, p, n = self.fmu.dll, ctypes.c_void_p, ctypes.c_size_t
        self.n_states = len(self.md.derivatives)
        self.n_indicators = (len(self.md.eventIndicators) if self.fmi_version == 3
                             else int(self.md.numberOfEventIndicators or 0))
        v = 3 if self.fmi_version == 3 else 2
        self._me = {
            "set_time": _raw(dll, f"fmi{v}SetTime", [p, ctypes.c_double]),
            "set_states": _raw(dll, f"fmi{v}SetContinuousStates", [p, p, n]),
            "get_states": _raw(dll, f"fmi{v}GetContinuousStates", [p, p, n]),
            "nominals": _raw(dll, f"fmi{v}GetNominalsOfContinuousStates", [p, p, n]),
            "derivatives": _raw(dll, "fmi3GetContinuousStateDerivatives" if v == 3 else "fmi2GetDerivatives",
                                [p, p, n]),
            "indicators": _raw(dll, f"fmi{v}GetEventIndicators", [p, p, n]),
            "enter_event": _raw(dll, f"fmi{v}EnterEventMode", [p]),
            "enter_continuous": _raw(dll, f"fmi{v}EnterContinuousTimeMode", [p]),
            "completed": _raw(dll, f"fmi{v}CompletedIntegratorStep", [p, ctypes.c_int if v == 2 else ctypes.c_bool,
                                                                        p, p]),
        }
        if v == 3:
            self._me["directional"] = _raw(dll, "fmi3GetDirectionalDerivative", [p, p, n, p, n, p, n, p, n])
            self._me["discrete"] = _raw(dll, "fmi3UpdateDiscreteStates", [p] * 7)
        else:
            self._me["directional"] = _raw(dll, "fmi2GetDirectionalDerivative", [p, p, n, p, n, p, p])
            self._me["discrete"] = _raw(dll, "fmi2NewDiscreteStates", [p, p])
        self._x = np.zeros(self.n_states)
        self._dx = np.zeros(self.n_states)
        self._z = np.zeros(max(self.n_indicators, 1))
        state_of = {u.variable.name: u.variable.derivative.valueReference for u in self.md.derivatives}
        self._state_vr = [state_of[u.variable.name] for u in self.md.derivatives]
        self._derivative_vr = [u.variable.valueReference for u in self.md.derivatives]
        self._directional = bool(self._interface().providesDirectionalDerivative)

    def exit_initialization_mode(self, t: float = 0.0) -> None:
        """fmi2ExitInitializationMode, the event iteration, then continuous-time mode at ``t``."""
        super().exit_initialization_mode(t)
        self._time = t
        self._event(t)
        nominals = np.zeros(self.n_states)
        self._check(self._me["nominals"](self.component, nominals.ctypes.data, self.n_states), "nominals", t)
        self._atol = self.rtol * np.abs(nominals)

    def _event(self, t: float) -> None:
        """The event iteration at ``t``: event mode, discrete states until they settle, continuous-time mode."""
        if self._in_continuous_time:
            self._check(self._me["enter_event"](self.component), "EnterEventMode", t)
        for _ in range(100):
            info = self._update_discrete_states(t)
            if not info:
                break
        else:
            raise CoSimulationError(self.name, t, "the event iteration did not settle in 100 rounds")
        self._check(self._me["enter_continuous"](self.component), "EnterContinuousTimeMode", t)
        self._in_continuous_time = True
        self._get_states(t)

    _in_continuous_time = False
    _time = 0.0

    def _update_discrete_states(self, t: float) -> bool:
        """One round of fmi2NewDiscreteStates / fmi3UpdateDiscreteStates: whether another is needed."""
        if self.fmi_version == 3:
            flags = [ctypes.c_bool() for _ in range(5)]
            when = ctypes.c_double()
            self._check(self._me["discrete"](self.component, *[ctypes.byref(b) for b in flags], ctypes.byref(when)),
                        "fmi3UpdateDiscreteStates", t)
            if flags[1].value:
                raise CoSimulationError(self.name, t, "the FMU asked to terminate the simulation")
            return flags[0].value
        from fmpy.fmi2 import fmi2EventInfo
        info = fmi2EventInfo()
        self._check(self._me["discrete"](self.component, ctypes.byref(info)), "fmi2NewDiscreteStates", t)
        if info.terminateSimulation:
            raise CoSimulationError(self.name, t, "the FMU asked to terminate the simulation")
        return bool(info.newDiscreteStatesNeeded)

    # -- the model's functions ----------------------------------------------------------------------
    def _get_states(self, t: float) -> None:
        self._check(self._me["get_states"](self.component, self._x.ctypes.data, self.n_states),
                    "GetContinuousStates", t)

    def _at(self, t: float, x: np.ndarray) -> None:
        self._check(self._me["set_time"](self.component, t), "SetTime", t)
        x = np.ascontiguousarray(x, dtype=float)
        self._check(self._me["set_states"](self.component, x.ctypes.data, self.n_states), "SetContinuousStates", t)

    def _f(self, t: float, x: np.ndarray) -> np.ndarray:
        self._at(t, x)
        self._check(self._me["derivatives"](self.component, self._dx.ctypes.data, self.n_states), "GetDerivatives",
                    t)
        return self._dx.copy()

    def _jacobian(self, t: float, x: np.ndarray) -> np.ndarray:
        """d f / d x by the FMU's directional derivatives, one seed per state."""
        self._at(t, x)
        n = self.n_states
        jac = np.empty((n, n))
        unknown = (ctypes.c_uint32 * n)(*self._derivative_vr)
        known = (ctypes.c_uint32 * n)(*self._state_vr)
        seed, out = np.zeros(n), np.zeros(n)
        for j in range(n):
            seed[:] = 0.0
            seed[j] = 1.0
            if self.fmi_version == 3:
                status = self._me["directional"](self.component, unknown, n, known, n, seed.ctypes.data, n,
                                                 out.ctypes.data, n)
            else:
                status = self._me["directional"](self.component, unknown, n, known, n, seed.ctypes.data,
                                                 out.ctypes.data)
            self._check(status, "GetDirectionalDerivative", t)
            jac[:, j] = out
        return jac

    def _indicators(self, t: float, x: np.ndarray) -> np.ndarray:
        self._at(t, x)
        self._check(self._me["indicators"](self.component, self._z.ctypes.data, self.n_indicators),
                    "GetEventIndicators", t)
        return self._z[:self.n_indicators].copy()

    # -- stepping --------------------------------------------------------------------------------------
    def do_step(self, t: float, h: float) -> None:
        """Integrate from ``t`` to ``t + h`` with the inputs held, handling the events on the way."""
        from scipy.integrate import solve_ivp
        self._event(t)  # the inputs may have stepped at t
        end = t + h
        before = self._indicators(t, self._x)
        while True:
            sol = solve_ivp(self._f, (t, end), self._x, method="BDF", rtol=self.rtol, atol=self._atol,
                            jac=self._jacobian if self._directional else None, dense_output=True)
            if not sol.success:
                raise CoSimulationError(self.name, t, f"the integration failed: {sol.message}")
            after = self._indicators(end, sol.y[:, -1])
            crossed = np.flatnonzero(np.sign(after) != np.sign(before))
            if len(crossed) == 0:
                break
            # the first crossing, by bisection on the dense output: the event is handled there
            lo, hi = t, end
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                z = self._indicators(mid, sol.sol(mid))
                if np.any(np.sign(z[crossed]) != np.sign(before[crossed])):
                    hi = mid
                else:
                    lo = mid
                if hi - lo <= 1e-12 * max(1.0, abs(hi)):
                    break
            self._x = sol.sol(hi)
            self._complete(hi)
            self._event(hi)
            before = self._indicators(hi, self._x)
            t = hi
            if end - t <= 1e-12 * max(1.0, abs(end)):
                break
        if t < end:
            self._x = sol.y[:, -1].copy()
            self._complete(end)
        self._time = end

    def _complete(self, t: float) -> None:
        self._at(t, self._x)
        flag = ctypes.c_bool if self.fmi_version == 3 else ctypes.c_int
        enter, terminate = flag(), flag()
        self._check(self._me["completed"](self.component, True, ctypes.byref(enter), ctypes.byref(terminate)),
                    "CompletedIntegratorStep", t)
        if terminate.value:
            raise CoSimulationError(self.name, t, "the FMU asked to terminate the simulation")

    # -- what the compiled stepping loop calls ------------------------------------------------------------
    def stepper_functions(self) -> tuple[int, int, int, int]:
        """C callbacks with the shapes of fmi2SetReal, fmi2GetReal and fmi2DoStep, into this participant.

        Returns
        -------
        tuple of int
        """
        def guarded(call):
            def run(*args):
                try:
                    call(*args)
                    return 0
                except CoSimulationError as err:
                    self.log(err.status if err.status is not None else 3, err.message)
                    return err.status if err.status is not None else 3
                except Exception as err:  # noqa: BLE001 - a C caller cannot take an exception
                    self.log(3, f"{type(err).__name__}: {err}")
                    return 3
            return run

        def set_real(c, vr, n, values):
            f = self._functions["Real"][0]
            args = (n,) if self.fmi_version == 3 else ()
            self._check(f(self.component, vr, n, values, *args), "fmi2SetReal", self._time)

        def get_real(c, vr, n, values):
            f = self._functions.get("fmi2GetReal") or self._functions["fmi3GetFloat64"]
            args = (n,) if self.fmi_version == 3 else ()
            self._check(f(self.component, vr, n, values, *args), "fmi2GetReal", self._time)

        def do_step(c, t, h, flag):
            self.do_step(t, h)

        self._callbacks_kept = (_SET(guarded(set_real)), _GET(guarded(get_real)), _STEP(guarded(do_step)))
        address = lambda f: ctypes.cast(f, ctypes.c_void_p).value  # noqa: E731
        return (self.component, *(address(f) for f in self._callbacks_kept))
