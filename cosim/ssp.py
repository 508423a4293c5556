"""SSP 1.0 packages of a closed loop: FMUs, connections by name, parameters, step size.

``write_ssp`` writes an .ssp archive holding ``SystemStructure.ssd`` and the
FMUs under ``resources/``.  Connections are made the way the master makes
them (an input connects to the one output of another FMU with its name),
the scenario's parameter values are inline ParameterBindings of each
component, and the communication step is the DefaultExperiment's
fixed-step algorithm annotation (the form libcosim reads).
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy import read_model_description

from .master import connect_by_name

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
for prefix, uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP)):
    ET.register_namespace(prefix, uri)

_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Enumeration", "Boolean": "Boolean", "String": "String"}


def _is_start(variable, value) -> bool:
    """Whether ``value`` is the variable's start value as its model description declares it."""
    if variable.start is None:
        return False
    try:
        if variable.type == "Real":
            return float(variable.start) == float(value)
        if variable.type in ("Integer", "Enumeration"):
            return int(variable.start) == int(value)
    except (TypeError, ValueError):
        return False
    return str(variable.start) == str(value)


def _q(ns, tag):
    return f"{{{ns}}}{tag}"


def system_structure(name: str, components: dict, parameters: dict, step_size: float, stop_time: float) -> bytes:
    """The SystemStructure.ssd of FMUs ``components`` (instance -> .fmu path) with ``parameters``.

    Returns
    -------
    bytes
    """
    descriptions = {instance: read_model_description(str(path)) for instance, path in components.items()}
    # SSP units need base-unit exponents: those of the FMUs' UnitDefinitions (a unit declared by name
    # only, with a fractional exponent, is left off its connectors)
    base_units = {}
    for md in descriptions.values():
        for unit in md.unitDefinitions:
            if unit.baseUnit is not None:
                base_units[unit.name] = unit.baseUnit
    root = ET.Element(_q(SSD, "SystemStructureDescription"), {"version": "1.0", "name": name})
    system = ET.SubElement(root, _q(SSD, "System"), {"name": name})
    elements = ET.SubElement(system, _q(SSD, "Elements"))
    units = set()
    signatures = [(instance, [v.name for v in md.modelVariables if v.causality == "output"],
                   [v.name for v in md.modelVariables if v.causality == "input"])
                  for instance, md in descriptions.items()]
    links, unconnected = connect_by_name(signatures)
    enumerations = {}  # the FMUs' Enumeration types, by name: the SSD declares each once
    for instance, md in descriptions.items():
        component = ET.SubElement(elements, _q(SSD, "Component"), {
            "name": instance, "type": "application/x-fmu-sharedlibrary",
            "source": f"resources/{Path(components[instance]).name}"})
        connectors = ET.SubElement(component, _q(SSD, "Connectors"))
        for v in md.modelVariables:
            if v.causality not in ("input", "output", "parameter"):
                continue
            # An unconnected input gets no connector: FMPy's SSP runner would wire it to the source
            # of the input before it (FMPy issue #690); the FMU keeps the input at its start value.
            if f"{instance}.{v.name}" in unconnected:
                continue
            if v.type == "Enumeration":
                # its type is declared (ssd:Enumerations) and a binding names it (ssv:Enumeration), but it gets no
                # connector: libcosim aborts on an ssc:Enumeration connector, and typing it ssc:Integer would be
                # wrong; a parameter needs no connector to be bound
                enumerations[v.declaredType.name] = v.declaredType
                continue
            connector = ET.SubElement(connectors, _q(SSD, "Connector"), {"name": v.name, "kind": v.causality})
            attributes = {}
            if v.type == "Real" and v.unit in base_units:
                attributes["unit"] = v.unit
                units.add(v.unit)
            ET.SubElement(connector, _q(SSC, _TYPES[v.type]), attributes)
        variables = {v.name: v for v in md.modelVariables}
        # a value the FMU starts with anyway is not bound: a package binds what its scenario changes (and tools
        # that read no ssv:Enumeration, ecos among them, run the default scenario's packages)
        values = {k: v for k, v in (parameters.get(instance) or {}).items() if not _is_start(variables[k], v)}
        if values:
            bindings = ET.SubElement(component, _q(SSD, "ParameterBindings"))
            binding = ET.SubElement(bindings, _q(SSD, "ParameterBinding"))
            holder = ET.SubElement(binding, _q(SSD, "ParameterValues"))
            pset = ET.SubElement(holder, _q(SSV, "ParameterSet"), {"version": "1.0", "name": f"{instance} scenario"})
            plist = ET.SubElement(pset, _q(SSV, "Parameters"))
            for key, value in values.items():
                kind = _TYPES[variables[key].type]
                p = ET.SubElement(plist, _q(SSV, "Parameter"), {"name": key})
                text = str(value).lower() if kind == "Boolean" else (repr(float(value)) if kind == "Real"
                                                                      else str(value))
                attrs = {"value": text}
                if kind == "Enumeration":  # the item's name, in SSP
                    declared = variables[key].declaredType
                    attrs = {"value": next(i.name for i in declared.items if int(i.value) == int(value)),
                             "name": declared.name}
                if kind == "Real" and variables[key].unit in base_units:
                    attrs["unit"] = variables[key].unit
                    units.add(variables[key].unit)
                ET.SubElement(p, _q(SSV, kind), attrs)
    connections = ET.SubElement(system, _q(SSD, "Connections"))
    for source, output, target, input_ in links:
        ET.SubElement(connections, _q(SSD, "Connection"), {
            "startElement": source, "startConnector": output, "endElement": target, "endConnector": input_})
    if enumerations:
        declared = ET.SubElement(root, _q(SSD, "Enumerations"))
        for name, enumeration in enumerations.items():
            element = ET.SubElement(declared, _q(SSC, "Enumeration"), {"name": name})
            for item in enumeration.items:
                ET.SubElement(element, _q(SSC, "Item"), {"name": item.name, "value": str(int(item.value))})
    unit_list = ET.SubElement(root, _q(SSD, "Units"))
    for unit in sorted(units):
        element = ET.SubElement(unit_list, _q(SSC, "Unit"), {"name": unit})
        base = base_units[unit]
        exponents = {k: str(getattr(base, k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                     if getattr(base, k, 0)}
        for k in ("factor", "offset"):
            value = getattr(base, k, None)
            if value not in (None, 0, 0.0) and not (k == "factor" and value == 1.0):
                exponents[k] = repr(float(value))
        ET.SubElement(element, _q(SSC, "BaseUnit"), exponents)
    experiment = ET.SubElement(root, _q(SSD, "DefaultExperiment"), {"startTime": "0.0", "stopTime": repr(stop_time)})
    annotations = ET.SubElement(experiment, _q(SSD, "Annotations"))
    annotation = ET.SubElement(annotations, _q(SSC, "Annotation"), {"type": "com.opensimulationplatform"})
    algorithm = ET.SubElement(annotation, _q(OSP, "Algorithm"))
    ET.SubElement(algorithm, _q(OSP, "FixedStepAlgorithm"), {"baseStepSize": repr(step_size)})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(path: Path, name: str, components: dict, parameters: dict, step_size: float,
              stop_time: float) -> Path:
    """Write the .ssp archive ``path``: SystemStructure.ssd plus the FMUs in resources/.

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ssd = system_structure(name, components, parameters, step_size, stop_time)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        for fmu in components.values():
            zf.write(fmu, f"resources/{Path(fmu).name}")
    return path
