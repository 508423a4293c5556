/*
 * Four instances at once, in the lanes of GCC's vectors (AVX2 where the machine has it): the core library's
 * batched step (hs_do_step_lanes), never an FMU's.  The Plant integrates in lanes (hs_rodas.h, plant_lanes.c),
 * and a controller evaluates its generated law in lanes (hs_law.h).
 *
 * Each lane's operations are the scalar code's, in its order: +, -, *, / and sqrt are correctly rounded in a
 * lane as in a scalar (and the core is compiled without contractions), a relation is a mask, and a branch a
 * blend of both sides with the lane's side taken.  A lane's results are then the scalar code's to the bit
 * (tests/test_lanes.py).
 *
 * Only a library of the core has lanes (HS_LIBRARY), only where GCC's vectors and its run-time choice of the
 * target are (x86-64, not Windows): elsewhere HS_VECTOR_LANES is 0 and every instance steps alone.
 */
#ifndef HS_LANES_H
#define HS_LANES_H

#include <math.h>

#if defined(HS_LIBRARY) && defined(__GNUC__) && defined(__x86_64__) && !defined(_WIN32)
#define HS_VECTOR_LANES 1
#else
#define HS_VECTOR_LANES 0
#endif

#if HS_VECTOR_LANES
#pragma GCC diagnostic ignored "-Wpsabi" /* vectors pass between functions of one target only */
#define HS_LANES 4
typedef double hs_v __attribute__((vector_size(32)));
typedef long long hs_m __attribute__((vector_size(32)));
#define HS_V_INLINE static inline __attribute__((always_inline))
/* the lanes' code is compiled for AVX2, and chosen where the machine has it (hs_lanes_have_avx2) */
#define HS_LANES_TARGET __attribute__((target("avx2")))
HS_V_INLINE int hs_lanes_have_avx2(void)
{
    static int have = -1;
    if (have < 0) have = __builtin_cpu_supports("avx2") ? 1 : 0;
    return have;
}
HS_V_INLINE hs_v hs_v_of(double x) { return (hs_v){x, x, x, x}; }
/* a where m is set, b elsewhere (m: a relation's lanes, all bits set or none) */
HS_V_INLINE hs_v hs_v_select(hs_m m, hs_v a, hs_v b) { return (hs_v)((m & (hs_m)a) | (~m & (hs_m)b)); }
HS_V_INLINE int hs_m_any(hs_m m) { return (m[0] | m[1] | m[2] | m[3]) != 0; }
HS_V_INLINE hs_v hs_v_fabs(hs_v x) { return (hs_v)((hs_m)x & ~(hs_m)hs_v_of(-0.0)); }
HS_V_INLINE hs_v hs_v_copysign(hs_v a, hs_v b)
{
    const hs_m sign = (hs_m)hs_v_of(-0.0);
    return (hs_v)(((hs_m)a & ~sign) | ((hs_m)b & sign));
}
HS_V_INLINE hs_v hs_v_sqrt(hs_v x)
{
    hs_v y;
    for (int l = 0; l < HS_LANES; l++) y[l] = sqrt(x[l]);
    return y;
}
#endif

#endif
