"""modelDescription.xml of an FMU, from the model's spec (one generator for every FMU set).

Both sets have the same variables, value references, units, display units
(mm, bar, mA, mm/s, L/min), descriptions, start values, ranges and
enumeration types; they differ in the GUID, the generation tool, whether the
FMU needs an execution tool (pythonfmu FMUs need Python) and, for the native
set, the ``<SourceFiles>`` any tool can compile.
"""
from __future__ import annotations

import math
import hashlib
from xml.etree.ElementTree import Element, SubElement, tostring

from hydroservo import units
from hydroservo.spec import ModelSpec

AUTHOR = "hydroservo developers"
LICENSE = "MIT"
LOG_CATEGORIES = {
    "logStatusWarning": "messages with status fmi2Warning",
    "logStatusError": "messages with status fmi2Error: what was refused or failed, naming the variable",
    "logStatusFatal": "messages with status fmi2Fatal",
    "logAll": "every message",
}


def _number(value) -> str:
    if isinstance(value, int) or float(value).is_integer() and abs(value) < 1e15:
        return repr(float(value)).rstrip("0").rstrip(".") if isinstance(value, float) else str(value)
    return repr(float(value))


def _range(v) -> dict:
    """A Real's min and max attributes (those sides of its physical range that are bounded), and its nominal."""
    out = {k: repr(float(b)) for k, b in (("min", v.min), ("max", v.max)) if math.isfinite(b)}
    if v.nominal is not None:
        out["nominal"] = repr(float(v.nominal))
    return out


def _units(root: Element, spec: ModelSpec, extra: tuple[str, ...] = ()) -> None:
    """The UnitDefinitions of the units ``spec`` uses (and ``extra``), with their SI base units and display units
    (both FMI versions write them alike)."""
    used = sorted({v.unit for v in spec.variables if v.type == "Real"} | set(extra))
    unit_definitions = SubElement(root, "UnitDefinitions")
    for name in used:
        unit = SubElement(unit_definitions, "Unit", {"name": name})
        base = units.fmi_base_units(name)  # None: a fractional power, declared by its name only
        if base is not None:
            SubElement(unit, "BaseUnit", {k: str(e) for k, e in base.items()})
        if name in units.DISPLAY_UNITS:
            shown, factor = units.DISPLAY_UNITS[name]
            SubElement(unit, "DisplayUnit", {"name": shown, "factor": repr(factor)})


def _known_names(spec: ModelSpec) -> dict:
    """Each state derivative's and output's dependencies (Model Exchange), as variable positions (0-based)."""
    position = {v.name: vr for vr, v in enumerate(spec.variables)}
    return {name: [position[k] for k in known] for name, known in spec.exchange.dependencies.items()}


def _attributes(vr: int, v, clocked: bool = False) -> dict:
    """A variable's name, value reference, description, causality, variability and initial (both FMI versions).

    A parameter is fixed and exact; an input continuous (a Real) or discrete; an output or a local
    calculated, discrete where it changes at sample instants only; every input and output of a clocked
    model (Scheduled Execution) is discrete.
    """
    attributes = {"name": v.name, "valueReference": str(vr), "description": v.description, "causality": v.causality}
    if v.causality == "parameter":
        attributes.update(variability="fixed", initial="exact")
    elif v.causality == "input":
        attributes["variability"] = "discrete" if v.type != "Real" or clocked else "continuous"
    else:
        attributes.update(variability="discrete" if v.discrete or clocked else "continuous", initial="calculated")
    return attributes


def model_description(spec: ModelSpec, version: str, generation_tool: str, needs_execution_tool: bool,
                      source_files: list[str] | None = None, guid: str | None = None,
                      model_exchange: bool = False) -> Element:
    """The modelDescription of ``spec`` as an XML element.

    Parameters
    ----------
    guid : str, optional
        Without it, a GUID is derived from the description's content (so that a changed
        FMU gets a new one and an unchanged rebuild keeps it).
    model_exchange : bool
        Offer Model Exchange too (a model with ``spec.exchange``): its continuous states, their
        derivatives, event indicators and the dependencies of derivatives and outputs on states
        and inputs.  Directional derivatives are offered wherever the model has them (the Plant).

    Returns
    -------
    xml.etree.ElementTree.Element
    """
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": spec.name, "guid": "{00000000-0000-0000-0000-000000000000}",
        "description": spec.description, "author": AUTHOR, "version": version, "license": LICENSE,
        "generationTool": generation_tool, "variableNamingConvention": "flat", "numberOfEventIndicators": "0"})
    directional = str(spec.exchange is not None).lower()
    if model_exchange:
        root.set("numberOfEventIndicators", str(spec.exchange.n_event_indicators))
        me = SubElement(root, "ModelExchange", {
            "modelIdentifier": spec.name, "needsExecutionTool": str(needs_execution_tool).lower(),
            "completedIntegratorStepNotNeeded": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true", "providesDirectionalDerivative": directional})
        if source_files:
            files = SubElement(me, "SourceFiles")
            for name in source_files:
                SubElement(files, "File", {"name": name})
    cs = SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name, "needsExecutionTool": str(needs_execution_tool).lower(),
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": directional})
    if source_files:
        files = SubElement(cs, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", {"name": name})

    _units(root, spec)

    enumerations = spec.enumerations()
    if enumerations:
        types = SubElement(root, "TypeDefinitions")
        for enum in enumerations:
            simple = SubElement(types, "SimpleType", {"name": enum.name, "description": enum.description})
            items = SubElement(simple, "Enumeration")
            for value, (item, text) in enumerate(enum.items):
                SubElement(items, "Item", {"name": item, "value": str(value), "description": text})

    categories = SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        SubElement(categories, "Category", {"name": name, "description": text})

    SubElement(root, "DefaultExperiment", {"startTime": "0", "stopTime": _number(spec.stop_time),
                                           "stepSize": _number(spec.step_size)})

    variables = SubElement(root, "ModelVariables")
    derivative_of = {}
    if model_exchange:
        position = {v.name: vr for vr, v in enumerate(spec.variables)}
        derivative_of = {derivative: position[state] for state, derivative in spec.exchange.states}
    for vr, v in enumerate(spec.variables):
        sv = SubElement(variables, "ScalarVariable", _attributes(vr, v))
        if v.type == "Real":
            typed = {"unit": v.unit}
            if v.display_unit:
                typed["displayUnit"] = v.display_unit
            typed.update(_range(v))
            if v.causality not in ("output", "local"):
                typed["start"] = repr(float(v.start))
            if v.name in derivative_of:
                typed["derivative"] = str(derivative_of[v.name] + 1)
            SubElement(sv, "Real", typed)
        elif v.type == "Enumeration":
            SubElement(sv, "Enumeration", {"declaredType": v.enumeration.name, "min": str(int(v.min)),
                                           "max": str(int(v.max)), "start": str(int(v.start))})
        elif v.type == "Integer":
            SubElement(sv, "Integer", {"min": str(int(v.min)), "max": str(int(v.max)), "start": str(int(v.start))})
        else:
            SubElement(sv, "String", {"start": v.start})

    structure = SubElement(root, "ModelStructure")
    outputs = [vr for vr, v in enumerate(spec.variables) if v.causality == "output"]
    depends = _known_names(spec) if model_exchange else {}
    index_list = lambda positions: " ".join(str(k + 1) for k in sorted(positions))  # noqa: E731
    if outputs:
        # co-simulation alone: outputs are computed in doStep from the inputs held over the step, no direct
        # feedthrough; with Model Exchange they are functions of the states (and of some inputs)
        out = SubElement(structure, "Outputs")
        for vr in outputs:
            SubElement(out, "Unknown", {"index": str(vr + 1),
                                        "dependencies": index_list(depends.get(spec.variables[vr].name, ()))})
    initial_unknowns = list(outputs)
    if model_exchange:
        derivatives = SubElement(structure, "Derivatives")
        for _, derivative in spec.exchange.states:
            vr = position[derivative]
            SubElement(derivatives, "Unknown", {"index": str(vr + 1), "dependencies": index_list(depends[derivative])})
        initial_unknowns += [position[name] for pair in spec.exchange.states for name in pair]
    if initial_unknowns:
        initial = SubElement(structure, "InitialUnknowns")
        for vr in sorted(initial_unknowns):
            SubElement(initial, "Unknown", {"index": str(vr + 1)})
    if guid is None:
        guid = content_guid(root)
    root.set("guid", guid)
    return root


#: FMI 3's names of the FMI 2 types of the specs
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Enumeration", "String": "String"}


def model_description_fmi3(spec: ModelSpec, version: str, generation_tool: str, token: str,
                           scheduled: bool = False) -> Element:
    """The FMI 3.0 modelDescription of ``spec`` as an XML element: co-simulation, and Model Exchange for a model
    with ``spec.exchange`` (then its event indicators are variables after ``time``).

    With ``scheduled``, the Scheduled Execution interface of a sampled model instead (one with a sample
    period ``T_s``, its first Real): its sample clock is an input clock after ``time`` whose interval
    is fixed at initialisation (T_s), and its inputs and outputs are clocked by it.

    The same variables, value references, units, display units, descriptions, start values
    and ranges as :func:`model_description`, in FMI 3's typed elements (Float64, Int32,
    Enumeration), with the independent variable ``time`` after the model's (value reference
    ``len(spec.variables)``).  ``token`` is the instantiation token: the FMI 2 set's GUID, so
    that one binary's list of models serves both.

    Returns
    -------
    xml.etree.ElementTree.Element
    """
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": spec.name, "instantiationToken": token,
        "description": spec.description, "author": AUTHOR, "version": version, "license": LICENSE,
        "generationTool": generation_tool, "variableNamingConvention": "flat"})
    exchange = None if scheduled else spec.exchange
    directional = str(exchange is not None).lower()
    if scheduled:
        assert spec.variables[0].name == "T_s", f"{spec.name} is not a sampled model"
        SubElement(root, "ScheduledExecution", {
            "modelIdentifier": spec.name, "needsExecutionTool": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
            "canGetAndSetFMUState": "true", "canSerializeFMUState": "true", "providesDirectionalDerivative": "false",
            "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false"})
    if exchange is not None:
        SubElement(root, "ModelExchange", {
            "modelIdentifier": spec.name, "needsExecutionTool": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
            "canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
            "providesDirectionalDerivative": directional, "providesAdjointDerivatives": "false",
            "providesPerElementDependencies": "false", "needsCompletedIntegratorStep": "true",
            "providesEvaluateDiscreteStates": "false"})
    if not scheduled:
        SubElement(root, "CoSimulation", {
            "modelIdentifier": spec.name, "needsExecutionTool": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
            "canGetAndSetFMUState": "true", "canSerializeFMUState": "true", "providesDirectionalDerivative": directional,
            "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
            "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
            "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
            "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
            "providesEvaluateDiscreteStates": "false"})
    _units(root, spec, ("s", "1") if spec.exchange is not None and not scheduled else ("s",))
    enumerations = spec.enumerations()
    if enumerations:
        types = SubElement(root, "TypeDefinitions")
        for enum in enumerations:
            simple = SubElement(types, "EnumerationType", {"name": enum.name, "description": enum.description})
            for value, (item, text) in enumerate(enum.items):
                SubElement(simple, "Item", {"name": item, "value": str(value), "description": text})
    categories = SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        SubElement(categories, "Category", {"name": name, "description": text.replace("fmi2", "fmi3")})
    SubElement(root, "DefaultExperiment", {"startTime": "0", "stopTime": _number(spec.stop_time),
                                           "stepSize": _number(spec.step_size)})
    variables = SubElement(root, "ModelVariables")
    position = {v.name: vr for vr, v in enumerate(spec.variables)}
    derivative_of = {d: position[state] for state, d in exchange.states} if exchange is not None else {}
    time = len(spec.variables)
    clock = str(time + 1)
    for vr, v in enumerate(spec.variables):
        attributes = _attributes(vr, v, clocked=scheduled)
        if scheduled and v.causality in ("input", "output"):
            attributes["clocks"] = clock
        if v.type == "Real":
            attributes["unit"] = v.unit
            if v.display_unit:
                attributes["displayUnit"] = v.display_unit
            attributes.update(_range(v))
            if v.causality not in ("output", "local"):
                attributes["start"] = repr(float(v.start))
            if v.name in derivative_of:
                attributes["derivative"] = str(derivative_of[v.name])
            SubElement(variables, "Float64", attributes)
        elif v.type == "Enumeration":
            attributes.update(declaredType=v.enumeration.name, min=str(int(v.min)), max=str(int(v.max)),
                              start=str(int(v.start)))
            SubElement(variables, "Enumeration", attributes)
        elif v.type == "Integer":
            attributes.update(min=str(int(v.min)), max=str(int(v.max)), start=str(int(v.start)))
            SubElement(variables, "Int32", attributes)
        else:
            SubElement(SubElement(variables, "String", attributes), "Start", {"value": v.start})
    SubElement(variables, "Float64", {"name": "time", "valueReference": str(time),
                                      "description": "simulation time", "causality": "independent",
                                      "variability": "continuous", "unit": "s"})
    if scheduled:
        SubElement(variables, "Clock", {
            "name": "sample_clock", "valueReference": clock, "causality": "input", "variability": "discrete",
            "intervalVariability": "fixed",
            "description": "the sample clock: it ticks at the start time and every T_s after it "
                           "(fmi3GetIntervalDecimal gives T_s after initialisation); each tick samples the inputs "
                           "and computes the outputs held until the next"})
    indicators = range(time + 1, time + 1 + (exchange.n_event_indicators if exchange is not None else 0))
    for k, vr in enumerate(indicators):
        what = exchange.indicator_descriptions[k] if k < len(exchange.indicator_descriptions) else \
            "crosses zero where the right-hand side switches its form (docs/fmi.md)"
        SubElement(variables, "Float64", {
            "name": f"event_indicator[{k}]", "valueReference": str(vr), "causality": "local",
            "variability": "continuous", "initial": "calculated", "unit": "1",
            "description": f"Model Exchange event indicator {k}: {what}"})
    structure = SubElement(root, "ModelStructure")
    outputs = [vr for vr, v in enumerate(spec.variables) if v.causality == "output"]
    depends = _known_names(spec) if exchange is not None else {}
    listed = lambda vrs: " ".join(str(k) for k in sorted(vrs))  # noqa: E731
    # co-simulation alone: outputs are computed in fmi3DoStep from the inputs held over the step, no direct
    # feedthrough; with Model Exchange they are functions of the states (and of some inputs)
    for vr in outputs:
        SubElement(structure, "Output", {"valueReference": str(vr),
                                         "dependencies": listed(depends.get(spec.variables[vr].name, ()))})
    initial = [] if scheduled else list(outputs)  # a clocked output is computed at the clock's ticks only
    if exchange is not None:
        for _, derivative in exchange.states:
            SubElement(structure, "ContinuousStateDerivative", {"valueReference": str(position[derivative]),
                                                                "dependencies": listed(depends[derivative])})
        initial += [position[name] for pair in exchange.states for name in pair]
    for vr in sorted(initial):
        SubElement(structure, "InitialUnknown", {"valueReference": str(vr)})
    for vr in indicators:
        SubElement(structure, "EventIndicator", {"valueReference": str(vr)})
    return root


def build_description(model_identifier: str, c_files: list[str], definitions: tuple[str, ...] = ()) -> Element:
    """``sources/buildDescription.xml`` of an FMI 3 FMU: its C files, compiled together in ``sources/``.

    Parameters
    ----------
    definitions : tuple of str
        Preprocessor definitions (``NAME`` or ``NAME=value``).

    Returns
    -------
    xml.etree.ElementTree.Element
    """
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    configuration = SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    files = SubElement(configuration, "SourceFileSet", {"language": "C99"})
    for name in c_files:
        SubElement(files, "SourceFile", {"name": name})
    for definition in definitions:
        name, _, value = definition.partition("=")
        SubElement(files, "PreprocessorDefinition", {"name": name, **({"value": value} if value else {})})
    SubElement(files, "IncludeDirectory", {"name": "."})
    SubElement(configuration, "Library", {"name": "m"})
    return root


def content_guid(root: Element) -> str:
    """A GUID that is a digest of the description's content.

    Returns
    -------
    str
    """
    digest = hashlib.sha256(tostring(root)).hexdigest()
    return "{" + f"{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}" + "}"


def guid_of(description: bytes) -> str:
    """The GUID of a modelDescription.xml.

    Returns
    -------
    str
    """
    from xml.etree.ElementTree import fromstring
    return fromstring(description).get("guid")


def to_bytes(root: Element) -> bytes:
    """The description as an indented UTF-8 document.

    Returns
    -------
    bytes
    """
    from xml.etree.ElementTree import ElementTree, indent
    indent(root)
    import io
    buffer = io.BytesIO()
    ElementTree(root).write(buffer, encoding="UTF-8", xml_declaration=True)
    return buffer.getvalue()
