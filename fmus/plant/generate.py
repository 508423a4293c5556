"""The Plant's generated C: its right-hand side, analytic Jacobian and outputs for every variant.

``python -m fmus.generate --only Plant`` writes ``plant_equations.[ch]`` beside this file from the
symbolic model (:mod:`.model`), with :mod:`hydroservo.codegen`'s printer.
"""
from __future__ import annotations

import functools

from hydroservo.codegen import NOTICE, PlantPrinter, cse
from hydroservo.tables import c_number, c_string

from . import HERE, MEASURED_SIGNALS, PLANT, layout, model

#: The generated files of the Plant, in this folder.
FILES = ("plant_equations.h", "plant_equations.c")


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
         "/* each measured signal: its physical output and the output its sensor reports */",
         f"enum {{ HS_PLANT_N_SENSED = {len(MEASURED_SIGNALS)} }};",
         "static const int hs_plant_sensed[HS_PLANT_N_SENSED][2] = {"
         + ", ".join(f"{{HS_PLANT_{n}, HS_PLANT_{n}_m}}" for n in MEASURED_SIGNALS) + "};",
         "",
         "typedef struct {",
         "    const char *name;",
         "    void (*rhs)(const double *s, const double *r, double *ds);      /* ds = f(s) */",
         "    void (*jacobian)(const double *s, const double *r, double *jac); /* row-major d f_i / d s_j */",
         "    void (*outputs)(const double *s, double *r);                     /* the Plant's outputs into r */",
         "} hs_plant_equations;", "",
         "extern const hs_plant_equations hs_plant_variants[HS_PLANT_N_VARIANTS];", "", "#endif", ""]
    c = [f"/* The plant's right-hand side, Jacobian and outputs, one set per variant.\n * {notice} */",
         '#include "hs_plant.h"', '#include "plant_vars.h"', '#include "plant_equations.h"', ""]
    table = []
    for friction, hydraulics, valve in layout.VARIANTS:
        assert layout.variant_index(friction, hydraulics, valve) == len(table)
        name = layout.variant_name(friction, hydraulics, valve)
        rhs, outputs = model.equations(friction, hydraulics, valve)
        jac = model.jacobian(rhs)
        for function, targets, exprs, signature in (
                ("rhs", [f"ds[{i}]" for i in range(n)], [rhs[s] for s in layout.STATES],
                 "(const double *s, const double *r, double *ds)"),
                ("jacobian", [f"jac[{i * n + j}]" for i in range(n) for j in range(n)],
                 [e for row in jac for e in row], "(const double *s, const double *r, double *jac)"),
                ("outputs", [f"r[HS_PLANT_{o.name}]" for o in PLANT.of("output") if o.name in outputs],
                 [outputs[o.name] for o in PLANT.of("output") if o.name in outputs], "(const double *s, double *r)")):
            replacements, reduced = cse(exprs)
            used = set().union(*(e.free_symbols for _, e in replacements), *(e.free_symbols for e in reduced))
            c.append(f"static void {function}_{name}{signature}")
            c.append("{")
            if function != "rhs" and not (used & states):
                c.append("    (void)s;")
            c += [f"    const double {sym} = {printer.doprint(e)};" for sym, e in replacements]
            c += [f"    {target} = {printer.doprint(e)};" for target, e in zip(targets, reduced)]
            c += ["}", ""]
        table.append(f"    {{{c_string(name)}, rhs_{name}, jacobian_{name}, outputs_{name}}},")
    c += ["const hs_plant_equations hs_plant_variants[HS_PLANT_N_VARIANTS] = {", *table, "};", ""]
    return "\n".join(h), "\n".join(c)


def files() -> dict:
    """The Plant's generated files: path -> function returning its text.

    Returns
    -------
    dict
    """
    return {HERE / FILES[0]: lambda: plant_equations()[0], HERE / FILES[1]: lambda: plant_equations()[1]}
