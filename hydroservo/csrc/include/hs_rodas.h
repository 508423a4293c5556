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

#define HS_RODAS_MAX_N 8
/* the number of states the integrator is compiled for apart, unrolled (the Plant's) */
#define HS_RODAS_FAST_N 7

enum { HS_RODAS_OK = 0, HS_RODAS_STEP_UNDERFLOW = 1, HS_RODAS_STOPPED = 2, HS_RODAS_WORK_BUDGET = 3 };

typedef void (*hs_rhs_fn)(const double *s, const double *r, double *ds);
typedef void (*hs_jacobian_fn)(const double *s, const double *r, double *jac);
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
    double jac[HS_RODAS_MAX_N * HS_RODAS_MAX_N], mat[HS_RODAS_MAX_N * HS_RODAS_MAX_N];
    int32_t piv[HS_RODAS_MAX_N];
} hs_rodas;

/* Integrate s (n states) in place over duration with r held; at most budget steps (accepted and
   rejected).  On a status other than HS_RODAS_OK, s holds the last accepted state. */
int hs_rodas_advance(hs_rodas *w, double *s, double duration, const double *r, hs_rhs_fn rhs,
                     hs_jacobian_fn jacobian, double rtol, const double *atol, int64_t budget,
                     hs_domain_fn domain, hs_accept_fn accept, const void *context);

#endif
