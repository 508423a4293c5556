"""Compiled kernels of the plant: right-hand side, Jacobian, outputs, integrator.

The equations are documented in :mod:`hydroservo.plant`.  Everything here is
compiled with numba; :func:`compile_ahead_of_time` turns the two entry points
(:func:`step_with_outputs`, :func:`outputs`) into a CPython extension module
that needs neither numba nor a compiler at run time.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .parameters import FRICTION_LUGRE, HYDRAULICS_TWO_CHAMBER, VALVE_SECOND_ORDER
from .plant import (END_OF_STROKE, INDEX, N_STATES, OK, PA, PB, STEP_UNDERFLOW, V, VV, XV, Y, Z,
                    _ARG, _F, _K0, _Y1)

_M, _K, _D_LOAD, _A, _BETA, _RHO, _VT, _CD, _W, _PS, _PT, _CL, _KV = (
    INDEX[n] for n in ("M", "k", "d", "A", "beta", "rho", "V_t", "C_d", "w", "p_s", "p_T", "c_L", "K_v"))
_OMEGA, _DAMP, _XMAX, _S0, _S1, _S2, _FC, _FS, _VS, _DPLAM = (
    INDEX[n] for n in ("omega_v", "D", "x_v_max", "sigma_0", "sigma_1", "sigma_2", "F_c", "F_s", "v_s", "dp_lam"))

# RODAS (Hairer & Wanner, Solving ODEs II, section VI.4; the coefficients of
# their code rodas.f): a 6-stage Rosenbrock method of order 4 with an
# embedded order-3 solution, L-stable and stiffly accurate.  Stage i solves
#   (I/(h gamma) - J) k_i = f(y + sum_j a_ij k_j) + sum_j c_ij k_j / h;
# the solution is the sixth stage's argument plus k_6, and k_6 is the error.
_GAMMA = 0.25
_A_ROS = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.544, 0.0, 0.0, 0.0, 0.0],
    [0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0],
    [3.314825187068521, 2.896124015972201, 0.9986419139977817, 0.0, 0.0],
    [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 0.0],
    [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 1.0],
])
_C_ROS = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [-5.6688, 0.0, 0.0, 0.0, 0.0],
    [-2.430093356833875, -0.2063599157091915, 0.0, 0.0, 0.0],
    [-0.1073529058151375, -9.594562251023355, -20.47028614809616, 0.0, 0.0],
    [7.496443313967647, -10.24680431464352, -33.99990352819905, 11.7089089320616, 0.0],
    [8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054],
])


@njit(cache=True)
def signed_sqrt(dp, dp_lam):
    """sign(dp)·sqrt(|dp|), laminar (C1 cubic in dp) for |dp| < dp_lam."""
    if dp_lam > 0.0 and abs(dp) < dp_lam:
        s = dp / dp_lam
        return math.sqrt(dp_lam) * (5.0 * s - s * s * s) * 0.25
    return math.copysign(math.sqrt(abs(dp)), dp)


@njit(cache=True)
def _clip(x, limit):
    return min(max(x, -limit), limit)


@njit(cache=True)
def spool_opening(s, i_v, p, valve):
    """Valve opening x_v [m] that enters the orifices."""
    if valve == VALVE_SECOND_ORDER:
        return _clip(s[XV], p[_XMAX])
    return _clip(p[_KV] * i_v, p[_XMAX])


@njit(cache=True)
def flows(s, x, p, hydraulics):
    """Valve flows (Q_A into chamber A, Q_B out of chamber B) [m³/s].

    In the load-pressure model both equal the load flow Q_L.
    """
    dp_lam = p[_DPLAM]
    if hydraulics == HYDRAULICS_TWO_CHAMBER:
        kq = p[_CD] * p[_W] * abs(x) * math.sqrt(2.0 / p[_RHO])
        if x >= 0.0:
            return (kq * signed_sqrt(p[_PS] - s[PA], dp_lam), kq * signed_sqrt(s[PB] - p[_PT], dp_lam))
        return (-kq * signed_sqrt(s[PA] - p[_PT], dp_lam), -kq * signed_sqrt(p[_PS] - s[PB], dp_lam))
    sign_x = 1.0 if x >= 0.0 else -1.0
    q_l = p[_CD] * p[_W] * x * signed_sqrt(p[_PS] - p[_PT] - sign_x * s[PA], dp_lam) / math.sqrt(p[_RHO])
    return q_l, q_l


@njit(cache=True)
def load_pressure(s, hydraulics):
    if hydraulics == HYDRAULICS_TWO_CHAMBER:
        return s[PA] - s[PB]
    return s[PA]


@njit(cache=True)
def friction(s, p, friction_model):
    """(friction force F_fric [N], bristle rate dz/dt [m/s])."""
    v = s[V]
    if friction_model == FRICTION_LUGRE:
        g = p[_FC] + (p[_FS] - p[_FC]) * math.exp(-(v / p[_VS]) ** 2)
        dz = v - p[_S0] * abs(v) * s[Z] / g
        return p[_S0] * s[Z] + p[_S1] * dz + p[_S2] * v, dz
    return p[_S2] * v, 0.0


@njit(cache=True)
def rhs(s, i_v, f_ext, p, friction_model, hydraulics, valve, out):
    """Time derivative of the state ``s`` into ``out`` (inputs held constant)."""
    x = spool_opening(s, i_v, p, valve)
    q_a, q_b = flows(s, x, p, hydraulics)
    f_fric, dz = friction(s, p, friction_model)
    p_l = load_pressure(s, hydraulics)
    v = s[V]
    out[Y] = v
    out[V] = (p[_A] * p_l - p[_K] * s[Y] - p[_D_LOAD] * v - f_fric + f_ext) / p[_M]
    if hydraulics == HYDRAULICS_TWO_CHAMBER:
        q_leak = p[_CL] * p_l
        v_a = 0.5 * p[_VT] + p[_A] * s[Y]
        v_b = 0.5 * p[_VT] - p[_A] * s[Y]
        out[PA] = p[_BETA] / v_a * (q_a - p[_A] * v - q_leak)
        out[PB] = p[_BETA] / v_b * (p[_A] * v + q_leak - q_b)
    else:
        out[PA] = 4.0 * p[_BETA] / p[_VT] * (q_a - p[_A] * v - p[_CL] * p_l)
        out[PB] = 0.0
    if valve == VALVE_SECOND_ORDER:
        w = p[_OMEGA]
        out[XV] = s[VV]
        out[VV] = w * w * (_clip(p[_KV] * i_v, p[_XMAX]) - s[XV]) - 2.0 * p[_DAMP] * w * s[VV]
    else:
        out[XV] = 0.0
        out[VV] = 0.0
    out[Z] = dz


@njit(cache=True)
def _signed_sqrt_slope(dp, dp_lam):
    """Derivative of :func:`signed_sqrt` with respect to dp."""
    if dp_lam > 0.0 and abs(dp) < dp_lam:
        s = dp / dp_lam
        return (5.0 - 3.0 * s * s) * 0.25 / math.sqrt(dp_lam)
    return 0.5 / math.sqrt(abs(dp)) if dp != 0.0 else math.inf


@njit(cache=True)
def jacobian(s, i_v, p, friction_model, hydraulics, valve, jac):
    """Analytic Jacobian d(rhs)/ds into ``jac`` (the tests check it against differences)."""
    jac[:, :] = 0.0
    m = p[_M]
    area = p[_A]
    v = s[V]
    # valve: the opening follows the spool state only inside the limits
    if valve == VALVE_SECOND_ORDER:
        w = p[_OMEGA]
        jac[XV, VV] = 1.0
        jac[VV, XV] = -w * w
        jac[VV, VV] = -2.0 * p[_DAMP] * w
        x = _clip(s[XV], p[_XMAX])
        dx_dxv = 1.0 if abs(s[XV]) < p[_XMAX] else 0.0
    else:
        x = _clip(p[_KV] * i_v, p[_XMAX])
        dx_dxv = 0.0
    # friction
    if friction_model == FRICTION_LUGRE:
        e = math.exp(-(v / p[_VS]) ** 2)
        g = p[_FC] + (p[_FS] - p[_FC]) * e
        dg = (p[_FS] - p[_FC]) * e * (-2.0 * v / (p[_VS] * p[_VS]))
        sgn = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
        ddz_dv = 1.0 - p[_S0] * s[Z] * (sgn * g - abs(v) * dg) / (g * g)
        ddz_dz = -p[_S0] * abs(v) / g
        jac[Z, V] = ddz_dv
        jac[Z, Z] = ddz_dz
        df_dv = p[_S1] * ddz_dv + p[_S2]
        df_dz = p[_S0] + p[_S1] * ddz_dz
    else:
        df_dv = p[_S2]
        df_dz = 0.0
    # mechanics
    jac[Y, V] = 1.0
    jac[V, Y] = -p[_K] / m
    jac[V, V] = -(p[_D_LOAD] + df_dv) / m
    jac[V, Z] = -df_dz / m
    jac[V, PA] = area / m
    dp_lam = p[_DPLAM]
    if hydraulics == HYDRAULICS_TWO_CHAMBER:
        jac[V, PB] = -area / m
        c = p[_CD] * p[_W] * math.sqrt(2.0 / p[_RHO])
        if x >= 0.0:
            ss_a = signed_sqrt(p[_PS] - s[PA], dp_lam)
            ss_b = signed_sqrt(s[PB] - p[_PT], dp_lam)
            dqa_dpa = -c * x * _signed_sqrt_slope(p[_PS] - s[PA], dp_lam)
            dqb_dpb = c * x * _signed_sqrt_slope(s[PB] - p[_PT], dp_lam)
        else:
            ss_a = signed_sqrt(s[PA] - p[_PT], dp_lam)
            ss_b = signed_sqrt(p[_PS] - s[PB], dp_lam)
            dqa_dpa = c * x * _signed_sqrt_slope(s[PA] - p[_PT], dp_lam)
            dqb_dpb = -c * x * _signed_sqrt_slope(p[_PS] - s[PB], dp_lam)
        q_a = c * x * ss_a
        q_b = c * x * ss_b
        p_l = s[PA] - s[PB]
        cl = p[_CL]
        beta = p[_BETA]
        v_a = 0.5 * p[_VT] + area * s[Y]
        v_b = 0.5 * p[_VT] - area * s[Y]
        dpa = beta / v_a * (q_a - area * v - cl * p_l)
        dpb = beta / v_b * (area * v + cl * p_l - q_b)
        jac[PA, Y] = -area / v_a * dpa
        jac[PA, V] = -beta * area / v_a
        jac[PA, PA] = beta / v_a * (dqa_dpa - cl)
        jac[PA, PB] = beta / v_a * cl
        jac[PA, XV] = beta / v_a * c * ss_a * dx_dxv
        jac[PB, Y] = area / v_b * dpb
        jac[PB, V] = beta * area / v_b
        jac[PB, PA] = beta / v_b * cl
        jac[PB, PB] = -beta / v_b * (cl + dqb_dpb)
        jac[PB, XV] = -beta / v_b * c * ss_b * dx_dxv
    else:
        sx = 1.0 if x >= 0.0 else -1.0
        c = p[_CD] * p[_W] / math.sqrt(p[_RHO])
        dp = p[_PS] - p[_PT] - sx * s[PA]
        k4 = 4.0 * p[_BETA] / p[_VT]
        jac[PA, V] = -k4 * area
        jac[PA, PA] = k4 * (-c * x * sx * _signed_sqrt_slope(dp, dp_lam) - p[_CL])
        jac[PA, XV] = k4 * c * signed_sqrt(dp, dp_lam) * dx_dxv


@njit(cache=True)
def outputs(s, i_v, p, friction_model, hydraulics, valve, out):
    """Measured and diagnostic signals (see :data:`OUTPUT_NAMES`) into ``out``."""
    x = spool_opening(s, i_v, p, valve)
    q_a, q_b = flows(s, x, p, hydraulics)
    f_fric, _ = friction(s, p, friction_model)
    p_l = load_pressure(s, hydraulics)
    out[0] = s[Y]
    out[1] = s[V]
    out[2] = p_l
    out[3] = x
    out[4] = s[VV] if valve == VALVE_SECOND_ORDER else 0.0
    if hydraulics == HYDRAULICS_TWO_CHAMBER:
        out[5] = s[PA]
        out[6] = s[PB]
    else:
        mean = 0.5 * (p[_PS] + p[_PT])
        out[5] = mean + 0.5 * p_l
        out[6] = mean - 0.5 * p_l
    out[7] = f_fric
    out[8] = q_a
    out[9] = q_b


@njit(cache=True)
def _lu_factor(a, piv):
    n = a.shape[0]
    for k in range(n):
        m = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                m = i
        piv[k] = m
        if big == 0.0:
            return False
        if m != k:
            for j in range(n):
                a[k, j], a[m, j] = a[m, j], a[k, j]
        for i in range(k + 1, n):
            a[i, k] /= a[k, k]
            f = a[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
    return True


@njit(cache=True)
def _lu_solve(lu, piv, b):
    n = lu.shape[0]
    for k in range(n):
        m = piv[k]
        if m != k:
            b[k], b[m] = b[m], b[k]
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= lu[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= lu[i, j] * b[j]
        b[i] = acc / lu[i, i]


@njit(cache=True)
def _error_norm(e, s_old, s_new, rtol, atol):
    acc = 0.0
    for j in range(e.shape[0]):
        w = atol[j] + rtol * max(abs(s_old[j]), abs(s_new[j]))
        acc += (e[j] / w) ** 2
    return math.sqrt(acc / e.shape[0])


@njit(cache=True)
def advance(s, duration, h, i_v, f_ext, p, friction_model, hydraulics, valve, rtol, atol,
            work, mats, piv):
    """Integrate ``s`` in place over ``duration`` seconds with inputs held.

    ``h`` is the first trial step (the previous call's proposal); ``work``,
    ``mats`` and ``piv`` come from :func:`new_work`.  Returns ``(status,
    h_next, accepted, rejected)``; on a status other than ``OK``, ``s``
    holds the last accepted state.
    """
    n = N_STATES
    k = work[_K0:_K0 + 6]
    f = work[_F]
    y1 = work[_Y1]
    arg = work[_ARG]
    jac = mats[0]
    mat = mats[1]
    # a chamber with less than 1 % of its mid-stroke volume left ends the run
    stroke = 0.99 * 0.5 * p[_VT] / p[_A]
    t = 0.0
    accepted = 0
    rejected = 0
    jac_current = False
    while duration - t > 1e-12 * duration:
        if h < 1e-14:
            return STEP_UNDERFLOW, h, accepted, rejected
        hs = h
        if t + hs > duration or duration - (t + hs) < 1e-3 * hs:
            hs = duration - t
        if not jac_current:
            jacobian(s, i_v, p, friction_model, hydraulics, valve, jac)
            jac_current = True
        inv_hg = 1.0 / (hs * _GAMMA)
        for i in range(n):
            for j in range(n):
                mat[i, j] = -jac[i, j]
            mat[i, i] += inv_hg
        if not _lu_factor(mat, piv):
            h = 0.25 * hs
            rejected += 1
            continue
        inv_h = 1.0 / hs
        for st in range(6):
            for i in range(n):
                acc = s[i]
                for j in range(st):
                    acc += _A_ROS[st, j] * k[j, i]
                arg[i] = acc
            rhs(arg, i_v, f_ext, p, friction_model, hydraulics, valve, f)
            for i in range(n):
                acc = f[i]
                for j in range(st):
                    acc += _C_ROS[st, j] * inv_h * k[j, i]
                k[st, i] = acc
            _lu_solve(mat, piv, k[st])
        finite = True
        for i in range(n):
            y1[i] = arg[i] + k[5, i]
            if not math.isfinite(y1[i]):
                finite = False
        enorm = _error_norm(k[5], s, y1, rtol, atol) if finite else math.inf
        if enorm <= 1.0:
            t += hs
            s[:] = y1
            accepted += 1
            jac_current = False
            if abs(s[Y]) >= stroke:
                return END_OF_STROKE, h, accepted, rejected
            fac = 6.0 if enorm == 0.0 else min(6.0, max(0.2, 0.9 * enorm ** -0.25))
            # a step shortened to land on the end of the interval keeps the
            # longer proposal, unless even the short step was too coarse
            h = min(h, hs * fac) if hs < h else hs * fac
        else:
            rejected += 1
            h = hs * (0.2 if not finite else max(0.2, 0.9 * enorm ** -0.25))
    return OK, h, accepted, rejected


@njit(cache=True)
def step_with_outputs(s, duration, h, i_v, f_ext, p, friction_model, hydraulics, valve, rtol, atol,
                      work, mats, piv, out):
    """:func:`advance`, then :func:`outputs` into ``out``: one call per communication step."""
    result = advance(s, duration, h, i_v, f_ext, p, friction_model, hydraulics, valve, rtol, atol, work, mats, piv)
    outputs(s, i_v, p, friction_model, hydraulics, valve, out)
    return result


#: Signatures of the entry points for ahead-of-time compilation.
AOT_SIGNATURES = {
    "step_with_outputs": "Tuple((i8, f8, i8, i8))(f8[::1], f8, f8, f8, f8, f8[::1], i8, i8, i8, f8, f8[::1], "
                         "f8[:, ::1], f8[:, :, ::1], i8[::1], f8[::1])",
    "outputs": "void(f8[::1], f8, f8[::1], i8, i8, i8, f8[::1])",
}
AOT_MODULE = "_plant_aot"


def compile_ahead_of_time(output_dir) -> None:
    """Compile the entry points into the extension module ``_plant_aot`` in ``output_dir``."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from numba.pycc import CC
        cc = CC(AOT_MODULE)
        cc.output_dir = str(output_dir)
        for name, signature in AOT_SIGNATURES.items():
            cc.export(name, signature)(globals()[name].py_func)
        cc.compile()
