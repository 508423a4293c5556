"""The closed loops the command line runs: which FMUs, in which order, with which parameters.

A scenario is data about FMUs (file names, parameter names and values,
signal names), nothing about what the FMUs compute.  The loop is always
Reference -> controller -> Plant, connected by signal name.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .master import CoSimulation, Recording, Slave

#: Controller name on the command line -> FMU file stem.
CONTROLLERS = {"pi": "PI", "bs1": "BS1", "bs2": "BS2"}
#: Reference name on the command line -> parameters of Reference.fmu.
REFERENCES = {"sine": {"shape": 0}, "step": {"shape": 1}}
DEFAULT_FMU_DIR = Path("build") / "fmus"
T_END = 20.0
STEP_SIZE = 1e-3


@dataclass
class Scenario:
    """One closed-loop run."""

    controller: str
    reference: str
    t_end: float = T_END
    step_size: float = STEP_SIZE
    scheme: str = "gauss-seidel"
    fmu_dir: Path = DEFAULT_FMU_DIR
    #: extra parameters: {"Plant": {"p_s": 4e6}, ...}
    parameters: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        return f"{self.controller}_{self.reference}"

    def fmu_path(self, stem: str) -> Path:
        path = Path(self.fmu_dir) / f"{stem}.fmu"
        if not path.exists():
            raise FileNotFoundError(f"{path} not found (build the FMUs with: python build_fmus.py)")
        return path

    def slaves(self) -> list[Slave]:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller {self.controller!r} is not one of {sorted(CONTROLLERS)}")
        if self.reference not in REFERENCES:
            raise ValueError(f"reference {self.reference!r} is not one of {sorted(REFERENCES)}")
        controller = CONTROLLERS[self.controller]
        parameters = {
            "Reference": dict(REFERENCES[self.reference]),
            controller: {"T_s": self.step_size},
            "Plant": {},
        }
        for fmu, values in self.parameters.items():
            if fmu not in parameters:
                raise ValueError(f"no FMU named {fmu!r} in the loop (Reference, {controller}, Plant)")
            parameters[fmu].update(values)
        return [Slave(name, self.fmu_path(name), parameters[name]) for name in ("Reference", controller, "Plant")]

    def write_ssp(self, path: Path) -> Path:
        """This loop as an SSP 1.0 package (the FMUs, connections by name, parameters, step size)."""
        from .ssp import write_ssp
        slaves = self.slaves()
        return write_ssp(path, f"HydraulicServo_{self.controller}", {s.name: s.path for s in slaves},
                         {s.name: s.parameters for s in slaves}, self.step_size, self.t_end)

    def describe(self) -> dict:
        return {"controller": self.controller, "reference": self.reference, "t_end": self.t_end,
                "step_size": self.step_size, "scheme": self.scheme, "parameters": self.parameters}

    def run(self, progress=None) -> Recording:
        return CoSimulation(self.slaves(), self.step_size, self.scheme).run(self.t_end, progress=progress)


def spool_limit(recording: Recording) -> float:
    """The Plant's spool limit x_v_max as the run used it [m]."""
    plant = recording.metadata["fmus"]["Plant"]
    if "x_v_max" in plant["parameters"]:
        return float(plant["parameters"]["x_v_max"])
    return float(plant["defaults"]["x_v_max"])


def summary(recording: Recording) -> dict:
    """RMS and maximum tracking error, spool saturation, wall time and real-time factor."""
    e = recording["y_r"] - recording["y"]
    x_v = np.abs(recording["x_v"])
    limit = spool_limit(recording)
    duration = recording.time[-1] - recording.time[0]
    wall = recording.metadata.get("wall_time", float("nan"))
    return {
        "rms_error": float(np.sqrt(np.mean(e ** 2))),
        "max_error": float(np.max(np.abs(e))),
        "max_spool_opening": float(x_v.max()),
        "spool_saturated": bool(x_v.max() >= limit * (1.0 - 1e-6)),
        "saturated_fraction": float(np.mean(x_v >= limit * (1.0 - 1e-6))),
        "wall_time": wall,
        "real_time_factor": float(duration / wall) if wall > 0 else float("nan"),
    }
