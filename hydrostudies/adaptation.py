"""Choosing the adaptation gains of BS1 and BS2 (the paper gives none).

    python -m hydrostudies.adaptation bs1|bs2      # prints the gains; takes a few minutes

1. Start: each gain from the size of its estimate and of its tuning
   function, Gamma_j = |theta_j(0)| / rms(tau_j) per second (gamma, gamma_b
   likewise), with the rms measured on the default sine run without
   adaptation.
2. Search on a grid of decades: of all moves that multiply one gain by 10
   or 100, take the one that lowers the cost most, until no move lowers it
   by 0.1 %.  The cost is the sum of the RMS tracking errors of four runs,
   20 s each, on the realistic plant at 1 ms: the default sine and
   point-to-point references, each in the Gauss-Seidel loop and in the
   Jacobi loop, whose one sample of delay between controller and plant is
   that of libcosim and of a controller that needs a sample to compute;
   infinite where a run fails (the estimates diverge).
3. Margin: while ten times a gain makes one of the four runs fail, divide
   that gain by ten, so every gain sits at least a factor 10 below
   instability of the adaptation.

The runs use the compiled core in this process (``engine="core"``), the
same code as the FMUs.
"""
from __future__ import annotations

import math
import re
import sys

import numpy as np

from cosim.participant import CoSimulationError
from fmus.controller import controller
from hydroservo.core import Law

from .scenarios import Scenario

#: The designs this search is for: those with adaptation gains and the branch s of BS1 and BS2's laws.
DESIGNS = ("bs1", "bs2")


def gain_names(kind: str) -> tuple[str, ...]:
    """The adaptation gains of a design, as its FMU declares them: Gamma1, Gamma2, ..., gamma (and gamma_b).

    Returns
    -------
    tuple of str
    """
    names = [v.name for v in controller(kind).spec.of("parameter") if re.fullmatch(r"Gamma\d+", v.name)]
    return (*names, *(n for n in ("gamma", "gamma_b") if n in controller(kind).spec.defaults()))


def cost(kind: str, gains: list[float]) -> float:
    """Sum of the RMS tracking errors of the four runs (infinite where one fails).

    Returns
    -------
    float
    """
    fmu = controller(kind).fmu
    parameters = {fmu: dict(zip(gain_names(kind), gains))}
    total = 0.0
    for reference in ("sine", "step"):
        for scheme in ("gauss-seidel", "jacobi"):
            try:
                rec = Scenario(kind, reference, scheme=scheme, parameters=parameters, engine="core").run(
                    record=("y_r", "y"))
            except CoSimulationError:
                return math.inf
            total += float(np.sqrt(np.mean((rec["y_r"] - rec["y"]) ** 2)))
    return total


def starting_gains(kind: str) -> list[float]:
    """Step 1: the size of each estimate over the rms of its tuning function (per second).

    Returns
    -------
    list of float
    """
    fmu = controller(kind).fmu
    off = {name: 0.0 for name in gain_names(kind)}
    rec = Scenario(kind, "sine", parameters={fmu: off}, engine="core").run()
    law = Law(f"{kind}_law")
    defaults = rec.metadata["fmus"][fmu]["defaults"]
    m_over_a = defaults["M"] / defaults["A"]
    unit = {g: 1.0 for g in law.gains} | {g: defaults[g] for g in law.gains if g.startswith("L")} | \
        {"M_over_A": m_over_a}
    constants = law.constants(*(unit[g] for g in law.gains))
    scale = defaults.get("spool_scale", 1.0)
    p_s, guard = defaults["p_s"], defaults["f_guard"]
    rates = []
    for k in range(len(rec.time) - 1):
        x = {"x1": rec["y"][k], "x2": rec["v"][k], "x3": rec["p_L"][k] / m_over_a,
             "x4": scale * rec["x_v"][k], "x5": scale * rec["v_v"][k],
             **{f"yr{j}": rec["y_r" if j == 0 else f"y_r_d{j}"][k] for j in range(6)}}
        x |= {f"theta_hat{j}": rec[f"theta_hat{j}"][k] for j in range(1, 7) if f"theta_hat{j}" in law.inputs}
        x |= {"lambda_hat": rec["lambda_hat"][k], "b_hat": rec["b_hat"][k] if "b_hat" in law.inputs else 0.0}
        x["s"] = 1.0
        x["f"] = math.sqrt(max(p_s - rec["p_L"][k], guard * p_s))
        out = law({n: x[n] for n in law.inputs}, constants)
        rates.append([out[n] for n in law.output_names if "_dot" in n])
    rms = np.sqrt(np.mean(np.array(rates) ** 2, axis=0))
    names = [n for n in law.output_names if "_dot" in n]
    estimates = {n: rec[n.replace("_dot", "")][0] for n in names}
    by_gain = {"gamma": "lambda_hat_dot", "gamma_b": "b_hat_dot",
               **{f"Gamma{j}": f"theta_hat_dot{j}" for j in range(1, 7)}}
    return [abs(estimates[by_gain[g]]) / rms[names.index(by_gain[g])] for g in gain_names(kind)]


def tune(kind: str, max_moves: int = 40, log=print) -> list[float]:
    """Steps 1 to 3.

    Returns
    -------
    list of float
        The gains of :func:`gain_names` for ``kind``.
    """
    gains = starting_gains(kind)
    best = cost(kind, gains)
    log(f"start {['%.3g' % g for g in gains]}: cost {best:.4g}")
    for _ in range(max_moves):
        # the best single move: one gain times 10 or 100
        moves = []
        for j in range(len(gains)):
            for factor in (10.0, 100.0):
                trial = list(gains)
                trial[j] *= factor
                moves.append((cost(kind, trial), j, trial))
        c, j, trial = min(moves, key=lambda m: m[0])
        if not c < 0.999 * best:
            break
        gains, best = trial, c
        log(f"gain {gain_names(kind)[j]} -> {gains[j]:.3g}: cost {best:.4g}")
    # the margin: every gain ten times larger must still run all four loops
    for j in range(len(gains)):
        while True:
            margin = list(gains)
            margin[j] *= 10.0
            if math.isfinite(cost(kind, margin)):
                break
            gains[j] /= 10.0
            log(f"gain {gain_names(kind)[j]} backed off to {gains[j]:.3g} for the margin")
    log(f"final cost {cost(kind, gains):.4g}")
    return gains


def main(argv=None) -> int:
    """Print the gains the search finds.

    Returns
    -------
    int
    """
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] not in DESIGNS:
        print("usage: python -m hydrostudies.adaptation bs1|bs2", file=sys.stderr)
        return 2
    gains = tune(argv[0])
    print("gains:", ", ".join(f"{n} = {g:.2g}" for n, g in zip(gain_names(argv[0]), gains)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
