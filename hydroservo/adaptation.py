"""Choosing the adaptation gains of BS1 and BS2 (the paper gives none).

    python -m hydroservo.adaptation bs1|bs2      # prints the gains; takes a few minutes

1. Start: each gain from the size of its estimate and of its tuning
   function, Gamma_j = |theta_j(0)| / rms(tau_j) per second (gamma, gamma_b
   likewise), with the rms measured on the default sine run without
   adaptation.
2. Search on a grid of decades: of all moves that multiply one gain by 10
   or 100, take the one that lowers the cost most, until no move lowers it
   by 0.1 %.  The cost is the sum of the RMS tracking errors of four runs,
   20 s each, on the realistic plant at 1 ms: the default sine and
   point-to-point references, each without and with one sample of delay
   between controller and plant (the delay of a Jacobi co-simulation, as in
   libcosim, and of a controller that needs a sample to compute); infinite
   where the estimates diverge.
3. Margin: while ten times a gain makes one of the four runs diverge,
   divide that gain by ten, so every gain sits at least a factor 10 below
   instability of the adaptation.

The runs use :func:`closed_loop`, the sampled loop of layer 1 (the same
semantics as the co-simulation master's Gauss-Seidel scheme).
"""
from __future__ import annotations

import math
import sys

import numpy as np

from . import backstepping as B
from . import parameters as P
from . import plant as plant_model
from . import reference as R


def closed_loop(make_controller, reference: str, t_end: float = 20.0, sample_period: float = 1e-3,
                delay: bool = False):
    """(RMS error, max error) of a controller on the realistic plant; (inf, inf) if it diverges.

    With ``delay`` the command reaches the plant one sample late (the
    semantics of a Jacobi co-simulation, and of a controller whose
    computation takes one sample).
    """
    values = P.default_plant_parameters()
    values.update({p.name: p.default for p in P.PLANT_INITIAL})
    plant = plant_model.Plant(values, **P.REALISTIC)
    ref = R.Sine(**R.DEFAULT_SINE) if reference == "sine" else R.PointToPoint(**R.DEFAULT_POINT_TO_POINT)
    controller = make_controller(sample_period)
    n = int(round(t_end / sample_period))
    errors = np.empty(n)
    held = 0.0
    for k in range(n):
        r = ref(k * sample_period)
        o = plant.out
        try:
            if isinstance(controller, B.BS2Controller):
                u = controller.sample(o[0], o[1], o[2], o[3], o[4], r)
            else:
                u = controller.sample(o[0], o[1], o[2], r[:4])
        except B.ControlError:
            return math.inf, math.inf
        errors[k] = r[0] - o[0]
        if delay:
            u, held = held, u
        if plant.step(sample_period, u) != plant_model.OK:
            return math.inf, math.inf
    return float(np.sqrt(np.mean(errors ** 2))), float(np.max(np.abs(errors)))


def factory(kind: str, adapt, gamma, gamma_b=None):
    model = P.controller_model_parameters()
    if kind == "bs1":
        return lambda h: B.BS1Controller(model, adapt=adapt, gamma=gamma, sample_period=h)
    return lambda h: B.BS2Controller(model, adapt=adapt, gamma=gamma, gamma_b=gamma_b, sample_period=h)


def cost(kind: str, gains: list[float]) -> float:
    n = 4 if kind == "bs1" else 6
    make = factory(kind, tuple(gains[:n]), gains[n], *(gains[n + 1:]))
    return sum(closed_loop(make, reference, delay=delay)[0] for reference in ("sine", "step")
               for delay in (False, True))


def starting_gains(kind: str) -> list[float]:
    """Step 1: the size of each estimate over the rms of its tuning function (per second)."""
    from . import laws_aot
    model = P.controller_model_parameters()
    bs1, bs2, branch = laws_aot.laws()
    values = P.default_plant_parameters()
    values.update({p.name: p.default for p in P.PLANT_INITIAL})
    plant = plant_model.Plant(values, **P.REALISTIC)
    ref = R.Sine(**R.DEFAULT_SINE)
    taus = []
    if kind == "bs1":
        c = B.BS1Controller(model, adapt=(0.0,) * 4, gamma=0.0)
        unit = B._bs1.bs1_law_constants(*c.gains, 1.0, 1.0, 1.0, 1.0, 1.0)
        for k in range(20000):
            r, o = ref(k * 1e-3), plant.out
            out = bs1(o[0], o[1], o[2] / c.m_over_a, *c.theta_hat, c.lambda_hat, *r[:4], *unit)
            taus.append(out[4:9])
            plant.step(1e-3, c.sample(o[0], o[1], o[2], r[:4]))
        estimates = [*c.theta_hat, c.lambda_hat]
    else:
        c = B.BS2Controller(model, adapt=(0.0,) * 6, gamma=0.0, gamma_b=0.0)
        unit = B._bs2.bs2_law_constants(*c.gains, *(1.0,) * 6, 1.0, 1.0, c.m_over_a)
        for k in range(20000):
            r, o = ref(k * 1e-3), plant.out
            x3, x4, x5 = o[2] / c.m_over_a, c.scale * o[3], c.scale * o[4]
            w = branch(o[0], o[1], x3, x4, x5, *c.theta_hat, c.b_hat, c.lambda_hat, *r, 0.0, 0.0, *unit)[0]
            s = 1.0 if w >= 0 else -1.0
            out = bs2(o[0], o[1], x3, x4, x5, *c.theta_hat, c.b_hat, c.lambda_hat, *r, c.f(o[2], s), s, *unit)
            taus.append((*out[6:12], out[13], out[12]))
            plant.step(1e-3, c.sample(o[0], o[1], o[2], o[3], o[4], r))
        estimates = [*c.theta_hat, c.lambda_hat, c.b_hat]
    rms = np.sqrt(np.mean(np.array(taus) ** 2, axis=0))
    return [abs(e) / t for e, t in zip(estimates, rms)]


def tune(kind: str, max_moves: int = 40, log=print) -> list[float]:
    """Steps 1 and 2; returns [Gamma_1..n, gamma(, gamma_b)]."""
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
        log(f"gain {j} -> {gains[j]:.3g}: cost {best:.4g}")
    # the margin: every gain ten times larger must still run both references
    for j in range(len(gains)):
        while True:
            margin = list(gains)
            margin[j] *= 10.0
            if math.isfinite(cost(kind, margin)):
                break
            gains[j] /= 10.0
            log(f"gain {j} backed off to {gains[j]:.3g} for the margin")
    log(f"final cost {cost(kind, gains):.4g}")
    return gains


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] not in ("bs1", "bs2"):
        print("usage: python -m hydroservo.adaptation bs1|bs2", file=sys.stderr)
        return 2
    import tempfile
    from . import laws_aot
    with tempfile.TemporaryDirectory() as tmp:  # the compiled laws: same numbers, ten times faster
        laws_aot.compile_ahead_of_time(tmp)
        sys.path.insert(0, tmp)
        gains = tune(argv[0])
    print("gains:", ", ".join(f"{g:.2g}" for g in gains))
    return 0


if __name__ == "__main__":
    sys.exit(main())
