"""``documentation/index.html`` of an FMU, from the model's declaration (what a tool shows as the FMU's help).

The page says what the model is, how to wire it (its inputs take the outputs of the same name),
what its sample clock and its budgets are, and lists every variable with its unit, display unit,
start value, physical range and description.
"""
from __future__ import annotations

from html import escape

from hydroservo.spec import ModelSpec


def _range(v) -> str:
    if v.type == "Enumeration":
        return ", ".join(f"{k} = {escape(name)}" for k, (name, _) in enumerate(v.enumeration.items))
    if v.type == "String":
        return ""
    return f"[{v.min:g}, {v.max:g}]"


def _start(v) -> str:
    if v.start is None:
        return ""
    if v.type == "Enumeration":
        return escape(v.enumeration.items[int(v.start)][0])
    return escape(str(v.start))


def _type(v, fmi3: bool) -> str:
    if not fmi3:
        return v.type
    return {"Real": "Float64", "Integer": "Int32", "Enumeration": "Enumeration (Int64)"}.get(v.type, v.type)


def index_html(spec: ModelSpec, version: str, kind: str, notes=()) -> str:
    """The FMU's documentation page.

    Parameters
    ----------
    kind : str
        Which FMU set, said on the page (``native``, ``pythonfmu``, ``fmi3``: the native FMI 3.0 set, or
        ``clocked``: its Scheduled Execution FMUs).
    notes : sequence of str
        Further paragraphs (plain text): how the model samples, what it needs.

    Returns
    -------
    str
    """
    inputs = [v for v in spec.variables if v.causality == "input"]
    fmi3 = kind in ("fmi3", "clocked")
    standard, error, set_name = ("FMI 3.0", "fmi3Error", "native") if fmi3 else ("FMI 2.0", "fmi2Error", kind)
    interface = "Scheduled Execution" if kind == "clocked" else "co-simulation"
    rows = []
    for vr, v in enumerate(spec.variables):
        unit = v.unit if v.type == "Real" else ""
        shown = f" ({v.display_unit})" if v.type == "Real" and v.display_unit else ""
        rows.append(f"<tr><td><code>{escape(v.name)}</code></td><td>{vr}</td><td>{v.causality}</td><td>{_type(v, fmi3)}</td>"
                    f"<td>{escape(unit)}{escape(shown)}</td><td>{_start(v)}</td><td>{_range(v)}</td>"
                    f"<td>{escape(v.description)}</td></tr>")
    wiring = ("<p>Every input takes the output of the same name of another FMU of the loop: "
              + ", ".join(f"<code>{escape(v.name)}</code>" for v in inputs)
              + ".  The project's co-simulation master, its SSP packages and any tool that wires by name connect "
              "them so.</p>") if inputs else "<p>It has no inputs.</p>"
    paragraphs = "".join(f"<p>{escape(n)}</p>" for n in notes)
    return f"""<!DOCTYPE html>
<html lang="en">
<head><meta charset="utf-8"><title>{escape(spec.name)}</title>
<style>body {{ font-family: sans-serif; max-width: 72em; margin: 2em auto; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #bbb; padding: 0.2em 0.5em; vertical-align: top; }}
th {{ background: #eee; }}</style></head>
<body>
<h1>{escape(spec.name)}</h1>
<p>{escape(spec.description)}.</p>
<p>{standard} {interface} FMU of hydroservo {escape(version)} ({escape(set_name)} set).  Values are SI; a tool shows
the display units in brackets.  Every value outside its physical range, a non-finite number, a call out of
order and a parameter set after initialisation are refused with {error} and a message naming the variable.</p>
<h2>Wiring</h2>
{wiring}
{paragraphs}
<h2>Variables</h2>
<table>
<tr><th>name</th><th>value reference</th><th>causality</th><th>type</th><th>unit (shown as)</th><th>start</th>
<th>range</th><th>description</th></tr>
{chr(10).join(rows)}
</table>
</body>
</html>
"""


def notes_of(spec: ModelSpec, sample_budget: int, work_budget: int) -> list[str]:
    """What the page says of the model's clock and budgets.

    Returns
    -------
    list of str
    """
    if any(v.name == "T_s" for v in spec.variables):
        return [f"A sampled controller: it samples its inputs at t_start + k T_s and holds its outputs between "
                f"samples; a communication step shorter than T_s holds them, a longer one takes every sample "
                f"instant it holds, on the inputs of its start.  One fmi2DoStep takes at most {sample_budget:,} "
                "sample instants: a longer step is refused with fmi2Error (take shorter steps)."]
    if spec.name == "Plant":
        return [f"The Plant integrates itself over each communication step (RODAS4, error control at rtol, an "
                f"analytic Jacobian), with at most {work_budget:,} integration steps in one fmi2DoStep: a step that "
                "needs more is refused with fmi2Error, never left running.",
                "Its measurement outputs (*_m) are what the controllers read: the physical values, or with "
                "sensors = modelled a lag, quantisation and seeded noise."]
    return []
