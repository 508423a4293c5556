"""Markdown tables of FMU variables, read from their model descriptions.

    cosim describe build/fmus/*.fmu

The README's variable tables are this command's output (a test keeps them
in step with the FMUs).
"""
from __future__ import annotations

from pathlib import Path

from fmpy import read_model_description

ORDER = {"input": 0, "output": 1, "parameter": 2, "local": 3}


def _number(text) -> str:
    value = float(text)
    return f"{value:g}"


def table(path: Path) -> str:
    """The variables of one FMU as a markdown table.

    Returns
    -------
    str
    """
    md = read_model_description(str(path))
    lines = [f"#### {md.modelName}.fmu", "", md.description or "", "",
             "| name | causality | type | unit (shown as) | start | range | description |",
             "|---|---|---|---|---|---|---|"]
    for v in sorted(md.modelVariables, key=lambda v: (ORDER.get(v.causality, 9), v.valueReference)):
        start = "" if v.start is None else str(v.start)
        kind = v.type
        if v.type == "Enumeration":
            items = {int(i.value): i.name for i in v.declaredType.items}
            kind = f"Enumeration {v.declaredType.name}"
            start = items.get(int(v.start), start) if v.start is not None else ""
            span = ", ".join(f"{value} = {name}" for value, name in sorted(items.items()))
        elif v.min is not None and v.max is not None:
            span = f"[{_number(v.min)}, {_number(v.max)}]"
        elif v.min is not None or v.max is not None:  # bounded on one side only
            span = f">= {_number(v.min)}" if v.min is not None else f"<= {_number(v.max)}"
        else:
            span = "none" if v.type in ("Real", "Float64") else ""
        unit = v.unit or ""
        if v.displayUnit:
            unit += f" ({v.displayUnit})"
        lines.append(f"| `{v.name}` | {v.causality} | {kind} | {unit} | {start} | {span} | {v.description or ''} |")
    return "\n".join(lines) + "\n"


def tables(paths) -> str:
    """The tables of several FMUs, one after the other.

    Returns
    -------
    str
    """
    return "\n".join(table(Path(p)) for p in paths)
