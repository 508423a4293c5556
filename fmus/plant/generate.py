"""The Plant's generated C: its right-hand side, analytic Jacobian and outputs for every variant.

``python -m fmus.generate --only Plant`` writes ``plant_equations.[ch]`` beside this file from the
symbolic model (:mod:`.model`), with :mod:`hydroservo.codegen`'s printer.
"""
from __future__ import annotations

import functools
import json

from hydroservo.codegen import NOTICE, LanesPrinter, PlantPrinter, cse, hoist
from hydroservo.tables import c_number, c_string

import sympy as sp

from . import HERE, MEASURED_SIGNALS, PLANT, layout, model

#: The generated files of the Plant, in this folder.
FILES = ("plant_equations.h", "plant_equations.c", "plant_structure.json", "plant_lanes.c")
#: The Plant's physical outputs, in the order of the output Jacobians' rows.
PHYSICAL_OUTPUTS = tuple(o.name for o in PLANT.of("output") if not o.name.endswith("_m"))
#: The Plant's Real parameters: fixed from initialisation on, so that what depends on them alone is computed once.
PARAMETERS = frozenset(model.REAL[v.name] for v in PLANT.variables if v.type == "Real" and v.causality == "parameter")


@functools.cache
def _jacobian(index: int) -> list:
    """The Jacobian of variant ``index``'s right-hand side (rows and columns in the states' order), once.

    Returns
    -------
    list of list of Expr
    """
    return model.jacobian(_variants()[index][1])


@functools.cache
def _hoisted(index: int) -> tuple:
    """The integrator's functions of variant ``index`` with their parameter-only parts hoisted into constants.

    Returns
    -------
    rhs, jacobian_and_rhs, outputs : list of Expr
        Their expressions, the hoisted parts replaced by the symbols of ``constants``.
    constants : list of (Symbol, Expr)
        The constants' definitions in order (each in the parameters and the constants before it).
    """
    _, rhs, outputs = _variants()[index]
    rhs_exprs = [rhs[s] for s in layout.STATES]
    jac_exprs = [e for row in _jacobian(index) for e in row] + rhs_exprs
    out_exprs = [outputs[o.name] for o in PLANT.of("output") if o.name in outputs]
    hoisted, constants = hoist(rhs_exprs + jac_exprs + out_exprs, PARAMETERS, atoms=False)
    a, b = len(rhs_exprs), len(rhs_exprs) + len(jac_exprs)
    return hoisted[:a], hoisted[a:b], hoisted[b:], constants


@functools.cache
def n_constants() -> int:
    """The most constants of any variant (the size of the Plant's k[]).

    Returns
    -------
    int
    """
    return max(len(_hoisted(i)[3]) for i in range(len(layout.VARIANTS)))


@functools.cache
def _variants() -> list:
    """Per variant: its name, right-hand side, outputs and switching functions."""
    return [(layout.variant_name(*v), *model.equations(*v)) for v in layout.VARIANTS]


@functools.cache
def n_switches() -> int:
    """The most switching functions of any variant (the generated switches() fill the rest with 1).

    Returns
    -------
    int
    """
    return max(len(model.switches(rhs)) for _, rhs, _ in _variants())


@functools.cache
def plant_structure() -> str:
    """``plant_structure.json``: what Model Exchange declares of the Plant, read at build time without sympy.

    ``dependencies`` lists, for each state derivative and each physical output, the states and inputs it
    depends on in any variant; ``n_switches`` is the number of switching functions the C reports.

    Returns
    -------
    str
    """
    depends: dict[str, set] = {}
    for _, rhs, outputs in _variants():
        for name, known in model.dependencies(rhs, outputs).items():
            depends.setdefault(name, set()).update(known)
    # what each event indicator is, variant by variant (the generated switches(), then 1 where a variant has fewer)
    described = {name: [text for _, text in model.described_switches(rhs)] for name, rhs, _ in _variants()}
    return json.dumps({"notice": NOTICE.format(source="the symbolic plant in fmus/plant/model.py"),
                       "states": list(layout.STATES), "inputs": list(model.INPUTS),
                       "outputs": list(PHYSICAL_OUTPUTS), "n_switches": n_switches(),
                       "dependencies": {name: sorted(known) for name, known in depends.items()},
                       "switches": described}, indent=1) + "\n"


@functools.cache
def solve_order() -> tuple[tuple[str, ...], int]:
    """The integrator's order of the states for its LU decomposition, and how many of them lead.

    The leading states are the largest set, short of all, whose derivatives depend on no state outside it in
    any variant (the valve's: driven by the current alone).  Their rows of the Jacobian vanish outside their
    own columns, so the iteration matrix in this order is block lower triangular and RODAS decomposes each
    diagonal block alone (hs_rodas.h).

    Returns
    -------
    order : tuple of str
        The leading states, then the others, each in the states' order.
    n_lead : int
    """
    drives = {name: set() for name in layout.STATES}  # state -> the states its derivative depends on
    for index in range(len(_variants())):
        for name, row in zip(layout.STATES, _jacobian(index)):
            drives[name].update(other for other, entry in zip(layout.STATES, row) if entry != 0)

    def closure(name):
        seen, todo = {name}, [name]
        while todo:
            for other in drives[todo.pop()] - seen:
                seen.add(other)
                todo.append(other)
        return seen
    closed = [c for c in map(closure, layout.STATES) if len(c) < len(layout.STATES)]
    lead = max(closed, key=len, default=set())
    order = tuple(n for n in layout.STATES if n in lead) + tuple(n for n in layout.STATES if n not in lead)
    return order, len(lead)


@functools.cache
def plant_equations() -> tuple[str, str]:
    """``plant_equations.h`` and ``plant_equations.c``.

    Returns
    -------
    header, source : str
    """
    states = set(model.STATE.values())
    printer = PlantPrinter(states, model.REAL.values(), PLANT.name)
    notice = NOTICE.format(source="the symbolic plant in fmus/plant/model.py")
    n = layout.N_STATES
    h = [f"/* The plant's right-hand side, Jacobian and outputs, one set per variant.\n * {notice} */",
         "#ifndef HS_PLANT_EQUATIONS_H", "#define HS_PLANT_EQUATIONS_H", "", '#include "plant_vars.h"', "",
         f"enum {{ {', '.join(f'HS_S_{name.upper()} = {i}' for i, name in enumerate(layout.STATES))}, "
         f"HS_N_STATES = {n} }};",
         f"enum {{ HS_PLANT_N_VARIANTS = {len(layout.VARIANTS)} }};",
         "/* the variant of (friction, hydraulics, valve) codes */",
         "#define HS_PLANT_VARIANT(friction, hydraulics, valve) \\",
         f"    (((friction) * {len(model.HYDRAULICS.items)} + (hydraulics)) * {len(model.VALVE.items)}"
         " + (valve))",
         f"static const double hs_state_scale[HS_N_STATES] = {{{', '.join(c_number(x) for x in layout.STATE_SCALE)}}};",
         "/* the integrator's order of the states for its LU decomposition: first the states no other state drives",
         "   (their derivatives depend on themselves and the inputs only, in every variant), then the rest; the",
         "   iteration matrix is block lower triangular in this order (hs_rodas.h) */",
         f"enum {{ HS_PLANT_N_LEAD = {solve_order()[1]} }};",
         "static const int32_t hs_plant_solve_order[HS_N_STATES] = {"
         + ", ".join(f"HS_S_{name.upper()}" for name in solve_order()[0]) + "};",
         "/* each measured signal: its physical output and the output its sensor reports */",
         f"enum {{ HS_PLANT_N_SENSED = {len(MEASURED_SIGNALS)} }};",
         "static const int hs_plant_sensed[HS_PLANT_N_SENSED][2] = {"
         + ", ".join(f"{{HS_PLANT_{n}, HS_PLANT_{n}_m}}" for n in MEASURED_SIGNALS) + "};",
         "/* the inputs (columns of the input Jacobians), the physical outputs (rows of the output Jacobians) and",
         "   the switching functions of the right-hand side, dimensionless (model.SWITCH_SCALES; the generated",
         "   switches(), the rest 1) */",
         f"enum {{ HS_PLANT_N_INPUTS = {len(model.INPUTS)}, HS_PLANT_N_OUTPUT_ROWS = {len(PHYSICAL_OUTPUTS)}, "
         f"HS_PLANT_N_SWITCHES = {n_switches()} }};",
         "/* the constants k[] of the integrator's functions: what depends on the parameters alone (1/beta, sqrt(rho),",
         "   the orifices' and the air's factors), computed once at initialisation by constants() */",
         f"enum {{ HS_PLANT_N_CONSTANTS = {n_constants()} }};",
         "static const int hs_plant_inputs[HS_PLANT_N_INPUTS] = {"
         + ", ".join(f"HS_PLANT_{u}" for u in model.INPUTS) + "};",
         "static const int hs_plant_output_rows[HS_PLANT_N_OUTPUT_ROWS] = {"
         + ", ".join(f"HS_PLANT_{o}" for o in PHYSICAL_OUTPUTS) + "};",
         "",
         "typedef struct {",
         "    const char *name;",
         "    /* k = the constants of the parameters in r (HS_PLANT_N_CONSTANTS), for the next three */",
         "    void (*constants)(const double *r, double *k);",
         "    void (*rhs)(const double *s, const double *r, const double *k, double *ds);  /* ds = f(s) */",
         "    /* the Jacobian (row-major d f_i / d s_j) and ds = f(s) at one state, what they share computed once:",
         "       the integrator's first stage is at the state where it takes the Jacobian */",
         "    void (*jacobian_and_rhs)(const double *s, const double *r, const double *k, double *jac, double *ds);",
         "    void (*outputs)(const double *s, const double *k, double *r);  /* the Plant's outputs into r */",
         "    /* for Model Exchange and the directional derivatives: d f / d u (n x HS_PLANT_N_INPUTS), the physical",
         "       outputs' d / d (s, u) (HS_PLANT_N_OUTPUT_ROWS x (n + HS_PLANT_N_INPUTS)), the switching functions */",
         "    void (*input_jacobian)(const double *s, const double *r, double *jac);",
         "    void (*output_jacobian)(const double *s, const double *r, double *jac);",
         "    void (*switches)(const double *s, const double *r, double *z);",
         "} hs_plant_equations;", "",
         "HS_HIDDEN_BEGIN", "extern const hs_plant_equations hs_plant_variants[HS_PLANT_N_VARIANTS];",
         "HS_HIDDEN_END", "",
         "/* the integrator's two for 4 plants at once, in the core library (plant_lanes.c; hs_rodas.h's lanes) */",
         '#include "hs_rodas.h"', "#if HS_VECTOR_LANES",
         "typedef struct {", "    hs_lanes_rhs_fn rhs;", "    hs_lanes_jacobian_and_rhs_fn jacobian_and_rhs;",
         "} hs_plant_lanes_equations;", "",
         "HS_HIDDEN_BEGIN", "extern const hs_plant_lanes_equations hs_plant_lanes_variants[HS_PLANT_N_VARIANTS];",
         "HS_HIDDEN_END", "#endif", "", "#endif", ""]
    c = [f"/* The plant's right-hand side, Jacobian and outputs, one set per variant.\n * {notice} */",
         '#include "hs_plant.h"', '#include "plant_vars.h"', '#include "plant_equations.h"', ""]
    table = []
    width = n + len(model.INPUTS)
    for (friction, hydraulics, valve), (name, rhs, outputs) in zip(layout.VARIANTS, _variants()):
        assert layout.variant_index(friction, hydraulics, valve) == len(table)
        hoisted_rhs, hoisted_jac, hoisted_outputs, constants = _hoisted(len(table))
        in_k = {symbol: i for i, (symbol, _) in enumerate(constants)}
        printer.constants = {}
        c.append(f"static void constants_{name}(const double *r, double *k)")
        c.append("{")
        if not constants:
            c += ["    (void)r;", "    (void)k;"]
        for symbol, e in constants:  # each in the parameters and the constants before it
            c.append(f"    k[{in_k[symbol]}] = {printer.doprint(e)};")
            printer.constants[symbol] = in_k[symbol]
        c += ["}", ""]
        jac_u = model.input_jacobian(rhs)
        jac_y = model.output_jacobian(outputs, PHYSICAL_OUTPUTS)
        switches = [e / sp.Float(model.switch_scale(e)) for e in model.switches(rhs)]
        switches += [sp.Integer(1)] * (n_switches() - len(switches))
        for function, targets, exprs, signature in (
                ("rhs", [f"ds[{i}]" for i in range(n)], hoisted_rhs,
                 "(const double *s, const double *r, const double *k, double *ds)"),
                ("jacobian_and_rhs", [f"jac[{i * n + j}]" for i in range(n) for j in range(n)]
                 + [f"ds[{i}]" for i in range(n)], hoisted_jac,
                 "(const double *s, const double *r, const double *k, double *jac, double *ds)"),
                ("outputs", [f"r[HS_PLANT_{o.name}]" for o in PLANT.of("output") if o.name in outputs],
                 hoisted_outputs, "(const double *s, const double *k, double *r)"),
                ("input_jacobian", [f"jac[{i * len(model.INPUTS) + k}]" for i in range(n)
                                    for k in range(len(model.INPUTS))],
                 [e for row in jac_u for e in row], "(const double *s, const double *r, double *jac)"),
                ("output_jacobian", [f"jac[{i * width + j}]" for i in range(len(PHYSICAL_OUTPUTS))
                                     for j in range(width)],
                 [e for row in jac_y for e in row], "(const double *s, const double *r, double *jac)"),
                ("switches", [f"z[{i}]" for i in range(n_switches())], switches,
                 "(const double *s, const double *r, double *z)")):
            # the integrator's three take the parameters' parts from k; Model Exchange's take the parameters from r
            hoisted = function in ("rhs", "jacobian_and_rhs", "outputs")
            printer.constants = in_k if hoisted else {}
            c += _c_function(printer, f"static void {function}_{name}{signature}", targets, exprs, states, in_k,
                             void_s=function != "rhs", void_r=function != "outputs", void_k=hoisted)
        table.append(f"    {{{c_string(name)}, constants_{name}, rhs_{name}, jacobian_and_rhs_{name}, outputs_{name}, "
                     f"input_jacobian_{name}, output_jacobian_{name}, switches_{name}}},")
    c += ["const hs_plant_equations hs_plant_variants[HS_PLANT_N_VARIANTS] = {", *table, "};", ""]
    return "\n".join(h), "\n".join(c)


def plant_lanes() -> str:
    """``plant_lanes.c``: each variant's ``rhs`` and ``jacobian_and_rhs`` for 4 plants at once, their operations
    those of ``plant_equations.c`` lane by lane (:class:`hydroservo.codegen.LanesPrinter`), compiled for AVX2 in
    the core library only (an FMU's sources hold them but compile them to nothing).

    Returns
    -------
    str
    """
    states = set(model.STATE.values())
    printer = LanesPrinter(states, model.REAL.values(), PLANT.name)
    notice = NOTICE.format(source="the symbolic plant in fmus/plant/model.py")
    n = layout.N_STATES
    c = [f"/* The plant's right-hand side and Jacobian for 4 plants at once, one set per variant.\n * {notice} */",
         '#include "hs_plant.h"', '#include "plant_vars.h"', '#include "plant_equations.h"', "",
         "#if HS_VECTOR_LANES", '#pragma GCC target("avx2")', ""]
    table = []
    for index, (name, _, _) in enumerate(_variants()):
        hoisted_rhs, hoisted_jac, _, constants = _hoisted(index)
        printer.constants = {symbol: i for i, (symbol, _) in enumerate(constants)}
        for function, targets, exprs, signature in (
                ("rhs", [f"ds[{i}]" for i in range(n)], hoisted_rhs,
                 "(const hs_v *s, const hs_v *r, const hs_v *k, hs_v *ds)"),
                ("jacobian_and_rhs", [f"jac[{i * n + j}]" for i in range(n) for j in range(n)]
                 + [f"ds[{i}]" for i in range(n)], hoisted_jac,
                 "(const hs_v *s, const hs_v *r, const hs_v *k, hs_v *jac, hs_v *ds)")):
            c += _c_function(printer, f"static void {function}_lanes_{name}{signature}", targets, exprs, states,
                             printer.constants, void_s=function != "rhs", void_r=True, void_k=True)
        table.append(f"    {{rhs_lanes_{name}, jacobian_and_rhs_lanes_{name}}},")
    c += ["const hs_plant_lanes_equations hs_plant_lanes_variants[HS_PLANT_N_VARIANTS] = {", *table, "};",
          "#else", "typedef int hs_plant_no_lanes; /* an FMU's build: nothing here (ISO C wants a declaration) */",
          "#endif", ""]
    return "\n".join(c)


def _c_function(printer, header: str, targets: list, exprs: list, states: set, constants, void_s: bool,
                void_r: bool, void_k: bool) -> list:
    """A generated function's lines: its common subexpressions, then each target's expression, in the printer's
    C (``double``, or lanes); an argument that its expressions leave unread is cast to void where asked.

    Returns
    -------
    list of str
    """
    replacements, reduced = cse(exprs)
    used = set().union(*(e.free_symbols for _, e in replacements), *(e.free_symbols for e in reduced))
    lines = [header, "{"]
    if void_s and not (used & states):
        lines.append("    (void)s;")
    if void_r and not (used - states - set(constants)):
        lines.append("    (void)r;")
    if void_k and not (used & set(constants)):
        lines.append("    (void)k;")
    lines += [printer.declaration(symbol, e) for symbol, e in replacements]
    lines += [printer.assignment(target, e) for target, e in zip(targets, reduced)]
    return lines + ["}", ""]


def files() -> dict:
    """The Plant's generated files: path -> function returning its text.

    Returns
    -------
    dict
    """
    return {HERE / FILES[0]: lambda: plant_equations()[0], HERE / FILES[1]: lambda: plant_equations()[1],
            HERE / FILES[2]: plant_structure, HERE / FILES[3]: plant_lanes}
