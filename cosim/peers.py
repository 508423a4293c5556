"""Running an SSP package in other FMI tools, for comparison with this master.

* :func:`run_ecos`: ecos (through ecospy), another fixed-step master that reads SSP;
* :func:`run_libcosim`: libcosim (through libcosimpy), whose fixed-step
  algorithm steps every FMU on the values of the previous communication
  point: our ``"jacobi"`` scheme.
* :func:`run_fmpy_ssp`: FMPy's SSP runner (``fmpy.ssp.simulation``), also
  Jacobi, with differences of its own: it starts every connector at 0
  instead of the FMUs' initial outputs, it counts time by adding the step
  size (t += h, which drifts from k h by rounding unless h is a power of
  two), and it applies only a parameter set passed to it, not the package's
  ParameterBindings (we pass them).

Both return {"FMU.signal": array} on the communication points 0, h, 2h, ...
(``python -m hydrostudies.agreement`` compares them with this master on the
loops of the hydraulic servo.)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def run_libcosim(ssp: Path, t_end: float, step_size: float, signals: list[str]) -> dict:
    """Simulate ``ssp`` with libcosim and record ``signals`` ("FMU.variable").

    Returns
    -------
    dict
        ``{"time": array, "FMU.variable": array, ...}``.
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    nanoseconds = int(round(step_size * 1e9))
    execution = CosimExecution.from_ssp_file(str(ssp), step_size=nanoseconds)
    index = {_text(s.name): s.index for s in execution.slave_infos()}
    references = {name: {_text(v.name): v.reference for v in execution.slave_variables(i)}
                  for name, i in index.items()}
    n_steps = int(round(t_end / step_size))
    observer = CosimObserver.create_time_series(buffer_size=n_steps + 10)
    execution.add_observer(observer)
    for signal in signals:
        fmu, name = signal.split(".", 1)
        observer.start_time_series(index[fmu], references[fmu][name], CosimVariableType.REAL)
    if not execution.simulate_until(int(round(t_end * 1e9))):
        raise RuntimeError(f"libcosim stopped before t = {t_end} s")
    out = {}
    for signal in signals:
        fmu, name = signal.split(".", 1)
        times, _, values = observer.time_series_real_samples(index[fmu], references[fmu][name], from_step=0,
                                                             sample_count=n_steps + 1)
        out["time"] = np.asarray(times, dtype=np.int64) / 1e9
        out[signal] = np.asarray(values, dtype=float)
    return out


def run_ecos(ssp: Path, t_end: float, step_size: float, signals: list[str]) -> dict:
    """Simulate ``ssp`` with ecos (through ecospy) and record ``signals`` ("FMU.variable").

    Returns
    -------
    dict
        ``{"time": array, "FMU.variable": array, ...}``.
    """
    from ecospy import EcosSimulation
    n_steps = int(round(t_end / step_size))
    rows = []
    with EcosSimulation(step_size=step_size, ssp_path=str(ssp)) as simulation:
        simulation.init()
        for k in range(n_steps + 1):
            if k:
                simulation.step()
            rows.append([simulation.get_real(s.replace(".", "::", 1)) for s in signals])
    data = np.array(rows)
    out = {"time": np.arange(n_steps + 1) * step_size}
    out.update({s: data[:, j] for j, s in enumerate(signals)})
    return out


def run_fmpy_ssp(ssp: Path, t_end: float, step_size: float, signals: list[str]) -> dict:
    """Simulate ``ssp`` with FMPy's SSP runner and record ``signals`` ("FMU.variable").

    Returns
    -------
    dict
        ``{"time": array, "FMU.variable": array, ...}``.
    """
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ssd = read_ssd(str(ssp))
    items = _enumeration_items(ssp)
    parameters = ParameterSet(parameters=[])
    for component in ssd.system.elements:
        for binding in component.parameterBindings:
            for parameter_set in binding.parameterValues:
                for p in parameter_set.parameters:
                    # SSP gives an Enumeration's value as its item's name; fmpy's runner sets int(value)
                    value = items.get(p.value, p.value) if p.type == "Enumeration" else p.value
                    parameters.parameters.append(Parameter(name=f"{component.name}.{p.name}", type=p.type,
                                                           value=value))
    # fmpy's runner compares the time with the stop time after each step: stop half a step early
    rows = simulate_ssp(str(ssp), stop_time=t_end - 0.5 * step_size, step_size=step_size,
                        parameter_set=parameters)
    # each row holds the time at the start of a step and the outputs after it
    out = {"time": np.concatenate(([0.0], rows["time"] + step_size))}
    for signal in signals:
        fmu, name = signal.split(".", 1)
        column = f"{fmu}.{name}"
        out[signal] = np.concatenate(([np.nan], rows[column]))
    return out


def _enumeration_items(ssp: Path) -> dict:
    """The Enumerations an SSP package declares: item name -> its value as text."""
    import zipfile
    from xml.etree import ElementTree as ET
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    ssc = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
    return {item.get("name"): item.get("value") for item in root.iter(f"{ssc}Item")}


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else value
