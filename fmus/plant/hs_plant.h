/*
 * The non-smooth primitives of the plant's equations (hydroservo/plant_model.py names
 * them; the generated plant_equations.c calls them) and the plant model's state.
 */
#ifndef HS_PLANT_H
#define HS_PLANT_H

#include <math.h>

/* the laminar region's cubic of hs_ssqrt and its slope, s = dp / dp_lam (SQRT: sqrt, or its lanes twin) */
#define HS_SSQRT_LAMINAR(s, dp_lam, SQRT) (SQRT(dp_lam) * (5.0 * (s) - (s) * (s) * (s)) * 0.25)
#define HS_SSQRT_SLOPE_LAMINAR(s, dp_lam, SQRT) ((5.0 - 3.0 * (s) * (s)) * 0.25 / SQRT(dp_lam))

/* sign(dp) sqrt(|dp|), laminar (a C1 cubic in dp) for |dp| < dp_lam */
static inline double hs_ssqrt(double dp, double dp_lam)
{
    if (dp_lam > 0.0 && fabs(dp) < dp_lam) {
        const double s = dp / dp_lam;
        return HS_SSQRT_LAMINAR(s, dp_lam, sqrt);
    }
    return copysign(sqrt(fabs(dp)), dp);
}

/* d hs_ssqrt / d dp; infinite at dp = 0 only without the laminar region */
static inline double hs_ssqrt_slope(double dp, double dp_lam)
{
    if (dp_lam > 0.0 && fabs(dp) < dp_lam) {
        const double s = dp / dp_lam;
        return HS_SSQRT_SLOPE_LAMINAR(s, dp_lam, sqrt);
    }
    return dp != 0.0 ? 0.5 / sqrt(fabs(dp)) : HUGE_VAL;
}

/* fmin(fmax(x, -limit), limit) for every x but NaN (which the inputs' checks refuse), without libm's calls */
static inline double hs_clip(double x, double limit)
{
    return x < -limit ? -limit : (x > limit ? limit : x);
}

/* d hs_clip / dx: 1 strictly inside the limits */
static inline double hs_clip_slope(double x, double limit)
{
    return fabs(x) < limit ? 1.0 : 0.0;
}

/* the free air's polytropic expansion ((p_atm - p_vap) / (p + p_atm - p_vap))^(1/n) where some air is undissolved,
   0 where it is all dissolved (model.FreeAirExpansion), as (1 + q p)^m = exp(m log(1 + q p)) with the generated
   code's constants q = 1 / (p_atm - p_vap) and m = -1/n: the exp and log only where they count, no division */
static inline double hs_free_air_expansion(double p, double p_atm, double p_crit, double q, double m)
{
    if (!(p <= 0.0 || p + p_atm < p_crit))
        return 0.0;
    return exp(m * log(1.0 + q * p));
}

/* exp(x) by its Taylor polynomial of degree 8 in Horner's form, q holding 1/8! on entry and the value on exit: a
   double's, or 4 lanes' (the same operations) */
#define HS_EXP_TAYLOR(q, x)            \
    do {                               \
        (q) = (q) * (x) + 1.0 / 5040.0; \
        (q) = (q) * (x) + 1.0 / 720.0; \
        (q) = (q) * (x) + 1.0 / 120.0; \
        (q) = (q) * (x) + 1.0 / 24.0;  \
        (q) = (q) * (x) + 1.0 / 6.0;   \
        (q) = (q) * (x) + 0.5;         \
        (q) = (q) * (x) + 1.0;         \
        (q) = (q) * (x) + 1.0;         \
    } while (0)

/* exp(x) within an ulp (at most 0.53 of one, libm's is 0.51), without libm's call where that is cheaper:
   - |x| <= 2^-5: the oil's exp(-p/beta) at every pressure of a run (p/beta < 2^-5 up to 40 MPa at the nominal
     beta), by its Taylor polynomial of degree 8 (remainder below 1e-19) in Horner's form, a third of the call's
     instructions and no call: the right-hand side keeps its values in registers across it;
   - x < -746, where exp(x) rounds to +0 and libm reaches it through its error handling (errno, the underflow
     flag: three calls): +0, to the bit.  LuGre's Stribeck curve exp(-(v/v_s)^2) is there whenever
     |v| > 27 v_s, most steps of a tracking run.
   libm's exp elsewhere. */
static inline double hs_exp(double x)
{
    if (fabs(x) <= 0x1p-5) {
        double q = 1.0 / 40320.0;
        HS_EXP_TAYLOR(q, x);
        return q;
    }
    return x < -746.0 ? 0.0 : exp(x);
}

static inline double hs_sign(double x)
{
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}

/* -- the same for 4 plants at once (plant_lanes.c): each lane computes what the scalar function computes, every
   branch evaluated and the lane's taken; libm's exp and log lane by lane where a lane needs them ----------- */
#include "hs_rodas.h"
#if HS_VECTOR_LANES
HS_V_INLINE hs_v hs_v_ssqrt(hs_v dp, hs_v dp_lam)
{
    const hs_v s = dp / dp_lam;
    const hs_v laminar = HS_SSQRT_LAMINAR(s, dp_lam, hs_v_sqrt);
    return hs_v_select((dp_lam > 0.0) & (hs_v_fabs(dp) < dp_lam), laminar, hs_v_copysign(hs_v_sqrt(hs_v_fabs(dp)), dp));
}

HS_V_INLINE hs_v hs_v_ssqrt_slope(hs_v dp, hs_v dp_lam)
{
    const hs_v s = dp / dp_lam;
    const hs_v laminar = HS_SSQRT_SLOPE_LAMINAR(s, dp_lam, hs_v_sqrt);
    const hs_v turbulent = hs_v_select(dp != 0.0, 0.5 / hs_v_sqrt(hs_v_fabs(dp)), hs_v_of(HUGE_VAL));
    return hs_v_select((dp_lam > 0.0) & (hs_v_fabs(dp) < dp_lam), laminar, turbulent);
}

HS_V_INLINE hs_v hs_v_clip(hs_v x, hs_v limit)
{
    return hs_v_select(x < -limit, -limit, hs_v_select(x > limit, limit, x));
}

HS_V_INLINE hs_v hs_v_clip_slope(hs_v x, hs_v limit)
{
    return hs_v_select(hs_v_fabs(x) < limit, hs_v_of(1.0), hs_v_of(0.0));
}

HS_V_INLINE hs_v hs_v_free_air_expansion(hs_v p, hs_v p_atm, hs_v p_crit, hs_v q, hs_v m)
{
    const hs_m some = (p <= 0.0) | (p + p_atm < p_crit);
    hs_v out = hs_v_of(0.0);
    if (hs_m_any(some))  /* the exp and log of the lanes where some air is undissolved, each its own */
        for (int l = 0; l < HS_LANES; l++)
            if (some[l]) out[l] = hs_free_air_expansion(p[l], p_atm[l], p_crit[l], q[l], m[l]);
    return out;
}

HS_V_INLINE hs_v hs_v_exp(hs_v x)
{
    const hs_m small = hs_v_fabs(x) <= 0x1p-5, under = x < -746.0, other = ~(small | under);
    hs_v q = hs_v_of(1.0 / 40320.0);
    HS_EXP_TAYLOR(q, x);
    hs_v out = hs_v_select(small, q, hs_v_of(0.0));
    if (hs_m_any(other))  /* libm's, in the lanes that need it alone */
        for (int l = 0; l < HS_LANES; l++)
            if (other[l]) out[l] = hs_exp(x[l]);
    return out;
}

HS_V_INLINE hs_v hs_v_sign(hs_v x)
{
    return hs_v_select(x > 0.0, hs_v_of(1.0), hs_v_select(x < 0.0, hs_v_of(-1.0), hs_v_of(0.0)));
}
#endif

#endif
