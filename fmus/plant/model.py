"""The plant's equations, written once, symbolically; the core's C right-hand side and Jacobian are generated.

:func:`equations` returns, for one variant of the model, the time derivative
of every state and every output as sympy expressions of the state
(:data:`fmus.plant.layout.STATES`) and of the Plant's Real variables (its
parameters and the inputs ``i_v``, ``F_ext``).  ``python -m fmus.generate``
differentiates them for the analytic Jacobian the integrator needs and
prints both as C (``csrc/generated/plant_equations.c``).

Equations (docs/plant.md derives them from the paper):

* mechanics:   M dv/dt = A p_L - k y - d v - F_fric + F_ext
* friction:    F_fric = sigma_2 v (linear, eq. 1) or LuGre
               dz/dt = v - sigma_0 |v| z / g(v),  g(v) = F_c + (F_s - F_c) exp(-(v/v_s)^2),
               F_fric = sigma_0 z + sigma_1 dz/dt + sigma_2 v
* load-pressure hydraulics (eq. 3 in SI):
               (V_t / 4 beta) dp_L/dt = Q_L - A v - c_L p_L,
               Q_L = C_d w x sqrt((p_s - p_T - sign(x) p_L) / rho)
* two-chamber hydraulics, V_A,B = V_t/2 +- A y, leakage Q_i = c_L (p_A - p_B):
               (V_A / beta) dp_A/dt = Q_A - A v - Q_i,   (V_B / beta) dp_B/dt = A v + Q_i - Q_B
  with one orifice per metering edge, Q = C_d w |x| sqrt(2 dp / rho),
  P->A and B->T for x > 0, P->B and A->T for x < 0; with the chambers
  symmetric about p_s/2 this is exactly the Q_L above.
* two chambers of aerated oil: as above with the mixture's bulk modulus E(p) of
  :func:`bulk_modulus` for beta, mass-conserving (:func:`mixture_volume`; docs/plant.md,
  "Cavitation"); pressures are gauge, above p_atm, and never fall below p_vap absolute.
* valve:       x = sat(K_v i) (proportional) or, eq. (4) with static gain K_v,
               d2x_v/dt2 = omega_v^2 (sat(K_v i) - x_v) - 2 D omega_v dx_v/dt, x = sat(x_v);
               sat limits to +-x_v_max.

Square roots are signed and laminar below ``dp_lam`` (:class:`SignedSqrt`), so a reversed pressure
drop reverses the flow, and the Jacobian stays finite at zero drop.
"""
from __future__ import annotations

import sympy as sp

from .layout import STATES
from . import FRICTION, HYDRAULICS, PLANT, VALVE


class SignedSqrt(sp.Function):
    """sign(dp) sqrt(|dp|), laminar (a C1 cubic in dp) for |dp| < dp_lam: ``hs_ssqrt(dp, dp_lam)`` in C."""

    nargs = 2

    def fdiff(self, argindex=1):
        if argindex == 1:
            return SignedSqrtSlope(*self.args)
        raise ValueError("the laminar width dp_lam is a parameter: no derivative with respect to it is needed")


class SignedSqrtSlope(sp.Function):
    """d/d(dp) of :class:`SignedSqrt`: ``hs_ssqrt_slope(dp, dp_lam)`` in C."""

    nargs = 2


class Clip(sp.Function):
    """x limited to [-limit, limit]: ``hs_clip(x, limit)`` in C."""

    nargs = 2

    def fdiff(self, argindex=1):
        if argindex == 1:
            return ClipSlope(*self.args)
        raise ValueError("the limit is a parameter: no derivative with respect to it is needed")


class ClipSlope(sp.Function):
    """d/dx of :class:`Clip`: 1 inside the limits, 0 outside (``hs_clip_slope``)."""

    nargs = 2


class FreeAirExpansion(sp.Function):
    """The free air's polytropic expansion ``((p_atm - p_vap) / (p + p_atm - p_vap)) ** (1 / n)`` where any air is
    undissolved (``p <= 0`` or ``p + p_atm < p_crit``), 0 where all of it is dissolved and the expansion is multiplied
    by zero anyway.  Its arguments are ``(p, p_atm, p_crit, q, m)`` with ``q = 1 / (p_atm - p_vap)`` and
    ``m = -1 / n``, so that the expansion is ``(1 + q p) ** m``: ``hs_free_air_expansion(p, p_atm, p_crit, q, m)`` in
    C computes it as ``exp(m log(1 + q p))``, with q and m constants of the generated code (hoisted from the
    parameters).  That is two thirds of pow's instructions and no division; ``exp(m L)`` has the relative error
    of L's absolute error times m, so it is as accurate as pow to within an ulp or two.

    A function of its own so that the generated code's common subexpressions cannot hoist its ``exp`` out of the
    branch that needs it: the chambers work above ``p_crit``, where the expansion was computed and multiplied by zero
    (two a right-hand side, about 13 % of the closed-loop step's instructions).  Its derivative is itself times
    ``m q / (1 + q p)``, so the Jacobian's is gated too.
    """

    nargs = 5

    def fdiff(self, argindex=1):
        if argindex == 1:
            p, _, _, q, m = self.args
            return self * m * q / (1 + q * p)
        raise ValueError("p_atm, p_crit, q and m are of the parameters: no derivative with respect to them is needed")

    def _eval_rewrite_as_Piecewise(self, p, p_atm, p_crit, q, m, **kwargs):
        return sp.Piecewise(((1 + q * p) ** m, sp.Or(p <= 0, p + p_atm < p_crit)), (sp.Integer(0), True))


#: One symbol per state and per Real variable of the Plant (parameters, inputs, outputs).
STATE = {name: sp.Symbol(name, real=True) for name in STATES}
_POSITIVE = {"M", "A", "beta", "rho", "V_t", "C_d", "w", "p_s", "K_v", "omega_v", "D", "x_v_max", "sigma_0",
             "F_c", "F_s", "v_s", "p_atm", "polytropic_index", "p_crit", "p_vap"}

def entrained_air(p, r):
    """Volume of the free air per unit volume of liquid at atmospheric pressure, at gauge pressure ``p``.

    The air's volume fraction at atmospheric pressure is ``air_fraction``; above atmospheric pressure the
    air dissolves, linearly in pressure, until none is left at ``p_crit`` (the "linear" air dissolution of
    the Simscape isothermal liquid); what is free is compressed polytropically.  The bubbles hold air and
    oil vapour, so the air's partial pressure is the absolute pressure less ``p_vap`` (Dalton), and the
    air's volume grows without bound as the pressure falls to the vapour pressure: the domain of the
    equations is p + p_atm > p_vap, which the integrator keeps to (it rejects a step that leaves it).

    Returns
    -------
    sympy.Expr
    """
    absolute = p + r["p_atm"]
    undissolved = sp.Piecewise((sp.Integer(1), p <= 0),
                               ((r["p_crit"] - absolute) / (r["p_crit"] - r["p_atm"]), absolute < r["p_crit"]),
                               (sp.Integer(0), True))
    ratio = r["air_fraction"] / (1 - r["air_fraction"])
    return ratio * undissolved * FreeAirExpansion(p, r["p_atm"], r["p_crit"], 1 / (r["p_atm"] - r["p_vap"]),
                                                  -1 / r["polytropic_index"])


def mixture_volume(p, r):
    """Volume of a unit mass of oil with its air, relative to the liquid's volume at atmospheric pressure.

    The liquid has the constant bulk modulus ``beta``; the air's mass is negligible.  The mixture's density
    is proportional to the inverse of this, and its bulk modulus is -v / (dv/dp).

    Returns
    -------
    sympy.Expr
    """
    return sp.exp(-p / r["beta"]) + entrained_air(p, r)


def bulk_modulus(p, r):
    """The mixture's bulk modulus at gauge pressure ``p``: rho / (d rho / dp) of :func:`mixture_volume`.

    Returns
    -------
    sympy.Expr
    """
    v = mixture_volume(p, r)
    return v / -sp.diff(v, p)
REAL = {v.name: sp.Symbol(v.name, positive=True) if v.name in _POSITIVE else sp.Symbol(v.name, real=True)
        for v in PLANT.variables if v.type == "Real"}


def equations(friction: int, hydraulics: int, valve: int) -> tuple[dict, dict]:
    """The right-hand side and the outputs of one variant, as sympy expressions.

    Parameters
    ----------
    friction, hydraulics, valve : int
        Codes of the enumerations FrictionModel, HydraulicsModel, ValveModel.

    Returns
    -------
    rhs : dict
        State name -> its time derivative (0 for unused states).
    outputs : dict
        Output name of the Plant -> expression.
    """
    s, r = STATE, REAL
    y, v, p_a, p_b, x_v, v_v, z = (s[n] for n in STATES)
    rhs = {name: sp.Integer(0) for name in STATES}
    # valve: the opening that enters the orifices
    if valve == VALVE.value("second_order"):
        x = Clip(x_v, r["x_v_max"])
        w = r["omega_v"]
        rhs["x_v"] = v_v
        rhs["v_v"] = w * w * (Clip(r["K_v"] * r["i_v"], r["x_v_max"]) - x_v) - 2 * r["D"] * w * v_v
        spool_velocity = v_v
    else:
        x = Clip(r["K_v"] * r["i_v"], r["x_v_max"])
        spool_velocity = sp.Integer(0)
    # friction
    if friction == FRICTION.value("lugre"):
        g = r["F_c"] + (r["F_s"] - r["F_c"]) * sp.exp(-(v / r["v_s"]) ** 2)
        dz = v - r["sigma_0"] * sp.Abs(v) * z / g
        rhs["z"] = dz
        f_fric = r["sigma_0"] * z + r["sigma_1"] * dz + r["sigma_2"] * v
    else:
        f_fric = r["sigma_2"] * v
    # hydraulics
    lam = r["dp_lam"]
    if hydraulics == HYDRAULICS.value("two_chamber"):
        p_l = p_a - p_b
        c = r["C_d"] * r["w"] * sp.sqrt(2 / r["rho"])
        q_a = sp.Piecewise((c * x * SignedSqrt(r["p_s"] - p_a, lam), x >= 0),
                           (c * x * SignedSqrt(p_a - r["p_T"], lam), True))
        q_b = sp.Piecewise((c * x * SignedSqrt(p_b - r["p_T"], lam), x >= 0),
                           (c * x * SignedSqrt(r["p_s"] - p_b, lam), True))
        q_leak = r["c_L"] * p_l
        v_a = r["V_t"] / 2 + r["A"] * y
        v_b = r["V_t"] / 2 - r["A"] * y
        rhs["p_A"] = r["beta"] / v_a * (q_a - r["A"] * v - q_leak)
        rhs["p_B"] = r["beta"] / v_b * (r["A"] * v + q_leak - q_b)
        chamber_a, chamber_b = p_a, p_b
        beta_a = beta_b = r["beta"]
    elif hydraulics == HYDRAULICS.value("two_chamber_aerated"):
        # Mass balances: the chamber's mass rho(p) V changes by rho(p) times the valve's volume flow
        # (measured in the chamber) and by the leakage's mass flow, carried at the density of the
        # chamber it leaves; with E = rho / (d rho / dp) this is dp/dt = E / V (Q - dV/dt).
        p_l = p_a - p_b
        c = r["C_d"] * r["w"] * sp.sqrt(2 / r["rho"])
        q_a = sp.Piecewise((c * x * SignedSqrt(r["p_s"] - p_a, lam), x >= 0),
                           (c * x * SignedSqrt(p_a - r["p_T"], lam), True))
        q_b = sp.Piecewise((c * x * SignedSqrt(p_b - r["p_T"], lam), x >= 0),
                           (c * x * SignedSqrt(r["p_s"] - p_b, lam), True))
        volume_a, volume_b = mixture_volume(p_a, r), mixture_volume(p_b, r)
        # leakage volume flow as seen from A and from B: the mass flow c_L p_L rho_upstream over each density
        leak_a = r["c_L"] * p_l * sp.Piecewise((sp.Integer(1), p_l >= 0), (volume_a / volume_b, True))
        leak_b = r["c_L"] * p_l * sp.Piecewise((volume_b / volume_a, p_l >= 0), (sp.Integer(1), True))
        beta_a, beta_b = bulk_modulus(p_a, r), bulk_modulus(p_b, r)
        v_a = r["V_t"] / 2 + r["A"] * y
        v_b = r["V_t"] / 2 - r["A"] * y
        rhs["p_A"] = beta_a / v_a * (q_a - r["A"] * v - leak_a)
        rhs["p_B"] = beta_b / v_b * (r["A"] * v + leak_b - q_b)
        chamber_a, chamber_b = p_a, p_b
    else:
        p_l = p_a
        supply = r["p_s"] - r["p_T"]
        q_l = sp.Piecewise((r["C_d"] * r["w"] * x * SignedSqrt(supply - p_l, lam), x >= 0),
                           (r["C_d"] * r["w"] * x * SignedSqrt(supply + p_l, lam), True)) / sp.sqrt(r["rho"])
        rhs["p_A"] = 4 * r["beta"] / r["V_t"] * (q_l - r["A"] * v - r["c_L"] * p_l)
        q_a = q_b = q_l
        mean = (r["p_s"] + r["p_T"]) / 2
        chamber_a, chamber_b = mean + p_l / 2, mean - p_l / 2
        beta_a = beta_b = r["beta"]
    rhs["y"] = v
    rhs["v"] = (r["A"] * p_l - r["k"] * y - r["d"] * v - f_fric + r["F_ext"]) / r["M"]
    outputs = {"y": y, "v": v, "p_L": p_l, "x_v": x, "v_v": spool_velocity, "p_A": chamber_a, "p_B": chamber_b,
               "beta_A": beta_a, "beta_B": beta_b, "F_fric": f_fric, "Q_A": q_a, "Q_B": q_b}
    # the measurement outputs (<name>_m) are the sensors' business, in csrc/src/plant.c
    assert set(outputs) == {o.name for o in PLANT.of("output") if not o.name.endswith("_m")}
    return rhs, outputs


def jacobian(rhs: dict) -> list[list]:
    """d rhs_i / d s_j, row by row, by symbolic differentiation.

    Returns
    -------
    list of list of sympy.Expr
    """
    return [[sp.diff(rhs[i], STATE[j]) for j in STATES] for i in STATES]


#: The Plant's Real inputs, in the order of the generated input Jacobians' columns.
INPUTS = ("i_v", "F_ext")


def input_jacobian(rhs: dict) -> list[list]:
    """d rhs_i / d u_k for the inputs u of :data:`INPUTS`, row by row.

    Returns
    -------
    list of list of sympy.Expr
    """
    return [[sp.diff(rhs[i], REAL[u]) for u in INPUTS] for i in STATES]


def output_jacobian(outputs: dict, names) -> list[list]:
    """d output / d (s, u) of the outputs ``names``: one row per output, the states then :data:`INPUTS`.

    Returns
    -------
    list of list of sympy.Expr
    """
    knowns = [STATE[j] for j in STATES] + [REAL[u] for u in INPUTS]
    return [[sp.diff(outputs[o], k) for k in knowns] for o in names]


def switches(rhs: dict) -> list:
    """The functions whose sign changes where the right-hand side switches its form (the event indicators of
    Model Exchange): every Piecewise condition (the valve's flow direction, the leakage's direction, the air's
    dissolution), both limits of every Clip (the spool's and the command's saturation), both ends of every
    laminar region of a SignedSqrt, the argument of every Abs and sign (the LuGre bristles' direction).

    Each is written as an expression that crosses zero there; duplicates are dropped.  A Clip inside a
    condition is replaced by its argument (the same sign, and smooth).  The right-hand side is continuous across
    every one of them (the forms meet), so crossing one is a kink, never a jump.

    Returns
    -------
    list of sympy.Expr
    """
    return [e for e, _ in described_switches(rhs)]


def described_switches(rhs: dict) -> list:
    """:func:`switches` with what each is, in words: the switch's kind, in which state's equation it was found
    first, and where it crosses zero (the event indicators' descriptions).

    Returns
    -------
    list of (sympy.Expr, str)
    """
    found, seen = [], set()

    def add(e, what):
        e = sp.expand(e.replace(Clip, lambda a, limit: a))
        key = sp.srepr(e)
        if key not in seen and not e.is_number:
            seen.add(key)
            found.append((e, f"{what} (zero where {sp.sstr(e)} = 0)"))
    for name in STATES:
        where = f"in der({name})"
        for node in sp.preorder_traversal(rhs[name]):
            if isinstance(node, sp.Piecewise):
                for _, condition in node.args:
                    if condition not in (True, sp.true):
                        add(condition.lhs - condition.rhs, f"a change of branch {where}: {sp.sstr(condition)}")
            elif isinstance(node, Clip):
                argument, limit = node.args
                add(argument - limit, f"{sp.sstr(argument)} reaches its upper limit {sp.sstr(limit)} {where}")
                add(argument + limit, f"{sp.sstr(argument)} reaches its lower limit -{sp.sstr(limit)} {where}")
            elif isinstance(node, SignedSqrt):
                drop, laminar = node.args
                add(drop - laminar, f"an orifice's flow turns turbulent, pressure drop {sp.sstr(drop)} above "
                                    f"+{sp.sstr(laminar)}, {where}")
                add(drop + laminar, f"an orifice's flow turns turbulent, pressure drop {sp.sstr(drop)} below "
                                    f"-{sp.sstr(laminar)}, {where}")
            elif isinstance(node, (sp.Abs, sp.sign)):
                add(node.args[0], f"{sp.sstr(node.args[0])} changes sign {where}")
    return found


#: What a switch is measured in, by the quantities it compares, and the magnitude it is divided by so that
#: every event indicator is dimensionless (a pressure in MPa, a position in mm, a velocity in dm/s): the sign
#: and the zero crossing are the switch's own.
SWITCH_SCALES = ((("p_A", "p_B"), 1e6), (("x_v", "i_v"), 1e-3), (("v",), 0.1))


def switch_scale(expression) -> float:
    """The magnitude :data:`SWITCH_SCALES` gives a switch, from the quantities it compares.

    Returns
    -------
    float
    """
    names = {x.name for x in expression.free_symbols}
    for quantities, scale in SWITCH_SCALES:
        if names & set(quantities):
            return scale
    raise ValueError(f"no scale for the switch {expression}")


def dependencies(rhs: dict, outputs: dict) -> dict:
    """Which states and inputs each state derivative and each output depends on, by name.

    Returns
    -------
    dict
        ``"der(<state>)"`` or output name -> sorted tuple of state and input names.
    """
    knowns = {STATE[j]: j for j in STATES}
    knowns.update({REAL[u]: u for u in INPUTS})
    depends = {f"der({name})": rhs[name] for name in STATES}
    depends.update(outputs)
    return {name: tuple(sorted(knowns[x] for x in e.free_symbols if x in knowns)) for name, e in depends.items()}

