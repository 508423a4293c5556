"""The plant from Python: an instance stepped by hand, and the equations of one variant.

Nothing here computes physics: :class:`Plant` steps the core's Plant model and
:class:`Equations` evaluates its generated right-hand side and Jacobian (for
tests against reference solvers, and for linear analysis).
"""
from __future__ import annotations

import numpy as np

from hydroservo import core

from . import REALISTIC, binding, layout


class Plant:
    """One Plant instance of the core, stepped by hand.

    Parameters
    ----------
    values : dict, optional
        Parameters by name (the Plant's defaults otherwise).
    friction, hydraulics, valve : int, optional
        The variant (the realistic plant by default).
    """

    def __init__(self, values: dict | None = None, friction: int = REALISTIC["friction"],
                 hydraulics: int = REALISTIC["hydraulics"], valve: int = REALISTIC["valve"]):
        parameters = dict(values or {})
        parameters.update(friction=friction, hydraulics=hydraulics, valve=valve)
        self.instance = core.Instance("Plant", parameters=parameters)
        self.instance.start()
        self.t = 0.0
        self.names = [v.name for v in self.instance.outputs]

    def step(self, duration: float, i_v: float, f_ext: float = 0.0) -> None:
        """Advance by ``duration`` with the inputs held; raise :class:`hydroservo.core.CoreError` on failure."""
        self.instance.set("i_v", i_v)
        self.instance.set("F_ext", f_ext)
        self.instance.do_step(self.t, duration)
        self.t += duration

    @property
    def out(self) -> dict:
        """The outputs by name.

        Returns
        -------
        dict
        """
        return dict(zip(self.names, self.instance.output_values()))

    @property
    def s(self) -> np.ndarray:
        """The state vector (:data:`fmus.plant.layout.STATES`).

        Returns
        -------
        numpy.ndarray
        """
        return binding.state(self.instance)[0]

    @property
    def steps(self) -> int:
        """Integration steps accepted so far.

        Returns
        -------
        int
        """
        return binding.state(self.instance)[1]


class Equations:
    """The generated equations of one variant with given parameters and inputs.

    Parameters
    ----------
    values : dict
        Parameters (and inputs i_v, F_ext) by name; the rest at their start values.
    friction, hydraulics, valve : int
        The variant.
    """

    def __init__(self, values: dict, friction: int, hydraulics: int, valve: int):
        self.variant = layout.variant_index(friction, hydraulics, valve)
        self.r = binding.real_values(values)
        self._input = {v.name: v.index for v in core.library().model("Plant").variables
                       if v.causality == "input"}

    def _with(self, i_v: float, f_ext: float) -> np.ndarray:
        r = self.r.copy()
        r[self._input["i_v"]] = i_v
        r[self._input["F_ext"]] = f_ext
        return r

    def rhs(self, s, i_v: float = 0.0, f_ext: float = 0.0) -> np.ndarray:
        """ds/dt.

        Returns
        -------
        numpy.ndarray
        """
        return binding.rhs(self.variant, s, self._with(i_v, f_ext))

    def jacobian(self, s, i_v: float = 0.0, f_ext: float = 0.0) -> np.ndarray:
        """d(ds/dt)/ds.

        Returns
        -------
        numpy.ndarray
        """
        return binding.jacobian(self.variant, s, self._with(i_v, f_ext))

    def outputs(self, s, i_v: float = 0.0, f_ext: float = 0.0) -> dict:
        """The Plant's outputs at state ``s``, by name.

        Returns
        -------
        dict
        """
        r = binding.outputs(self.variant, s, self._with(i_v, f_ext))
        return {v.name: r[v.index] for v in core.library().model("Plant").variables
                if v.causality == "output" and not v.name.endswith("_m")}  # the sensors are the instance's
