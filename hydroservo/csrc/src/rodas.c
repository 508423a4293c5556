/* RODAS4 with step-size control (see hs_rodas.h).

   The step is written once, for n states, and compiled twice: for any n, and for n = HS_RODAS_FAST_N (the
   Plant's seven states), where the LU decomposition, the solves and the stage sums unroll completely.
   The arithmetic is the same in the same order, so the results are the same to the bit.  benchmarks/breakdown.py builds with HS_PROFILE_PARTS, which keeps the LU functions
   apart (and generic) so that their share can be counted. */
#include <math.h>
#include <stddef.h>

#include "hs_rodas.h"

static const double GAMMA = 0.25;
static const double A_ROS[6][5] = {
    {0.0, 0.0, 0.0, 0.0, 0.0},
    {1.544, 0.0, 0.0, 0.0, 0.0},
    {0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0},
    {3.314825187068521, 2.896124015972201, 0.9986419139977817, 0.0, 0.0},
    {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 0.0},
    {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 1.0},
};
static const double C_ROS[6][5] = {
    {0.0, 0.0, 0.0, 0.0, 0.0},
    {-5.6688, 0.0, 0.0, 0.0, 0.0},
    {-2.430093356833875, -0.2063599157091915, 0.0, 0.0, 0.0},
    {-0.1073529058151375, -9.594562251023355, -20.47028614809616, 0.0, 0.0},
    {7.496443313967647, -10.24680431464352, -33.99990352819905, 11.7089089320616, 0.0},
    {8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054},
};

/* a loop over the states unrolled (completely for a constant n; the same operations in the same order) */
#define HS_UNROLL _Pragma("GCC unroll 8")

#ifdef HS_PROFILE_PARTS
#define HS_STEP_PART static __attribute__((noinline))
#else
#define HS_STEP_PART static inline __attribute__((always_inline))
#endif

/* The step-size factor after a step of error norm enorm (finite, > 0): 0.9 enorm^(-1/4) within [0.2, 6], the
   fourth root as two square roots (a tenth of pow's instructions; the factor is a heuristic, its last bits
   matter to no accuracy). */
static inline double growth(double enorm)
{
    const double fac = 0.9 / sqrt(sqrt(enorm));
    return fac < 0.2 ? 0.2 : (fac > 6.0 ? 6.0 : fac);
}

/* LU decomposition with partial pivoting, in place; 0 if singular. */
HS_STEP_PART int lu_factor(double *a, int32_t *piv, int n)
{
    HS_UNROLL
    for (int k = 0; k < n; k++) {
        int m = k;
        double big = fabs(a[k * n + k]);
        HS_UNROLL
        for (int i = k + 1; i < n; i++) {
            if (fabs(a[i * n + k]) > big) {
                big = fabs(a[i * n + k]);
                m = i;
            }
        }
        piv[k] = m;
        if (big == 0.0) return 0;
        if (m != k) {
            HS_UNROLL
            for (int j = 0; j < n; j++) {
                const double t = a[k * n + j];
                a[k * n + j] = a[m * n + j];
                a[m * n + j] = t;
            }
        }
        HS_UNROLL
        for (int i = k + 1; i < n; i++) {
            a[i * n + k] /= a[k * n + k];
            const double f = a[i * n + k];
            if (f != 0.0)
                HS_UNROLL
                for (int j = k + 1; j < n; j++) a[i * n + j] -= f * a[k * n + j];
        }
    }
    return 1;
}

HS_STEP_PART void lu_solve(const double *lu, const int32_t *piv, double *b, int n)
{
    HS_UNROLL
    for (int k = 0; k < n; k++) {
        const int m = piv[k];
        if (m != k) {
            const double t = b[k];
            b[k] = b[m];
            b[m] = t;
        }
    }
    HS_UNROLL
    for (int i = 0; i < n; i++) {
        double acc = b[i];
        HS_UNROLL
        for (int j = 0; j < i; j++) acc -= lu[i * n + j] * b[j];
        b[i] = acc;
    }
    HS_UNROLL
    for (int i = n - 1; i >= 0; i--) {
        double acc = b[i];
        HS_UNROLL
        for (int j = i + 1; j < n; j++) acc -= lu[i * n + j] * b[j];
        b[i] = acc / lu[i * n + i];
    }
}

HS_STEP_PART double error_norm(const double *e, const double *s_old, const double *s_new, double rtol,
                               const double *atol, int n, int32_t *worst)
{
    double acc = 0.0, largest = -1.0;
    HS_UNROLL
    for (int j = 0; j < n; j++) {
        const double a = fabs(s_old[j]), b = fabs(s_new[j]);  /* both finite here: fmax without its call */
        const double w = atol[j] + rtol * (a > b ? a : b);
        const double q = (e[j] / w) * (e[j] / w);
        acc += q;
        if (q > largest) {
            largest = q;
            *worst = j;
        }
    }
    return sqrt(acc / n);
}

static inline __attribute__((always_inline)) int advance(hs_rodas *w, double *s, double duration, const double *r,
                                                        hs_rhs_fn rhs, hs_jacobian_fn jacobian, double rtol,
                                                        const double *atol, int64_t budget, hs_domain_fn domain,
                                                        hs_accept_fn accept, const void *context, const int n)
{
    double t = 0.0;
    double h = w->h;
    int jac_current = 0;
    int64_t work = 0;
    /* the step-size proposal of an earlier call: finite and positive, or started anew */
    if (!(isfinite(h) && h > 0.0)) h = fmin(duration, 1e-4);
    while (duration - t > 1e-12 * duration) {
        /* error control failing: the step needed is below 1e-14 s while more than that remains to go (a short
           step that ends the interval is not a failure, whatever its size) */
        if (h < 1e-14 && duration - t > h) {
            w->h = h;
            return HS_RODAS_STEP_UNDERFLOW;
        }
        if (++work > budget) {
            w->h = h;
            return HS_RODAS_WORK_BUDGET;
        }
        double hs = h;
        if (t + hs > duration || duration - (t + hs) < 1e-3 * hs) hs = duration - t;
        if (!jac_current) {
            jacobian(s, r, w->jac);
            jac_current = 1;
        }
        const double inv_hg = 1.0 / (hs * GAMMA);
        HS_UNROLL
        for (int i = 0; i < n; i++) {
            HS_UNROLL
            for (int j = 0; j < n; j++) w->mat[i * n + j] = -w->jac[i * n + j];
            w->mat[i * n + i] += inv_hg;
        }
        if (!lu_factor(w->mat, w->piv, n)) {
            h = 0.25 * hs;
            w->rejected += 1;
            continue;
        }
        const double inv_h = 1.0 / hs;
        for (int st = 0; st < 6; st++) {
            HS_UNROLL
            for (int i = 0; i < n; i++) {
                double acc = s[i];
                HS_UNROLL
                for (int j = 0; j < st; j++) acc += A_ROS[st][j] * w->k[j][i];
                w->arg[i] = acc;
            }
            rhs(w->arg, r, w->f);
            double c[5] = {0.0};  /* C_ROS[st][j] / hs, as (C_ROS[st][j] * inv_h) * k was computed before: the same bits */
            HS_UNROLL
            for (int j = 0; j < st; j++) c[j] = C_ROS[st][j] * inv_h;
            HS_UNROLL
            for (int i = 0; i < n; i++) {
                double acc = w->f[i];
                HS_UNROLL
                for (int j = 0; j < st; j++) acc += c[j] * w->k[j][i];
                w->k[st][i] = acc;
            }
            lu_solve(w->mat, w->piv, w->k[st], n);
        }
        int finite = 1;
        int32_t worst = 0;
        HS_UNROLL
        for (int i = 0; i < n; i++) {
            w->y1[i] = w->arg[i] + w->k[5][i];
            if (finite && !isfinite(w->y1[i])) {
                finite = 0;
                worst = i;
            }
        }
        if (finite && domain != NULL) {
            const int outside = domain(w->y1, context);
            if (outside) {
                finite = 0;
                worst = outside - 1;
            }
        }
        const double enorm = finite ? error_norm(w->k[5], s, w->y1, rtol, atol, n, &worst) : HUGE_VAL;
        if (enorm <= 1.0) {
            t += hs;
            HS_UNROLL
            for (int i = 0; i < n; i++) s[i] = w->y1[i];
            w->accepted += 1;
            jac_current = 0;
            if (accept != NULL && accept(s, context)) {
                w->h = h;
                return HS_RODAS_STOPPED;
            }
            const double fac = enorm == 0.0 ? 6.0 : growth(enorm);
            /* a step shortened to land on the end of the interval keeps the longer proposal, unless even the
               short step was too coarse; a step below 1e-12 s (a tiny communication step, or the rounding a host
               leaves) leaves the proposal as it was, so that the next step does not start below the underflow */
            h = hs < h ? (hs < 1e-12 && fac >= 1.0 ? h : fmin(h, hs * fac)) : hs * fac;
        } else {
            w->rejected += 1;
            w->worst = worst;
            h = hs * (!finite ? 0.2 : growth(enorm));
        }
    }
    w->h = h;
    return HS_RODAS_OK;
}

int hs_rodas_advance(hs_rodas *w, double *s, double duration, const double *r, hs_rhs_fn rhs,
                     hs_jacobian_fn jacobian, double rtol, const double *atol, int64_t budget,
                     hs_domain_fn domain, hs_accept_fn accept, const void *context)
{
#define HS_RODAS_N(N) \
    case N: return advance(w, s, duration, r, rhs, jacobian, rtol, atol, budget, domain, accept, context, N)
    switch (w->n) {
    HS_RODAS_N(HS_RODAS_FAST_N);
    default: return advance(w, s, duration, r, rhs, jacobian, rtol, atol, budget, domain, accept, context, w->n);
    }
#undef HS_RODAS_N
}
