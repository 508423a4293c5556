"""Operation counts of the BS2 stabilising functions, beside the paper's Table 3.

    python -m fmus.controller.bs2.cost

A division counts as a multiplication, a subtraction or a negation as an
addition; assignments are the statements that store a value, the returned
values included.  The counts are of the code the generator writes
(:mod:`hydroservo.codegen`: constants hoisted, common factors pulled, CSE),
in its one expression syntax, which the C core compiles.
"""
from __future__ import annotations

import ast

import sympy as sp

from hydroservo import codegen

from . import derivation
from ..backstepping.derivation import Design

#: Table 3 of the paper: (multiplications, additions) original; (multiplications, additions, assignments) optimised.
PAPER_TABLE_3 = {
    "alpha1": ((1, 2), (1, 2, None)),
    "alpha2": ((6, 9), (6, 9, None)),
    "alpha3": ((43, 67), (27, 30, 7)),
    "alpha4": ((707, 1085), (128, 122, 53)),
    "alpha5": ((29591, 44486), (699, 513, 222)),
}


def count_operations(source: str) -> dict:
    """Operations in the printed code (see the module docstring); powers and calls are counted apart.

    Returns
    -------
    dict
        ``{"mul": ..., "add": ..., "assign": ..., "call": ...}``.
    """
    counts = {"mul": 0, "add": 0, "assign": 0, "call": 0}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, (ast.Mult, ast.Div)):
                counts["mul"] += 1
            elif isinstance(node.op, (ast.Add, ast.Sub)):
                counts["add"] += 1
            else:
                counts["call"] += 1
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            counts["add"] += 1
        elif isinstance(node, ast.Assign):
            counts["assign"] += 1
        elif isinstance(node, ast.Return) and isinstance(node.value, ast.Tuple):
            counts["assign"] += len(node.value.elts)
        elif isinstance(node, ast.Call):
            counts["call"] += 1
    return counts


def stabilising_functions(d: Design) -> dict:
    """alpha1 ... alpha5 of BS2 as this project computes them (alpha3 with its reference term; alpha5 = u).

    Returns
    -------
    dict
    """
    lam_hat = d.estimates["lambda_hat"][0]
    alpha3 = lam_hat * (d.alpha_bar[2] + d.refs[3]) / d.f
    return {"alpha1": d.alpha_bar[0], "alpha2": d.alpha_bar[1], "alpha3": alpha3, "alpha4": d.alpha_bar[3],
            "alpha5": d.u}


def _printed(replacements, reduced) -> str:
    p = codegen.LawPrinter()
    lines = ["def law():"] + [f"    {s} = {p.doprint(e)}" for s, e in replacements]
    lines.append("    return (" + ", ".join(p.doprint(e) for e in reduced) + ",)")
    return "\n".join(lines) + "\n"


def trade_assignments(replacements, reduced, max_assignments: int):
    """Inline one-operation temporaries used twice (each trades an assignment for an operation) until at most
    ``max_assignments`` remain.  Neutral in the sum of the three counts.

    Returns
    -------
    replacements, reduced
    """
    printer = codegen.LawPrinter()

    def cost(e):
        c = count_operations("x = " + printer.doprint(e))
        return c["mul"] + c["add"]
    replacements = list(replacements)
    while len(replacements) + len(reduced) > max_assignments:
        uses = {s: 0 for s, _ in replacements}
        for e in [e for _, e in replacements] + list(reduced):
            for node in sp.preorder_traversal(e):
                if node in uses:
                    uses[node] += 1
        candidates = [(uses[s], i) for i, (s, e) in enumerate(replacements) if cost(e) <= 1 and uses[s] <= 2]
        if not candidates:
            break
        _, i = min(candidates)
        symbol, expr = replacements.pop(i)
        replacements = [(s, e.xreplace({symbol: expr})) for s, e in replacements]
        reduced = [e.xreplace({symbol: expr}) for e in reduced]
    return replacements, reduced


def cost_table(d: Design | None = None) -> dict:
    """Operation counts per stabilising function of BS2.

    'unoptimised': the expression as derived, one tree.  'optimised': per evaluation, after hoisting the
    gain-only parts (computed once per run, counted apart), pulling common factors and CSE.  'alpha5 traded':
    the optimised alpha5 with one-operation temporaries inlined down to the paper's 222 assignments.

    Returns
    -------
    dict
    """
    d = d or derivation.derive_bs2()
    law = derivation.law()
    constants = set(law.gains)
    rows = {}
    for name, expr in stabilising_functions(d).items():
        plain = count_operations(_printed([], [expr]))
        rewritten, definitions = codegen.optimise({name: expr}, constants)
        replacements, reduced = codegen.cse([rewritten[name]])
        rows[name] = {"unoptimised": plain, "optimised": count_operations(_printed(replacements, reduced)),
                      "once per run": count_operations(_printed(*codegen.cse([e for _, e in definitions])))}
        if name == "alpha5":
            traded = trade_assignments(replacements, reduced, PAPER_TABLE_3["alpha5"][1][2] - 1)
            rows["alpha5 traded"] = {"unoptimised": None, "optimised": count_operations(_printed(*traded)),
                                     "once per run": rows[name]["once per run"]}
    definitions, functions = law.prepared()
    _, replacements, reduced = functions[law.name]
    rows["whole law"] = {"unoptimised": None, "optimised": count_operations(_printed(replacements, reduced)),
                         "once per run": count_operations(_printed(*codegen.cse([e for _, e in definitions])))}
    return rows


def print_cost_table(rows: dict) -> None:
    """Print :func:`cost_table` beside the paper's Table 3 (returns nothing)."""
    print("Cost of the BS2 stabilising functions: multiplications x, additions +, assignments =")
    print("(a division counts as a multiplication, a subtraction or a negation as an addition; integer powers")
    print("are written as products and f = sqrt(p_s - s p_L) is computed once outside, so no calls remain)")
    print()
    print(f"{'':14} | {'paper original':>15} | {'paper optimised':>17} | {'ours unoptimised':>17} | "
          f"{'ours optimised':>17} | {'ours once per run':>17}")

    def fmt(c, assign=True):
        if c is None:
            return ""
        return f"{c['mul']}x {c['add']}+" + (f" {c['assign']}=" if assign else "")
    for name, row in rows.items():
        paper = PAPER_TABLE_3.get(name)
        p_orig = f"{paper[0][0]}x {paper[0][1]}+" if paper else ""
        p_opt = (f"{paper[1][0]}x {paper[1][1]}+" + (f" {paper[1][2]}=" if paper[1][2] else "")) if paper else ""
        print(f"{name:14} | {p_orig:>15} | {p_opt:>17} | {fmt(row['unoptimised'], False):>17} | "
              f"{fmt(row['optimised']):>17} | {fmt(row['once per run']):>17}")
    print()
    print("'whole law': u, z1..z5 and every update law, as csrc/generated/bs2_law.c computes them each sample;")
    print("'alpha5 traded': alpha5 with one-operation temporaries inlined until fewer than 222 assignments remain")


if __name__ == "__main__":
    print_cost_table(cost_table())
