/*
 * RODAS (Hairer & Wanner, Solving ODEs II, section VI.4; the coefficients of their code
 * rodas.f): a 6-stage, L-stable, stiffly accurate Rosenbrock method of order 4 with an
 * embedded order-3 error estimate, with an analytic Jacobian and step-size control.
 *
 * Linearly implicit: one LU decomposition and six right-hand sides per step, no Newton
 * iterations.  One-step: the step-size proposal carries over from one call to the next,
 * and nothing needs restarting where the inputs jump between communication steps.
 */
#ifndef HS_RODAS_H
#define HS_RODAS_H

#include <stdint.h>

/* the step size below which error control has failed (a step needed shorter than this is an error) */
#define HS_RODAS_H_MIN 1e-14
/* a communication step shorter than this leaves the state as it is (subnormal steps included) */
#define HS_RODAS_NEGLIGIBLE 1e-250

#define HS_RODAS_MAX_N 8

enum { HS_RODAS_OK = 0, HS_RODAS_STEP_UNDERFLOW = 1, HS_RODAS_STOPPED = 2, HS_RODAS_WORK_BUDGET = 3 };

/* ds = f(s): r holds the model's variables (its inputs among them), k its constants (what depends on its
   parameters alone, computed once by the model) */
typedef void (*hs_rhs_fn)(const double *s, const double *r, const double *k, double *ds);
/* the Jacobian and the right-hand side at one state, what they share computed once */
typedef void (*hs_jacobian_and_rhs_fn)(const double *s, const double *r, const double *k, double *jac, double *ds);
/* after each accepted step: nonzero stops the integration (HS_RODAS_STOPPED) */
typedef int (*hs_accept_fn)(const double *s, const void *context);
/* the model's domain: 0 if s is inside it, else 1 + the index of a state outside it.  A step that
   ends outside the domain is rejected and retried shorter, like CVODE's inequality constraints
   (CVodeSetConstraints), so that a state the exact solution cannot reach is never accepted. */
typedef int (*hs_domain_fn)(const double *s, const void *context);

typedef struct {
    double h;                 /* step-size proposal for the next call */
    int64_t accepted, rejected;
    int32_t worst;            /* the state with the largest weighted error of the last rejected step, or
                                 the state that left the domain */
    int32_t n;
    double k[6][HS_RODAS_MAX_N], f[HS_RODAS_MAX_N], y1[HS_RODAS_MAX_N], arg[HS_RODAS_MAX_N];
    double f0[HS_RODAS_MAX_N];         /* the right-hand side at the step's start, beside its Jacobian */
    double jac[HS_RODAS_MAX_N * HS_RODAS_MAX_N], mat[HS_RODAS_MAX_N * HS_RODAS_MAX_N];
    double inv_pivot[HS_RODAS_MAX_N];  /* the decomposition's pivots, as reciprocals */
    int32_t gather[HS_RODAS_MAX_N];    /* the state of each row of the decomposition (its order and exchanges) */
} hs_rodas;

/* Integrate s (n states) in place over duration with r and k held; at most budget steps (accepted and
   rejected).  On a status other than HS_RODAS_OK, s holds the last accepted state.

   order and n_lead give the Jacobian's structure: the derivatives of states order[0], ..., order[n_lead - 1]
   depend on no other state (n_lead = 0, order = 0, ..., n - 1: no structure, a dense decomposition).

   The step is written once, here, and compiled by its user for its own n, n_lead and order: given as
   constants (the Plant's), the decomposition, the solves and the stage sums unroll completely.  Built with
   HS_PROFILE_PARTS (benchmarks/breakdown.py), the decomposition, the solves and the error norm are kept apart
   as functions, so that their share can be counted. */
#include <math.h>
#include <stddef.h>

/* a loop over the states unrolled (completely for a constant n; the same operations in the same order) */
#define HS_UNROLL _Pragma("GCC unroll 8")

#ifdef HS_PROFILE_PARTS
#define HS_RODAS_PART static __attribute__((noinline))
#else
#define HS_RODAS_PART static inline __attribute__((always_inline))
#endif

static const double HS_RODAS_GAMMA = 0.25;
static const double HS_RODAS_A[6][5] = {
    {0.0, 0.0, 0.0, 0.0, 0.0},
    {1.544, 0.0, 0.0, 0.0, 0.0},
    {0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0},
    {3.314825187068521, 2.896124015972201, 0.9986419139977817, 0.0, 0.0},
    {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 0.0},
    {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895, 1.0},
};
static const double HS_RODAS_C[6][5] = {
    {0.0, 0.0, 0.0, 0.0, 0.0},
    {-5.6688, 0.0, 0.0, 0.0, 0.0},
    {-2.430093356833875, -0.2063599157091915, 0.0, 0.0, 0.0},
    {-0.1073529058151375, -9.594562251023355, -20.47028614809616, 0.0, 0.0},
    {7.496443313967647, -10.24680431464352, -33.99990352819905, 11.7089089320616, 0.0},
    {8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054},
};

/* The step-size factor after a step of error norm enorm (finite, > 0): 0.9 enorm^(-1/4) within [0.2, 6], the
   fourth root as two square roots (a tenth of pow's instructions; the factor is a heuristic, its last bits
   matter to no accuracy). */
static inline double hs_rodas_growth(double enorm)
{
    const double fac = 0.9 / sqrt(sqrt(enorm));
    return fac < 0.2 ? 0.2 : (fac > 6.0 ? 6.0 : fac);
}

/* The iteration matrix M = I/(h gamma) - J in the solve's order, M'[p][q] = M[order[p]][order[q]], decomposed
   in w->mat; 0 if singular.

   In that order M' is block lower triangular, [[M_LL, 0], [M_RL, M_RR]], M_LL of the n_lead leading states
   (their derivatives depend on no other state).  Each diagonal block is decomposed with partial pivoting
   within it; M_RL is kept, its rows exchanged with M_RR's, for the solves.  M is singular exactly when a
   block is, so nothing is lost by pivoting within blocks.  What is gained: no work on M_LR's zeros, and the
   leading block's structure kept (a pivot from the chambers' rows, larger by their units alone, would fill it).
   Each block's pivots are kept as reciprocals, and the rows' exchanges composed with the order into one
   gather for the solves. */
HS_RODAS_PART int hs_rodas_lu_factor(hs_rodas *w, const int n, const int n_lead, const int32_t *order)
{
    double *a = w->mat;
    int32_t row[HS_RODAS_MAX_N];
    HS_UNROLL
    for (int p = 0; p < n; p++) row[p] = p;
    HS_UNROLL
    for (int k = 0; k < n; k++) {
        const int hi = k < n_lead ? n_lead : n;  /* the end of k's block */
        int m = k;
        double big = fabs(a[k * n + k]);
        HS_UNROLL
        for (int i = k + 1; i < hi; i++) {
            if (fabs(a[i * n + k]) > big) {
                big = fabs(a[i * n + k]);
                m = i;
            }
        }
        if (big == 0.0) return 0;
        if (m != k) {
            /* the whole rows within [0, hi): the leading block's rows vanish beyond it, the others carry M_RL */
            HS_UNROLL
            for (int j = 0; j < hi; j++) {
                const double t = a[k * n + j];
                a[k * n + j] = a[m * n + j];
                a[m * n + j] = t;
            }
            const int32_t t = row[k];
            row[k] = row[m];
            row[m] = t;
        }
        const double inv = 1.0 / a[k * n + k];
        w->inv_pivot[k] = inv;
        HS_UNROLL
        for (int i = k + 1; i < hi; i++) {
            const double f = a[i * n + k] * inv;
            a[i * n + k] = f;
            if (f != 0.0)
                HS_UNROLL
                for (int j = k + 1; j < hi; j++) a[i * n + j] -= f * a[k * n + j];
        }
    }
    HS_UNROLL
    for (int p = 0; p < n; p++) w->gather[p] = order[row[p]];
    return 1;
}

/* The solves of x (in the solve's order, a T each: a double, or 4 lanes) with the decomposition lu and its
   reciprocal pivots: the leading block forward with L's unit diagonal and back with U; then the rest, forward
   (the columns before n_lead holding M_RL, the coupling to the solved x_L) and back.  One text for the scalar
   integrator and its lanes, so that their operations are the same. */
#define HS_RODAS_SOLVES(T, x, lu, inv_pivot, n, n_lead)                              \
    do {                                                                           \
        HS_UNROLL                                                                  \
        for (int i = 0; i < (n_lead); i++) {                                       \
            T acc = (x)[i];                                                        \
            HS_UNROLL                                                              \
            for (int j = 0; j < i; j++) acc -= (lu)[i * (n) + j] * (x)[j];         \
            (x)[i] = acc;                                                          \
        }                                                                          \
        HS_UNROLL                                                                  \
        for (int i = (n_lead) - 1; i >= 0; i--) {                                  \
            T acc = (x)[i];                                                        \
            HS_UNROLL                                                              \
            for (int j = i + 1; j < (n_lead); j++) acc -= (lu)[i * (n) + j] * (x)[j]; \
            (x)[i] = acc * (inv_pivot)[i];                                         \
        }                                                                          \
        HS_UNROLL                                                                  \
        for (int i = (n_lead); i < (n); i++) {                                     \
            T acc = (x)[i];                                                        \
            HS_UNROLL                                                              \
            for (int j = 0; j < i; j++) acc -= (lu)[i * (n) + j] * (x)[j];         \
            (x)[i] = acc;                                                          \
        }                                                                          \
        HS_UNROLL                                                                  \
        for (int i = (n) - 1; i >= (n_lead); i--) {                                \
            T acc = (x)[i];                                                        \
            HS_UNROLL                                                              \
            for (int j = i + 1; j < (n); j++) acc -= (lu)[i * (n) + j] * (x)[j];   \
            (x)[i] = acc * (inv_pivot)[i];                                         \
        }                                                                          \
    } while (0)

/* b = M^-1 b, b in the states' order: gathered into the solve's order with the rows' exchanges, the leading
   block solved, its coupling M_RL x_L taken from the rest, the rest solved, scattered back by the order */
HS_RODAS_PART void hs_rodas_lu_solve(const hs_rodas *w, double *b, const int n, const int n_lead,
                                     const int32_t *order)
{
    const double *lu = w->mat;
    double x[HS_RODAS_MAX_N];
    HS_UNROLL
    for (int p = 0; p < n; p++) x[p] = b[w->gather[p]];
    HS_RODAS_SOLVES(double, x, lu, w->inv_pivot, n, n_lead);
    HS_UNROLL
    for (int p = 0; p < n; p++) b[order[p]] = x[p];
}

HS_RODAS_PART double hs_rodas_error_norm(const double *e, const double *s_old, const double *s_new, double rtol,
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

static inline __attribute__((always_inline)) int hs_rodas_advance(
    hs_rodas *w, double *s, double duration, const double *r, const double *k, hs_rhs_fn rhs,
    hs_jacobian_and_rhs_fn jacobian_and_rhs,
    double rtol,
    const double *atol, int64_t budget, hs_domain_fn domain, hs_accept_fn accept, const void *context, const int n,
    const int n_lead, const int32_t *order)
{
    double t = 0.0;
    double h = w->h;
    /* a step so short that 1/(h gamma) would overflow moves no state by a bit (|f| h < 1e-230 of any state's
       scale): the state stays as it is, exactly what the integration would give */
    if (duration < HS_RODAS_NEGLIGIBLE) return HS_RODAS_OK;
    int jac_current = 0;
    int64_t work = 0;
    /* the step-size proposal of an earlier call: finite and positive, or started anew */
    if (!(isfinite(h) && h > 0.0)) h = fmin(duration, 1e-4);
    while (duration - t > 1e-12 * duration) {
        /* error control failing: the step needed is below 1e-14 s while more than that remains to go (a short
           step that ends the interval is not a failure, whatever its size) */
        if (h < HS_RODAS_H_MIN && duration - t > h) {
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
            /* the first stage's right-hand side is at s too: it stays good while the step is retried from s */
            jacobian_and_rhs(s, r, k, w->jac, w->f0);
            jac_current = 1;
        }
        const double inv_hg = 1.0 / (hs * HS_RODAS_GAMMA);
        HS_UNROLL
        for (int i = 0; i < n; i++) {
            HS_UNROLL
            for (int j = 0; j < n; j++) w->mat[i * n + j] = -w->jac[order[i] * n + order[j]];
            w->mat[i * n + i] += inv_hg;
        }
        if (!hs_rodas_lu_factor(w, n, n_lead, order)) {
            h = 0.25 * hs;
            w->rejected += 1;
            continue;
        }
        const double inv_h = 1.0 / hs;
        for (int st = 0; st < 6; st++) {
            const double *f = w->f;
            if (st == 0) {
                f = w->f0;  /* at s itself: computed beside the Jacobian */
            } else if (st == 5) {
                /* the last stage's a_6j are the fifth's and a_65 = 1: its argument is the fifth's, summed in the
                   same order, plus k5 (1.0 * k5 is k5), so this is that sum to the bit, four terms shorter */
                HS_UNROLL
                for (int i = 0; i < n; i++) w->arg[i] += w->k[4][i];
            } else {
                HS_UNROLL
                for (int i = 0; i < n; i++) {
                    double acc = s[i];
                    HS_UNROLL
                    for (int j = 0; j < st; j++) acc += HS_RODAS_A[st][j] * w->k[j][i];
                    w->arg[i] = acc;
                }
            }
            if (st > 0) rhs(w->arg, r, k, w->f);
            double c[5] = {0.0};  /* HS_RODAS_C[st][j] / hs, as (HS_RODAS_C[st][j] * inv_h) * k was computed before: the same bits */
            HS_UNROLL
            for (int j = 0; j < st; j++) c[j] = HS_RODAS_C[st][j] * inv_h;
            HS_UNROLL
            for (int i = 0; i < n; i++) {
                double acc = f[i];
                HS_UNROLL
                for (int j = 0; j < st; j++) acc += c[j] * w->k[j][i];
                w->k[st][i] = acc;
            }
            hs_rodas_lu_solve(w, w->k[st], n, n_lead, order);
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
        const double enorm = finite ? hs_rodas_error_norm(w->k[5], s, w->y1, rtol, atol, n, &worst) : HUGE_VAL;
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
            const double fac = enorm == 0.0 ? 6.0 : hs_rodas_growth(enorm);
            /* a step shortened to land on the end of the interval keeps the longer proposal, unless even the
               short step was too coarse; a step below 1e-12 s (a tiny communication step, or the rounding a host
               leaves) leaves the proposal as it was, so that the next step does not start below the underflow */
            h = hs < h ? (hs < 1e-12 && fac >= 1.0 ? h : fmin(h, hs * fac)) : hs * fac;
        } else {
            w->rejected += 1;
            w->worst = worst;
            h = hs * (!finite ? 0.2 : hs_rodas_growth(enorm));
        }
    }
    w->h = h;
    return HS_RODAS_OK;
}

/* -- four instances at once ----------------------------------------------------------------------------

   An interval of 4 instances of one model at once, in the lanes of hs_lanes.h.  Each lane's operations are
   hs_rodas_advance's, in its order, so that a lane's results are the scalar integrator's to the bit.

   Each lane keeps its own time, proposal, work and decisions (hs_rodas_lanes_advance): the lanes attempt their
   steps together, each of its own length, and a lane that has reached the end of its interval idles while the
   others go on. */
#include "hs_lanes.h"

#if HS_VECTOR_LANES
typedef void (*hs_lanes_rhs_fn)(const hs_v *s, const hs_v *r, const hs_v *k, hs_v *ds);
typedef void (*hs_lanes_jacobian_and_rhs_fn)(const hs_v *s, const hs_v *r, const hs_v *k, hs_v *jac, hs_v *ds);

/* One attempted step of each lane, of hs[l] from x0 (the lanes' states), as hs_rodas_advance's body takes it:
   the Jacobian and the first right-hand side at x0, the iteration matrix decomposed (each lane pivoting as it
   would alone), the six stages.  Out: each lane's end state y1 and error estimate e (the last stage); returns
   the lanes whose matrix is singular (their y1 and e are not to be read). */
static inline __attribute__((always_inline)) int hs_rodas_lanes_attempt(
    const hs_v *x0, hs_v hs, const hs_v *r, const hs_v *k, hs_lanes_rhs_fn rhs,
    hs_lanes_jacobian_and_rhs_fn jacobian_and_rhs, hs_v *y1, hs_v *e, const int n, const int n_lead,
    const int32_t *order)
{
    int singular = 0;
    hs_v jac[HS_RODAS_MAX_N * HS_RODAS_MAX_N], f0[HS_RODAS_MAX_N], f[HS_RODAS_MAX_N];
    hs_v mat[HS_RODAS_MAX_N * HS_RODAS_MAX_N], inv_pivot[HS_RODAS_MAX_N], kk[6][HS_RODAS_MAX_N];
    hs_v arg[HS_RODAS_MAX_N];
    jacobian_and_rhs(x0, r, k, jac, f0);
    const hs_v inv_hg = 1.0 / (hs * HS_RODAS_GAMMA);
    HS_UNROLL
    for (int i = 0; i < n; i++) {
        HS_UNROLL
        for (int j = 0; j < n; j++) mat[i * n + j] = -jac[order[i] * n + order[j]];
        mat[i * n + i] += inv_hg;
    }
    /* the decomposition, hs_rodas_lu_factor's, each lane pivoting as it would alone (its rows exchanged where the
       others' are kept); a lane whose matrix is singular is said so (its step then as the scalar's) */
    int32_t row[HS_LANES][HS_RODAS_MAX_N], gather[HS_LANES][HS_RODAS_MAX_N];
    for (int l = 0; l < HS_LANES; l++)
        for (int p = 0; p < n; p++) row[l][p] = p;
    HS_UNROLL
    for (int kc = 0; kc < n; kc++) {
        const int hi = kc < n_lead ? n_lead : n;
        /* each lane's pivot, hs_rodas_lu_factor's rule (the first of the largest magnitudes), in lanes */
        hs_v big = hs_v_fabs(mat[kc * n + kc]), at = hs_v_of((double)kc);
        HS_UNROLL
        for (int i = kc + 1; i < hi; i++) {
            const hs_v a = hs_v_fabs(mat[i * n + kc]);
            const hs_m larger = a > big;
            big = hs_v_select(larger, a, big);
            at = hs_v_select(larger, hs_v_of((double)i), at);
        }
        int pivot[HS_LANES];
        for (int l = 0; l < HS_LANES; l++) {
            pivot[l] = (int)at[l];
            if (big[l] == 0.0) singular |= 1 << l;
        }
        for (int i = kc + 1; i < hi; i++) {
            hs_m swap = {0, 0, 0, 0};
            int any = 0;
            for (int l = 0; l < HS_LANES; l++) {
                if (pivot[l] != i) continue;
                swap[l] = -1, any = 1;
                const int32_t t = row[l][kc];
                row[l][kc] = row[l][i];
                row[l][i] = t;
            }
            if (!any) continue;
            HS_UNROLL
            for (int j = 0; j < hi; j++) {
                const hs_v a = mat[kc * n + j], b = mat[i * n + j];
                mat[kc * n + j] = hs_v_select(swap, b, a);
                mat[i * n + j] = hs_v_select(swap, a, b);
            }
        }
        const hs_v inv = 1.0 / mat[kc * n + kc];
        inv_pivot[kc] = inv;
        HS_UNROLL
        for (int i = kc + 1; i < hi; i++) {
            const hs_v fi = mat[i * n + kc] * inv;
            mat[i * n + kc] = fi;
            const hs_m zero = fi == 0.0;  /* the scalar skips the row where f = 0: so does the lane */
            HS_UNROLL
            for (int j = kc + 1; j < hi; j++)
                mat[i * n + j] = hs_v_select(zero, mat[i * n + j], mat[i * n + j] - fi * mat[kc * n + j]);
        }
    }
    int alike = 1;  /* every lane's rows in one order (most steps): the solves gather them at once */
    for (int l = 0; l < HS_LANES; l++)
        for (int p = 0; p < n; p++) {
            gather[l][p] = order[row[l][p]];
            alike &= gather[l][p] == gather[0][p];
        }
    const hs_v inv_h = 1.0 / hs;
    for (int st = 0; st < 6; st++) {
        const hs_v *fs = f;
        if (st == 0) {
            fs = f0;
        } else if (st == 5) {
            HS_UNROLL
            for (int i = 0; i < n; i++) arg[i] += kk[4][i];
        } else {
            HS_UNROLL
            for (int i = 0; i < n; i++) {
                hs_v acc = x0[i];
                HS_UNROLL
                for (int j = 0; j < st; j++) acc += HS_RODAS_A[st][j] * kk[j][i];
                arg[i] = acc;
            }
        }
        if (st > 0) rhs(arg, r, k, f);
        hs_v c[5];
        HS_UNROLL
        for (int j = 0; j < st; j++) c[j] = HS_RODAS_C[st][j] * inv_h;
        HS_UNROLL
        for (int i = 0; i < n; i++) {
            hs_v acc = fs[i];
            HS_UNROLL
            for (int j = 0; j < st; j++) acc += c[j] * kk[j][i];
            kk[st][i] = acc;
        }
        /* the solves, hs_rodas_lu_solve's */
        hs_v x[HS_RODAS_MAX_N];
        if (alike) {
            HS_UNROLL
            for (int p = 0; p < n; p++) x[p] = kk[st][gather[0][p]];
        } else {
            for (int l = 0; l < HS_LANES; l++)
                for (int p = 0; p < n; p++) x[p][l] = kk[st][gather[l][p]][l];
        }
        HS_RODAS_SOLVES(hs_v, x, mat, inv_pivot, n, n_lead);
        HS_UNROLL
        for (int p = 0; p < n; p++) kk[st][order[p]] = x[p];
    }
    HS_UNROLL
    for (int i = 0; i < n; i++) {
        y1[i] = arg[i] + kk[5][i];
        e[i] = kk[5][i];
    }
    return singular;
}

/* hs_rodas_advance for the lanes of `take` (bit l: lane l) at once: each lane integrates s[l] (n states, w[l]
   its integrator, rtol[l] and atol[l] its tolerances, context[l] its domain's and acceptance's) over
   duration, its variables r and constants k in lanes, within budget steps; status[l] is what hs_rodas_advance
   returns, and s[l] and w[l] are as it leaves them (but for the workspace arrays of w[l], which it writes
   before it reads them).  Each lane keeps its own time, proposal and work: a lane attempts a step while
   others do, the lanes that have finished idle, and a lane's decisions are the scalar loop's, in its order. */
static inline __attribute__((always_inline)) void hs_rodas_lanes_advance(
    hs_rodas *const *w, double *const *s, int take, double duration, const hs_v *r, const hs_v *k,
    hs_lanes_rhs_fn rhs, hs_lanes_jacobian_and_rhs_fn jacobian_and_rhs, const double *rtol,
    const double *const *atol, int64_t budget, hs_domain_fn domain, hs_accept_fn accept,
    const void *const *context, int *status, const int n, const int n_lead, const int32_t *order)
{
    double t[HS_LANES] = {0.0}, h[HS_LANES] = {0.0}, hs[HS_LANES] = {0.0};
    int64_t work[HS_LANES] = {0};
    int active = 0;
    for (int l = 0; l < HS_LANES; l++) {
        if (!(take >> l & 1)) continue;
        status[l] = HS_RODAS_OK;
        if (duration < HS_RODAS_NEGLIGIBLE) continue;  /* the state as it is, the proposal too */
        h[l] = w[l]->h;
        if (!(isfinite(h[l]) && h[l] > 0.0)) h[l] = fmin(duration, 1e-4);
        active |= 1 << l;
    }
    while (active) {
        int attempt = 0;
        for (int l = 0; l < HS_LANES; l++) {
            if (!(active >> l & 1)) continue;
            int ended = -1;
            if (!(duration - t[l] > 1e-12 * duration)) ended = HS_RODAS_OK;
            else if (h[l] < HS_RODAS_H_MIN && duration - t[l] > h[l]) ended = HS_RODAS_STEP_UNDERFLOW;
            else if (++work[l] > budget) ended = HS_RODAS_WORK_BUDGET;
            if (ended >= 0) {
                w[l]->h = h[l];
                status[l] = ended;
                active &= ~(1 << l);
                continue;
            }
            hs[l] = h[l];
            if (t[l] + hs[l] > duration || duration - (t[l] + hs[l]) < 1e-3 * hs[l]) hs[l] = duration - t[l];
            attempt |= 1 << l;
        }
        if (!attempt) break;
        /* a lane that attempts nothing lends the step an attempting lane's state and step: its results unread */
        int lend = 0;
        while (!(attempt >> lend & 1)) lend++;
        hs_v x0[HS_RODAS_MAX_N], y1[HS_RODAS_MAX_N], e[HS_RODAS_MAX_N], step;
        for (int l = 0; l < HS_LANES; l++) {
            const int from = attempt >> l & 1 ? l : lend;
            step[l] = hs[from];
            for (int i = 0; i < n; i++) x0[i][l] = s[from][i];
        }
        const int singular = hs_rodas_lanes_attempt(x0, step, r, k, rhs, jacobian_and_rhs, y1, e, n, n_lead, order);
        for (int l = 0; l < HS_LANES; l++) {
            if (!(attempt >> l & 1)) continue;
            hs_rodas *wl = w[l];
            if (singular >> l & 1) {
                h[l] = 0.25 * hs[l];
                wl->rejected += 1;
                continue;
            }
            double ly1[HS_RODAS_MAX_N], error[HS_RODAS_MAX_N];
            int finite = 1;
            int32_t worst = 0;
            for (int i = 0; i < n; i++) {
                ly1[i] = y1[i][l];
                error[i] = e[i][l];
                if (finite && !isfinite(ly1[i])) {
                    finite = 0;
                    worst = i;
                }
            }
            if (finite && domain != NULL) {
                const int outside = domain(ly1, context[l]);
                if (outside) {
                    finite = 0;
                    worst = outside - 1;
                }
            }
            const double enorm = finite ? hs_rodas_error_norm(error, s[l], ly1, rtol[l], atol[l], n, &worst)
                                        : HUGE_VAL;
            if (enorm <= 1.0) {
                t[l] += hs[l];
                for (int i = 0; i < n; i++) s[l][i] = ly1[i];
                wl->accepted += 1;
                if (accept != NULL && accept(s[l], context[l])) {
                    wl->h = h[l];
                    status[l] = HS_RODAS_STOPPED;
                    active &= ~(1 << l);
                    continue;
                }
                const double fac = enorm == 0.0 ? 6.0 : hs_rodas_growth(enorm);
                h[l] = hs[l] < h[l] ? (hs[l] < 1e-12 && fac >= 1.0 ? h[l] : fmin(h[l], hs[l] * fac)) : hs[l] * fac;
            } else {
                wl->rejected += 1;
                wl->worst = worst;
                h[l] = hs[l] * (!finite ? 0.2 : hs_rodas_growth(enorm));
            }
        }
    }
}
#endif

#endif
