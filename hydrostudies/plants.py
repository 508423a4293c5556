"""The plant a bench runs: ours (``fmus/plant``), or any plant FMU by its path (``--plant PATH``).

A *foreign* plant is a co-simulation FMU from another tool (FMI 2.0 or 3.0, with a binary for this platform, or
a pythonfmu FMU): a model of the user's own servo, exported from Amesim, Simscape Fluids, Dymola or
OpenModelica.  It takes the place of ours in every loop, under the instance name ``Plant``, and is checked once
here against its own modelDescription:

* **wiring by name**: its input ``i_v`` takes the controller's command; its outputs feed the controller's inputs
  of the same name (``y_m``, ``v_m``, ``p_L_m``, ...).  A port map (``--plant-map FILE``, as ``--map`` of a
  controller: ``their_name = "our_name"`` or ``{name = "our_name", scale = S}``) renames its ports;
* **the criteria** read its true position ``y`` (or the output the map names ``y``), as they read ours;
  the saturation index SAT reads its spool position ``x_v`` against its parameter ``x_v_max`` where it has both,
  and is not measured (NaN, never a failure) where it has not;
* **refused, in one line naming the FMU and the port**: no input ``i_v``, no output ``y``, a port in another unit
  without a map's scale, a Model Exchange-only FMU, no binary for this platform, a file that is no FMU; and
  (:func:`check_wiring`) a controller that reads a signal the plant does not give, naming the controller and
  the signal;
* its other inputs (a load force, say) stay at their start values, as our Plant's ``F_ext`` does; the
  provenance lists them;
* **its parameters** are what ``--set Plant.NAME=VALUE`` sets and what a robustness spec varies, each a factor on
  its start value (:meth:`ForeignPlant.real_parameters`);
* **provenance**: its file name, sha256, FMI version, generationTool and model name (:meth:`provenance`).

A foreign plant is plain data (:meth:`ForeignPlant.plain`): a task carries it, its FMU's bytes included, to any
worker, and its runs happen in a sandbox (:mod:`hydrostudies.isolation`), as a foreign controller's do.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from cosim.participant import declared_unit

from .contenders import ContenderError, _same_unit, _toml, map_entry, read_cosimulation_fmu, shipped

#: The instance name of the plant in every loop, ours or foreign.
INSTANCE = "Plant"
#: The input that takes the controller's command.
COMMAND = "i_v"
#: The output the criteria read: the true position.
POSITION = "y"
#: The spool's position and its limit, for SAT (not measured where a plant lacks either).
SPOOL, SPOOL_LIMIT = "x_v", "x_v_max"


class PlantError(ContenderError):
    """A plant the bench cannot run: one line naming the FMU and what is wrong."""


def ours() -> dict:
    """Our Plant's signals, name -> unit: what a foreign plant's ports are named and measured in.

    Returns
    -------
    dict
    """
    from fmus.plant import PLANT
    return {v.name: v.unit for v in PLANT.variables if v.causality in ("input", "output")}


@dataclass(frozen=True)
class ForeignPlant:
    """A plant FMU from another tool (see the module).

    Parameters
    ----------
    path : str
        Its file.
    sha256, fmi_version, generation_tool, model, description : str
        Its provenance.
    ports : tuple
        (FMU's name, loop's name, scale, loop's unit) of each renamed port.
    outputs : tuple of str
        The loop's names of its outputs.
    held : tuple of str
        Its inputs the loop does not drive (they stay at their start values).
    parameters : dict
        Its Real parameters: name -> (start, min or None, max or None, unit).
    map_file : str, optional
        The ``--plant-map`` file its ports were renamed by.
    """

    path: str
    sha256: str
    fmi_version: str
    generation_tool: str
    model: str
    description: str
    ports: tuple = ()
    outputs: tuple = ()
    held: tuple = ()
    parameters: dict = field(default_factory=dict)
    map_file: str | None = None

    @property
    def name(self) -> str:
        """Its file name.

        Returns
        -------
        str
        """
        return Path(self.path).name

    @property
    def measures_saturation(self) -> bool:
        """Whether SAT can be measured on it: it gives ``x_v`` and has a parameter ``x_v_max``.

        Returns
        -------
        bool
        """
        return SPOOL in self.outputs and SPOOL_LIMIT in self.parameters

    def real_parameters(self) -> dict:
        """Its Real parameters as a spec checks them: name -> (start, min, max, unit), an undeclared bound
        infinite.

        Returns
        -------
        dict
        """
        return {n: (s, -math.inf if lo is None else lo, math.inf if hi is None else hi, u)
                for n, (s, lo, hi, u) in self.parameters.items()}

    def plain(self, ship: bool = False) -> dict:
        """The plant as plain data (``ForeignPlant.from_plain`` in any process), with its FMU's bytes if ``ship``.

        Returns
        -------
        dict
        """
        out = asdict(self)
        out["ports"] = [list(p) for p in self.ports]
        out["parameters"] = {k: list(v) for k, v in self.parameters.items()}
        if ship:
            out["bytes"] = Path(self.path).read_bytes()
        return out

    @classmethod
    def from_plain(cls, data: dict) -> "ForeignPlant":
        """The plant of :meth:`plain`'s data (a shipped FMU written to this machine's cache first).

        Returns
        -------
        ForeignPlant
        """
        data = dict(data)
        blob = data.pop("bytes", None)
        if blob is not None:
            data["path"] = str(shipped(blob, data["sha256"], Path(data["path"]).name))
        data["ports"] = tuple(tuple(p) for p in data.get("ports", ()))
        data["outputs"], data["held"] = tuple(data.get("outputs", ())), tuple(data.get("held", ()))
        data["parameters"] = {k: tuple(v) for k, v in data.get("parameters", {}).items()}
        return cls(**data)

    def provenance(self) -> dict:
        """What ran as the plant: its file, sha256, FMI version, generationTool, model, ports and held inputs.

        Returns
        -------
        dict
        """
        return {"foreign": True, "file": self.name, "sha256": self.sha256, "fmi_version": self.fmi_version,
                "generation_tool": self.generation_tool, "model": self.model,
                "ports": {theirs: {"name": ours_, "scale": scale} for theirs, ours_, scale, _ in self.ports},
                "held_at_start": list(self.held), "saturation_measured": self.measures_saturation}

    def describe(self) -> str:
        """One line for a report: the file, its sha256's start, FMI version and tool.

        Returns
        -------
        str
        """
        return (f"{self.model} (a foreign FMU: {self.name}, sha256 {self.sha256[:16]}, FMI {self.fmi_version}, "
                f"generated by {self.generation_tool or 'an unnamed tool'})")


def our_provenance(engine: str = "core", fmu_dir: Path | None = None) -> dict:
    """What ran as our Plant: the FMU of ``fmu_dir`` (engine "fmu": its file and sha256) or the compiled core.

    Returns
    -------
    dict
    """
    from .contenders import _fmu_facts
    out = {"foreign": False, "model": INSTANCE, "source": "fmus/plant"}
    if engine == "fmu" and fmu_dir is not None and (Path(fmu_dir) / f"{INSTANCE}.fmu").is_file():
        out.update(_fmu_facts(Path(fmu_dir) / f"{INSTANCE}.fmu"))
    else:
        out["engine"] = "the compiled core in process (the same C as every FMU set)"
    return out


def read_map(path: Path, md, name: str) -> dict:
    """``--plant-map FILE``: the plant FMU's port names -> (the loop's name, scale or None).

    Returns
    -------
    dict

    Raises
    ------
    PlantError
        An unknown port, a parameter or a local mapped, a name that is not one of our Plant's ports, two ports
        mapped to one name.
    """
    try:
        table = _toml(path, "--plant-map")
    except ContenderError as err:
        raise PlantError(str(err)) from None
    variables = {v.name: v for v in md.modelVariables}
    signals = ours()
    out, targets = {}, {}
    for theirs, entry in table.items():
        where = f"--plant-map {path}: {theirs}"
        v = variables.get(theirs)
        if v is None:
            raise PlantError(f"{where}: {name} has no variable {theirs!r}")
        try:
            ours_, scale = map_entry(where, entry)
        except ContenderError as err:
            raise PlantError(str(err)) from None
        if v.causality not in ("input", "output"):
            raise PlantError(f"{where}: {theirs} is a {v.causality} variable; only inputs and outputs map (a "
                             "parameter keeps its own name: --set Plant.NAME=VALUE)")
        if ours_ not in signals:
            raise PlantError(f"{where}: our Plant has no port {ours_!r} (its ports: {', '.join(signals)})")
        if ours_ in targets:
            raise PlantError(f"{where}: {targets[ours_]} maps to {ours_!r} already")
        targets[ours_] = theirs
        out[theirs] = (ours_, scale)
    return out


def resolve(path: Path, map_file: Path | None = None) -> ForeignPlant:
    """``--plant PATH`` (with ``--plant-map FILE``) as a foreign plant, every port checked.

    Returns
    -------
    ForeignPlant

    Raises
    ------
    PlantError
    """
    path = Path(path)
    name = path.name
    if not path.is_file():
        raise PlantError(f"--plant {path}: no such file" if not path.exists() else f"--plant {path}: not a file")
    md = read_cosimulation_fmu(path, "--plant", "plant", PlantError)
    version = md.fmiVersion
    renames = read_map(map_file, md, name) if map_file is not None else {}
    signals = ours()
    ports, outputs, held = [], [], []
    for v in md.modelVariables:
        if v.causality not in ("input", "output"):
            continue
        loop, scale = renames.get(v.name, (v.name, None))
        unit = signals.get(loop)
        if v.causality == "input" and loop != COMMAND:
            held.append(v.name)
            continue
        if v.type not in ("Real", "Float64"):
            if loop in signals:
                raise PlantError(f"{name}: {v.causality} {v.name} is {v.type}; the loop's {loop} is Real")
            continue
        if unit is not None and scale is None and not _same_unit(declared_unit(v), unit, md):
            raise PlantError(f"{name}: port {v.name} is declared in {declared_unit(v)!r}, the loop's {loop} in "
                             f"{unit!r}; map it with a scale (--plant-map: {v.name} = {{name = \"{loop}\", scale = "
                             f"...}}, the loop's value per unit of the FMU's)")
        if v.causality == "output":
            outputs.append(loop)
        if loop != v.name or scale is not None:
            ports.append((v.name, loop, 1.0 if scale is None else float(scale), unit))
    clash = sorted({n for n in outputs if outputs.count(n) > 1})
    if clash:
        theirs = [v.name for v in md.modelVariables if v.causality == "output"
                  and renames.get(v.name, (v.name,))[0] == clash[0]]
        raise PlantError(f"{name}: outputs {' and '.join(theirs)} both take the loop's name {clash[0]} (--plant-map "
                         "renames one of them)")
    drives = [v for v in md.modelVariables if v.causality == "input" and renames.get(v.name, (v.name,))[0] == COMMAND]
    if not drives:
        raise PlantError(f"{name}: not a plant of this loop: it has no input {COMMAND} (the valve current the "
                         f"controller gives; --plant-map renames: my_current = \"{COMMAND}\")")
    if POSITION not in outputs:
        raise PlantError(f"{name}: it has no output {POSITION} (the true position the criteria read; --plant-map "
                         f"renames: my_position = \"{POSITION}\")")
    parameters = {}
    for v in md.modelVariables:
        if v.causality == "parameter" and v.type in ("Real", "Float64") and v.start is not None:
            low, high = getattr(v, "min", None), getattr(v, "max", None)
            declared = getattr(v, "declaredType", None)
            low = low if low is not None else getattr(declared, "min", None)
            high = high if high is not None else getattr(declared, "max", None)
            parameters[v.name] = (float(v.start), None if low is None else float(low),
                                  None if high is None else float(high), declared_unit(v))
    model = md.modelName or path.stem
    description = (md.description or f"the plant {model}").rstrip(".")
    return ForeignPlant(path=str(path.resolve()), sha256=hashlib.sha256(path.read_bytes()).hexdigest(),
                        fmi_version=version, generation_tool=md.generationTool or "", model=model,
                        description=description, ports=tuple(ports), outputs=tuple(outputs), held=tuple(held),
                        parameters=parameters, map_file=str(map_file) if map_file is not None else None)


def check_wiring(plant: ForeignPlant, contenders) -> None:
    """Refuse a controller that reads a signal the plant does not give: one line naming both.

    Parameters
    ----------
    contenders : iterable of hydrostudies.contenders.Contender

    Raises
    ------
    PlantError
    """
    from .contenders import sources
    measured = {n for n in sources() if n.endswith("_m")}
    for c in contenders:
        for signal in reads(c):
            if signal in measured and signal not in plant.outputs:
                raise PlantError(f"controller {c.label} reads {signal}, which the plant {plant.name} does not give "
                                 f"(its outputs: {', '.join(plant.outputs)}; --plant-map renames)")


def reads(contender) -> list[str]:
    """The loop's signals a controller reads (its inputs under the loop's names).

    Returns
    -------
    list of str
    """
    if contender.foreign:
        from fmpy import read_model_description
        renames = {theirs: ours_ for theirs, ours_, _, _ in contender.ports}
        return [renames.get(v.name, v.name) for v in read_model_description(contender.path).modelVariables
                if v.causality == "input"]
    import fmus
    return [v.name for v in fmus.spec(contender.fmu).of("input")]

