"""Markdown tables of FMU variables, read from their model descriptions.

    cosim describe build/fmus/*.fmu

The README's variable tables are this command's output (a test keeps them
in step with the FMUs).
"""
from __future__ import annotations

from pathlib import Path

from fmpy import read_model_description

ORDER = {"input": 0, "output": 1, "parameter": 2, "local": 3}


def table(path: Path) -> str:
    md = read_model_description(str(path))
    lines = [f"#### {md.modelName}.fmu", "", md.description or "", "",
             "| name | causality | type | unit | start | description |", "|---|---|---|---|---|---|"]
    for v in sorted(md.modelVariables, key=lambda v: (ORDER.get(v.causality, 9), v.valueReference)):
        start = "" if v.start is None else str(v.start)
        lines.append(f"| `{v.name}` | {v.causality} | {v.type} | {v.unit or ''} | {start} | {v.description or ''} |")
    return "\n".join(lines) + "\n"


def tables(paths) -> str:
    return "\n".join(table(Path(p)) for p in paths)
