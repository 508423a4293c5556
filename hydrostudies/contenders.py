"""The controllers a bench runs: a registered one by its name, or any controller FMU by its path.

``--controller NAME|PATH`` gives a :class:`Contender`: what every study needs of a controller, whichever it is.
A registered controller (:data:`fmus.controller.CONTROLLERS`) is its registry entry; a *foreign* one is a
controller FMU from any tool (FMI 2.0 or 3.0 co-simulation, with a binary for this platform, or a pythonfmu
FMU), checked once here and described by its own modelDescription:

* **wiring by name**: its inputs come from the Reference's outputs (y_r and its derivatives) and the Plant's
  measured outputs (y_m, v_m, p_L_m, p_A_m, p_B_m, x_v_m, v_v_m) of the same name; its output i_v drives the
  Plant.  A port map (``--map FILE``, :func:`read_map`) renames the FMU's ports, with a scale for another unit.
  The true state (y, v, x_v, ...) is not offered: a controller measures what the built-in ones measure;
* **refused, in one line naming the FMU and the port**: an input with no source, no i_v output, an output
  that takes the name of one of the loop's signals, a declared unit that is not the loop's without a map, a
  Model Exchange-only FMU, no binary for this platform, a file that is no FMU;
* **sample period**: where it has a parameter ``T_s`` (or the one the map names ``T_s``) the master sets it to
  the communication step;
* **tuning space**: its Real parameters that are tunable or fixed with a finite min and max (a log scale where
  min > 0 and max/min >= 100), or what ``--space FILE`` selects and bounds (:func:`read_space`);
* **provenance**: its file name, sha256, FMI version, generationTool and model name (:meth:`provenance`).

A contender is plain data (:meth:`Contender.plain`), so a task carries it to any worker; a foreign FMU's file
travels with the task (:func:`shipped`), and its runs happen in a sandbox (:mod:`hydrostudies.isolation`).
"""
from __future__ import annotations

import hashlib
import math
import re
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

from cosim.participant import declared_range, declared_unit
from fmus.controller import CONTROLLERS, Tunable
from hydroservo.units import fmi_base_units

#: FMI's base units.
BASES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

#: The FMUs of the loop besides the controller: a foreign controller takes another instance name.
LOOP = ("Reference", "Plant")
#: The command a controller must give the Plant.
COMMAND = "i_v"
#: The name of a sample-period parameter, on our side of a map.
SAMPLE_PERIOD = "T_s"
#: A foreign parameter's range searched on a log scale from this ratio max/min on (min > 0).
LOG_RATIO = 100.0


class ContenderError(ValueError):
    """A controller the bench cannot run: one line naming the FMU and what is wrong."""


def sources() -> dict[str, str]:
    """What a controller may read, signal -> unit: the Reference's outputs and the Plant's measured ones.

    Returns
    -------
    dict
    """
    from fmus.plant import PLANT
    from fmus.reference import REFERENCE
    out = {v.name: v.unit for v in REFERENCE.of("output")}
    out.update({v.name: v.unit for v in PLANT.of("output") if v.name.endswith("_m")})
    return out


def loop_outputs() -> set[str]:
    """Every output of the Reference and the Plant (names a controller's output must not take).

    Returns
    -------
    set of str
    """
    from fmus.plant import PLANT
    from fmus.reference import REFERENCE
    return {v.name for v in (*REFERENCE.of("output"), *PLANT.of("output"))}


def command_unit() -> str:
    """The unit of the Plant's input i_v.

    Returns
    -------
    str
    """
    from fmus.plant import PLANT
    return PLANT.variable(COMMAND).unit


@dataclass(frozen=True)
class Contender:
    """A controller on the bench, registered or foreign (see the module).

    Parameters
    ----------
    key : str
        Its name in tables, rows and file names (``bs2``; a foreign FMU's file stem).
    fmu : str
        Its instance name in the loop (``BS2``; a foreign FMU's model name).
    label, description : str
        For tables and reports: a foreign FMU's come from its modelDescription.
    path : str, optional
        A foreign FMU's file; None for a registered controller.
    sha256, fmi_version, generation_tool, model : str
        A foreign FMU's provenance.
    ports : tuple
        (FMU's name, loop's name, scale, loop's unit) of each renamed port.
    sample_period : str, optional
        The parameter the master sets to the communication step (None: it has none).
    tunables : tuple of Tunable
        What a tuning searches.
    defaults : dict
        Its parameters' start values.
    command_discrete : bool
        Whether its i_v is declared discrete (a held command that reaches the Plant in the same step); a
        continuous one reaches it one step later.
    map_file : str, optional
        The ``--map`` file its ports were renamed by.
    """

    key: str
    fmu: str
    label: str
    description: str
    path: str | None = None
    sha256: str = ""
    fmi_version: str = ""
    generation_tool: str = ""
    model: str = ""
    ports: tuple = ()
    sample_period: str | None = SAMPLE_PERIOD
    tunables: tuple = ()
    defaults: dict = field(default_factory=dict)
    command_discrete: bool = True
    map_file: str | None = None

    @property
    def foreign(self) -> bool:
        """Whether it is an FMU from outside the registry.

        Returns
        -------
        bool
        """
        return self.path is not None

    def plain(self, ship: bool = False) -> dict:
        """The contender as plain data for a task (``Contender.from_plain`` in any process).

        Parameters
        ----------
        ship : bool
            Carry a foreign FMU's bytes (for workers that do not share this disk).

        Returns
        -------
        dict
        """
        out = asdict(self)
        out["tunables"] = [asdict(t) for t in self.tunables]
        out["ports"] = [list(p) for p in self.ports]
        if ship and self.foreign:
            out["bytes"] = Path(self.path).read_bytes()
        return out

    @classmethod
    def from_plain(cls, data: dict) -> "Contender":
        """The contender of :meth:`plain`'s data (a shipped FMU written to this machine's cache first).

        Returns
        -------
        Contender
        """
        data = dict(data)
        blob = data.pop("bytes", None)
        if blob is not None:
            data["path"] = str(shipped(blob, data["sha256"], Path(data["path"]).name))
        data["tunables"] = tuple(Tunable(**t) for t in data.get("tunables", ()))
        data["ports"] = tuple(tuple(p) for p in data.get("ports", ()))
        return cls(**data)

    def renames(self) -> dict:
        """The FMU's ports under the loop's names, as :class:`cosim.participant.FmuParticipant` takes them.

        Returns
        -------
        dict
        """
        from cosim.participant import Rename
        return {theirs: Rename(ours, scale, unit) for theirs, ours, scale, unit in self.ports}

    def provenance(self, engine: str = "core", fmu_dir: Path | None = None) -> dict:
        """What ran as this controller: a foreign FMU's file, sha256, FMI version, generationTool and model; a
        registered one's FMU of ``fmu_dir`` (engine "fmu") or its compiled core (engine "core").

        Returns
        -------
        dict
        """
        if self.foreign:
            return {"foreign": True, "file": Path(self.path).name, "sha256": self.sha256,
                    "fmi_version": self.fmi_version, "generation_tool": self.generation_tool, "model": self.model,
                    "command": "discrete (held, same step)" if self.command_discrete
                    else "continuous (reaches the Plant one step later)",
                    "ports": {theirs: {"name": ours, "scale": scale} for theirs, ours, scale, _ in self.ports}}
        out = {"foreign": False, "model": self.fmu, "source": f"fmus/controller/{self.key}"}
        if engine == "fmu" and fmu_dir is not None:
            path = Path(fmu_dir) / f"{self.fmu}.fmu"
            if path.is_file():
                out.update(_fmu_facts(path))
        else:
            out["engine"] = "the compiled core in process (the same C as every FMU set)"
        return out


def _fmu_facts(path: Path) -> dict:
    from fmpy import read_model_description
    md = read_model_description(str(path))
    return {"file": path.name, "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "fmi_version": md.fmiVersion, "generation_tool": md.generationTool or "", "model": md.modelName}


def registered(name: str) -> Contender:
    """The contender of a registered controller.

    Returns
    -------
    Contender
    """
    c = CONTROLLERS[name]
    return Contender(key=c.name, fmu=c.fmu, label=c.label, description=c.description, tunables=tuple(c.tunable),
                     defaults={k: v for k, v in c.defaults().items()}, model=c.fmu)


def is_path(text: str) -> bool:
    """Whether ``--controller`` names a file rather than a registered controller.

    Returns
    -------
    bool
    """
    return text.lower().endswith(".fmu") or "/" in text or "\\" in text


def resolve(text: str, map_file: Path | None = None, space_file: Path | None = None, taken=()) -> Contender:
    """``--controller NAME|PATH`` as a contender, checked.

    Parameters
    ----------
    map_file : path, optional
        ``--map FILE``: the FMU's port names and scales (a foreign FMU only).
    space_file : path, optional
        ``--space FILE``: the tuning's space, in place of the one declared.
    taken : iterable of Contender
        Contenders already on the bench: a new one takes another key and instance name.

    Returns
    -------
    Contender

    Raises
    ------
    ContenderError
    """
    taken = list(taken)
    if not is_path(text):
        if text not in CONTROLLERS:
            raise ContenderError(f"--controller {text!r} is neither a registered controller "
                                 f"({', '.join(CONTROLLERS)}) nor the path of an FMU (*.fmu)")
        if map_file is not None:
            raise ContenderError(f"--map {map_file}: a port map is for a controller FMU from another tool, not for "
                                 f"the registered {text}")
        contender = registered(text)
    else:
        contender = foreign(Path(text), map_file, taken)
    if space_file is not None:
        from dataclasses import replace
        contender = replace(contender, tunables=read_space(space_file, contender))
    return contender


def _same_unit(theirs: str, ours: str, md) -> bool:
    """Whether the FMU's unit is the loop's: the same name, or a unit definition with the same base units, a
    factor of 1 and no offset (``m/s`` spelt otherwise)."""
    if theirs in ("", ours):
        return True
    definitions = {u.name: u for u in getattr(md, "unitDefinitions", []) or []}

    def base(name):
        u = definitions.get(name)
        b = getattr(u, "baseUnit", None) if u is not None else None
        if b is None:
            return None
        exponents = {k: int(getattr(b, k, 0) or 0) for k in BASES if int(getattr(b, k, 0) or 0)}
        return exponents, float(getattr(b, "factor", 1.0) or 1.0), float(getattr(b, "offset", 0.0) or 0.0)
    a = base(theirs)
    mine = fmi_base_units(ours)
    if a is None or mine is None:
        return False
    return a[0] == mine and math.isclose(a[1], 1.0, rel_tol=1e-12) and a[2] == 0.0


def read_cosimulation_fmu(path: Path, option: str, role: str, error: type = ContenderError):
    """The model description of the FMU ``path`` (given by ``option``, the bench's ``role`` in the loop); refused
    with ``error``, in one line naming the file: not an FMU, an FMI version other than 2.0 and 3.0, no
    co-simulation interface, no binary for this platform.

    Returns
    -------
    fmpy.model_description.ModelDescription
    """
    from fmpy import read_model_description
    name = path.name
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
        md = read_model_description(str(path))
    except Exception as err:  # noqa: BLE001 (any unreadable file: one line naming it)
        text = " ".join(str(err).split())
        raise error(f"{option} {path}: not an FMU ({type(err).__name__}: "
                    f"{text[:300] + '...' if len(text) > 300 else text})") from None
    version = md.fmiVersion or ""
    fmi3 = version.startswith("3")
    if not (version.startswith("2") or fmi3):
        raise error(f"{name}: FMI {version} is neither 2.0 nor 3.0")
    if md.coSimulation is None:
        kind = "Model Exchange" if md.modelExchange is not None else "Scheduled Execution"
        raise error(f"{name}: a {kind} FMU without co-simulation; the bench steps a {role} as a co-simulation FMU")
    found, platforms = _platform_binary(names, md.coSimulation.modelIdentifier, fmi3)
    if not found:
        want = "x86_64-linux" if fmi3 else "linux64"
        raise error(f"{name}: no binary for this platform ({want}/{md.coSimulation.modelIdentifier}); it has "
                    f"{', '.join(platforms) or 'no binaries at all'}")
    return md


def _platform_binary(names: list[str], identifier: str, fmi3: bool) -> tuple[bool, list[str]]:
    """Whether the archive has this platform's binary of ``identifier``, and the platforms it has."""
    import sys
    if fmi3:
        here = "x86_64-linux" if sys.platform.startswith("linux") else (
            "x86_64-windows" if sys.platform == "win32" else "x86_64-darwin")
        suffix = {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")
    else:
        here = {"win32": "win64", "darwin": "darwin64"}.get(sys.platform, "linux64")
        suffix = {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")
    platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                        and n.split("/")[1]})
    return f"binaries/{here}/{identifier}{suffix}" in names, platforms


def foreign(path: Path, map_file: Path | None = None, taken=()) -> Contender:
    """A controller FMU from another tool as a contender, every port checked (see the module).

    Returns
    -------
    Contender

    Raises
    ------
    ContenderError
    """
    path = Path(path)
    name = path.name
    if not path.is_file():
        raise ContenderError(f"--controller {path}: no such file")
    md = read_cosimulation_fmu(path, "--controller", "controller", ContenderError)
    version = md.fmiVersion
    renames = read_map(map_file, md, name) if map_file is not None else {}
    variables = {v.name: v for v in md.modelVariables}
    if not any(v.causality == "output" and renames.get(v.name, (v.name,))[0] == COMMAND for v in md.modelVariables):
        raise ContenderError(f"{name}: not a controller: it has no output {COMMAND} (the valve current the Plant "
                             f"takes; --map renames: my_current = \"{COMMAND}\")")
    offered, outputs_of_loop = sources(), loop_outputs()
    ports, inputs, outputs = [], [], []
    for v in md.modelVariables:
        if v.causality not in ("input", "output"):
            continue
        ours, scale = renames.get(v.name, (v.name, None))
        if v.causality == "input":
            unit_ours = offered.get(ours)
            if unit_ours is None:
                hint = (f' (map it to one: {v.name} = "{ours}_m" in --map, the measured {ours})'
                        if f"{ours}_m" in offered else f" (the loop offers {', '.join(offered)}; --map renames)")
                raise ContenderError(f"{name}: input {v.name} has no source in the loop{hint}")
            if v.type not in ("Real", "Float64"):
                raise ContenderError(f"{name}: input {v.name} is {v.type}; the loop's {ours} is Real")
            inputs.append(ours)
        else:
            if ours == COMMAND:
                unit_ours = command_unit()
                if v.type not in ("Real", "Float64"):
                    raise ContenderError(f"{name}: output {v.name} is {v.type}; the Plant's {COMMAND} is Real")
            elif ours in outputs_of_loop:
                raise ContenderError(f"{name}: output {v.name} takes the name of the loop's signal {ours}; rename it "
                                     f"with --map ({v.name} = \"my_{ours}\")")
            else:
                unit_ours = None
            outputs.append(ours)
        if unit_ours is not None and scale is None and not _same_unit(declared_unit(v), unit_ours, md):
            raise ContenderError(f"{name}: port {v.name} is declared in {declared_unit(v)!r}, the loop's {ours} in "
                                 f"{unit_ours!r}; map it with a scale (--map: {v.name} = {{name = \"{ours}\", scale "
                                 f"= ...}}, the loop's value per unit of the FMU's)")
        if ours != v.name or scale is not None:
            ports.append((v.name, ours, 1.0 if scale is None else float(scale),
                          unit_ours if unit_ours is not None else None))
    command = next(v for v in md.modelVariables if v.causality == "output"
                   and renames.get(v.name, (v.name,))[0] == COMMAND)
    period = next((theirs for theirs, (ours, _) in renames.items() if ours == SAMPLE_PERIOD), None)
    if period is None and SAMPLE_PERIOD in variables:
        period = SAMPLE_PERIOD
    if period is not None:
        v = variables[period]
        if v.causality != "parameter" or v.type not in ("Real", "Float64"):
            raise ContenderError(f"{name}: its sample period {period} is not a Real parameter")
    model = md.modelName or path.stem
    # the instance name is unique within its loop (Reference, it, Plant); the key within the bench's rows
    instance = _fresh(re.sub(r"\W", "_", model) or "Controller", set(LOOP))
    key = _fresh(re.sub(r"[^\w.-]", "_", path.stem), {c.key for c in taken}, str.lower)
    description = (md.description or f"the controller {model}").rstrip(".")
    tool = md.generationTool or "an unnamed tool"
    defaults = {}
    for v in md.modelVariables:
        if v.causality == "parameter" and v.start is not None and v.type in ("Real", "Float64"):
            defaults[v.name] = float(v.start)
    return Contender(key=key, fmu=instance, label=model, path=str(path.resolve()),
                     description=f"{description} (a foreign FMU: {name}, FMI {version}, generated by {tool})",
                     sha256=hashlib.sha256(path.read_bytes()).hexdigest(), fmi_version=version,
                     generation_tool=md.generationTool or "", model=model, ports=tuple(ports), sample_period=period,
                     tunables=declared_space(md, period), defaults=defaults,
                     command_discrete=command.variability == "discrete",
                     map_file=str(map_file) if map_file is not None else None)


def _fresh(name: str, taken: set, fold=lambda s: s) -> str:
    if fold(name) not in {fold(t) for t in taken}:
        return name
    k = 2
    while fold(f"{name}_{k}") in {fold(t) for t in taken}:
        k += 1
    return f"{name}_{k}"


def declared_space(md, sample_period: str | None) -> tuple:
    """A foreign FMU's tuning space from its modelDescription: each Real parameter that is tunable or fixed,
    with a finite min < max (its sample period aside), on a log scale where min > 0 and max/min >= 100.

    Returns
    -------
    tuple of Tunable
    """
    out = []
    for v in md.modelVariables:
        if v.causality != "parameter" or v.type not in ("Real", "Float64") or v.name == sample_period:
            continue
        if (v.variability or "fixed") not in ("fixed", "tunable"):
            continue
        low, high = declared_range(v)
        if low is None or high is None or not (math.isfinite(low) and math.isfinite(high) and low < high):
            continue
        if v.start is None or not low <= float(v.start) <= high:
            continue
        out.append(Tunable(v.name, low, high, "log" if low > 0 and high / low >= LOG_RATIO else "linear"))
    return tuple(out)


def _toml(path: Path, option: str) -> dict:
    import tomllib
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise ContenderError(f"{option} {path}: {err.strerror or err}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ContenderError(f"{option} {path}: not valid TOML ({err})") from None


def map_entry(where: str, entry) -> tuple[str, float | None]:
    """One entry of a port map, ``"our_name"`` or ``{name = "our_name", scale = S}``: (the loop's name, scale or
    None).

    Returns
    -------
    tuple

    Raises
    ------
    ContenderError
        Naming ``where``: another shape, a name that is no string, a scale that is not a finite non-zero number.
    """
    scale = None
    if isinstance(entry, str):
        ours = entry
    elif isinstance(entry, dict):
        unknown = set(entry) - {"name", "scale"}
        if unknown or "name" not in entry:
            raise ContenderError(f"{where}: give {{name = \"...\", scale = ...}} (keys name and scale)")
        ours, scale = entry["name"], entry.get("scale")
        if scale is not None and (isinstance(scale, bool) or not isinstance(scale, (int, float))
                                  or not math.isfinite(scale) or scale == 0):
            raise ContenderError(f"{where}: scale = {scale!r} must be a finite, non-zero number")
    else:
        raise ContenderError(f"{where}: give the loop's name (a string) or {{name = ..., scale = ...}}")
    if not isinstance(ours, str):
        raise ContenderError(f"{where}: the loop's name must be a string")
    return ours, scale


def read_map(path: Path, md, name: str) -> dict:
    """``--map FILE``: the FMU's port names -> (the loop's name, scale or None).

    A TOML file of ``their_name = "our_name"`` or ``their_name = {name = "our_name", scale = 0.001}`` (the loop's
    value per unit of the FMU's; for a port in another unit).  ``their_T = "T_s"`` names the FMU's sample-period
    parameter.

    Returns
    -------
    dict

    Raises
    ------
    ContenderError
        An unknown port, a target the loop does not have, a bad scale, two ports mapped to one name.
    """
    table = _toml(path, "--map")
    variables = {v.name: v for v in md.modelVariables}
    known = set(sources()) | {COMMAND, SAMPLE_PERIOD}
    out, targets = {}, {}
    for theirs, entry in table.items():
        where = f"--map {path}: {theirs}"
        v = variables.get(theirs)
        if v is None:
            raise ContenderError(f"{where}: {name} has no variable {theirs!r}")
        ours, scale = map_entry(where, entry)
        if v.causality == "parameter":
            if ours != SAMPLE_PERIOD:
                raise ContenderError(f"{where}: a parameter maps only to {SAMPLE_PERIOD} (the sample period the "
                                     "master sets)")
            if scale is not None:
                raise ContenderError(f"{where}: the sample period takes no scale (it is set in s)")
        elif v.causality == "input" and ours not in known - {COMMAND, SAMPLE_PERIOD}:
            raise ContenderError(f"{where}: the loop has no signal {ours!r} for an input (it offers "
                                 f"{', '.join(sorted(sources()))})")
        elif v.causality == "output" and ours in known - {COMMAND}:
            raise ContenderError(f"{where}: an output maps to {COMMAND} or to a name of its own, not to {ours!r}")
        elif v.causality not in ("input", "output", "parameter"):
            raise ContenderError(f"{where}: {theirs} is a {v.causality} variable; only inputs, outputs and the "
                                 "sample period map")
        if ours in targets:
            raise ContenderError(f"{where}: {targets[ours]} maps to {ours!r} already")
        targets[ours] = theirs
        out[theirs] = (ours, scale)
    return out


def read_space(path: Path, contender: Contender) -> tuple:
    """``--space FILE``: the parameters a tuning searches, ``name = {low = ..., high = ..., scale = "log"}``.

    Returns
    -------
    tuple of Tunable

    Raises
    ------
    ContenderError
        A name that is not one of the controller's Real parameters, bounds beyond its range or reversed.
    """
    table = _toml(path, "--space")
    out = []
    for name, entry in table.items():
        where = f"--space {path}: {name}"
        if name not in contender.defaults or name == contender.sample_period:
            raise ContenderError(f"{where}: not a Real parameter {contender.label} may tune (its parameters: "
                                 f"{', '.join(n for n in contender.defaults if n != contender.sample_period)})")
        if not isinstance(entry, dict) or not {"low", "high"} <= set(entry) or set(entry) - {"low", "high", "scale"}:
            raise ContenderError(f"{where}: give {{low = ..., high = ..., scale = \"linear\" or \"log\"}}")
        try:
            t = Tunable(name, float(entry["low"]), float(entry["high"]), entry.get("scale", "linear"))
        except (TypeError, ValueError) as err:
            raise ContenderError(f"{where}: {err}") from None
        start = contender.defaults[name]
        if not t.low <= start <= t.high:
            raise ContenderError(f"{where}: its default {start:g} lies outside [{t.low:g}, {t.high:g}]")
        declared = {d.name: d for d in _declared_ranges(contender)}
        d = declared.get(name)
        if d is not None and not (d.low <= t.low and t.high <= d.high):
            raise ContenderError(f"{where}: [{t.low:g}, {t.high:g}] reaches beyond its declared range "
                                 f"[{d.low:g}, {d.high:g}]")
        out.append(t)
    if not out:
        raise ContenderError(f"--space {path}: names no parameter")
    return tuple(out)


def _declared_ranges(contender: Contender) -> list:
    """The declared ranges of a contender's parameters, as (name, low, high) records."""
    from types import SimpleNamespace
    if not contender.foreign:
        spec = CONTROLLERS[contender.key].spec
        return [SimpleNamespace(name=v.name, low=v.min, high=v.max) for v in spec.of("parameter") if v.type == "Real"]
    from fmpy import read_model_description
    out = []
    for v in read_model_description(contender.path).modelVariables:
        low, high = declared_range(v)
        if v.causality == "parameter" and low is not None and high is not None:
            out.append(SimpleNamespace(name=v.name, low=low, high=high))
    return out


def shipped(blob: bytes, digest: str, name: str) -> Path:
    """A foreign FMU's bytes, carried by a task, as a file of this machine (written once per content).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ContenderError
        The bytes are not those of the digest.
    """
    import os
    from cosim.participant import default_cache
    if hashlib.sha256(blob).hexdigest() != digest:
        raise ContenderError(f"{name}: the shipped bytes are not those of its sha256 {digest[:12]}")
    folder = default_cache().parent / "shipped" / digest[:16]
    path = folder / name
    if not (path.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() == digest):
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{name}.{os.getpid()}.tmp"
        tmp.write_bytes(blob)
        os.replace(tmp, path)
    return path


def contenders_of(controllers=None) -> list[Contender]:
    """Registered names or contenders as contenders (every registered controller where none is given).

    Returns
    -------
    list of Contender
    """
    return [c if isinstance(c, Contender) else registered(c) for c in (controllers or list(CONTROLLERS))]


def bench(entries) -> list[Contender]:
    """The contenders of repeated ``--controller`` options (every registered controller where none is given).

    Parameters
    ----------
    entries : sequence
        Each a ``--controller`` text, or a (text, map file or None) pair.

    Returns
    -------
    list of Contender
    """
    pairs = [(e, None) if isinstance(e, str) else (e[0], e[1]) for e in entries] or [(n, None) for n in CONTROLLERS]
    out = []
    for text, map_file in pairs:
        c = resolve(text, map_file, taken=out)
        if any((o.path or o.key) == (c.path or c.key) for o in out):
            raise ContenderError(f"--controller {text}: given twice")
        out.append(c)
    return out
