"""modelDescription.xml of an FMU, from the model's spec (one generator for both FMU sets).

Both sets have the same variables, value references, units, display units
(mm, bar, mA, mm/s, L/min), descriptions, start values, ranges and
enumeration types; they differ in the GUID, the generation tool, whether the
FMU needs an execution tool (pythonfmu FMUs need Python) and, for the native
set, the ``<SourceFiles>`` any tool can compile.
"""
from __future__ import annotations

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


def model_description(spec: ModelSpec, version: str, generation_tool: str, needs_execution_tool: bool,
                      source_files: list[str] | None = None, guid: str | None = None) -> Element:
    """The modelDescription of ``spec`` as an XML element.

    Parameters
    ----------
    guid : str, optional
        Without it, a GUID is derived from the description's content (so that a changed
        FMU gets a new one and an unchanged rebuild keeps it).

    Returns
    -------
    xml.etree.ElementTree.Element
    """
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": spec.name, "guid": "{00000000-0000-0000-0000-000000000000}",
        "description": spec.description, "author": AUTHOR, "version": version, "license": LICENSE,
        "generationTool": generation_tool, "variableNamingConvention": "flat", "numberOfEventIndicators": "0"})
    cs = SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.name, "needsExecutionTool": str(needs_execution_tool).lower(),
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"})
    if source_files:
        files = SubElement(cs, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", {"name": name})

    used = sorted({v.unit for v in spec.variables if v.type == "Real"})
    unit_definitions = SubElement(root, "UnitDefinitions")
    for name in used:
        unit = SubElement(unit_definitions, "Unit", {"name": name})
        if units.BASE_UNITS.get(name):
            SubElement(unit, "BaseUnit", {k: str(e) for k, e in units.BASE_UNITS[name].items()})
        elif name in units.BASE_UNITS:
            SubElement(unit, "BaseUnit", {})
        if name in units.DISPLAY_UNITS:
            shown, factor = units.DISPLAY_UNITS[name]
            SubElement(unit, "DisplayUnit", {"name": shown, "factor": repr(factor)})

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
    for vr, v in enumerate(spec.variables):
        attributes = {"name": v.name, "valueReference": str(vr), "description": v.description,
                      "causality": v.causality}
        if v.causality == "parameter":
            attributes.update(variability="fixed", initial="exact")
        elif v.causality == "input":
            attributes["variability"] = "discrete" if v.type != "Real" else "continuous"
        else:
            attributes.update(variability="discrete" if v.discrete else "continuous", initial="calculated")
        sv = SubElement(variables, "ScalarVariable", attributes)
        if v.type == "Real":
            typed = {"unit": v.unit}
            if v.display_unit:
                typed["displayUnit"] = v.display_unit
            typed.update(min=repr(float(v.min)), max=repr(float(v.max)))
            if v.causality != "output":
                typed["start"] = repr(float(v.start))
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
    if outputs:
        # outputs are computed in doStep from the inputs held over the step: no direct feedthrough
        out = SubElement(structure, "Outputs")
        for vr in outputs:
            SubElement(out, "Unknown", {"index": str(vr + 1), "dependencies": ""})
        initial = SubElement(structure, "InitialUnknowns")
        for vr in outputs:
            SubElement(initial, "Unknown", {"index": str(vr + 1)})
    if guid is None:
        guid = content_guid(root)
    root.set("guid", guid)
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
