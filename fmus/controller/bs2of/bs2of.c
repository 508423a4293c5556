/*
 * BS2OF: output-feedback adaptive backstepping with valve dynamics, sampled (docs/derivation.md, "BS2OF").
 *
 * It measures the piston position y and the load pressure p_L only.  Each sample it
 *
 *  1. advances its estimates over the last sample period: the spool by the exact discretisation
 *     of the design's valve model driven by the current it commanded (the states of a linear
 *     system with known input, as Krstic, Kanellakopoulos and Kokotovic's K-filters reproduce
 *     them), and position, velocity and a disturbance acceleration by the design's mechanics,
 *     x2' = x3 + theta1 x1 + theta2 x2 + delta, with the estimates of this controller;
 *  2. corrects position, velocity and disturbance with the measured position: an extended
 *     state observer (Han 2009; the gains place its three poles at exp(-omega_o T_s),
 *     Gao 2003's bandwidth parametrisation, derived in tests/test_bs2of.py);
 *  3. runs the generated law (bs2of_law.c) on the estimates: BS2's design with delta in the model
 *     and the smooth branch S = tanh(lambda_hat v3 / width) of f;
 *  4. integrates the estimates with a dead zone in |z1| and keeps each within a box around its
 *     initial value (projection; Ioannou and Sun, Robust Adaptive Control, 1996, sections 8.5.2
 *     and 8.5.4);
 *  5. limits the command to +-i_max, and drives the spool estimate with what it sent.
 */
#include <math.h>
#include <string.h>

#include "bs2of_law.h"
#include "bs2of_vars.h"
#include "hs_backstepping.h"

#define NV 4 /* the valve observer's states: x3, x4, x5 and the disturbance delta_p of x3' */
#define NX (NV + 2) /* the largest matrix exponentiated: the valve observer's states and its two inputs */

typedef struct {
    hs_bs_state bs;
    double scale, current_per_u, width;
    double Fm[NV][NV], Gm[3]; /* the mechanics over one sample period, m+ = Fm m + Gm w (design model) */
    double k_obs[3];          /* their observer's gains, correcting with the measured position */
    double theta12[2];        /* theta1, theta2 of Fm */
    double obs[3];            /* y_hat, v_hat, delta_hat */
    double accel;             /* the input w of the mechanics over the next sample: x3 and what Fm leaves out */
    double F[NV][NV], G[NV][2]; /* the valve and pressure over one sample period, s+ = F s + G w (design model) */
    double k_valve[NV];       /* their observer's gains, correcting with the measured pressure */
    double theta0[4];         /* theta3..theta6 of F */
    double c0;                /* b f of F: the flow gain at zero load */
    double valve[NV];         /* x3_hat, x4_hat, x5_hat, delta_p_hat (design coordinates) */
    double branch;            /* S of the last sample */
    double command;           /* the current sent at the last sample */
    double theta_lo[6], theta_hi[6], b_lo, b_hi, lambda_lo, lambda_hi;
    int32_t started;
    int32_t pad;
} bs2of_state;

#define DESIGN_MODEL(r)                                                                                                \
    {r[HS_BS2OF_M], r[HS_BS2OF_A], r[HS_BS2OF_k], r[HS_BS2OF_d], r[HS_BS2OF_sigma_2], r[HS_BS2OF_beta],              \
     r[HS_BS2OF_V_t], r[HS_BS2OF_c_L], r[HS_BS2OF_C_d], r[HS_BS2OF_w], r[HS_BS2OF_K_v], r[HS_BS2OF_rho],              \
     r[HS_BS2OF_p_s], r[HS_BS2OF_omega_v], r[HS_BS2OF_D]}

/* exp(M) of an n x n matrix (n <= NX): scaling and squaring with a Taylor series */
static void expm(int n, const double m[NX][NX], double out[NX][NX])
{
    double norm = 0.0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) norm = fmax(norm, fabs(m[i][j]));
    int squarings = 0;
    while (norm > 0.25) {
        norm *= 0.5;
        squarings++;
    }
    const double scale = ldexp(1.0, -squarings);
    double term[NX][NX], sum[NX][NX];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) sum[i][j] = term[i][j] = (double)(i == j);
    for (int k = 1; k <= 16; k++) {
        double next[NX][NX];
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double acc = 0.0;
                for (int l = 0; l < n; l++) acc += term[i][l] * m[l][j] * scale;
                next[i][j] = acc / k;
            }
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                term[i][j] = next[i][j];
                sum[i][j] += next[i][j];
            }
    }
    for (int s = 0; s < squarings; s++) {
        double sq[NX][NX];
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double acc = 0.0;
                for (int l = 0; l < n; l++) acc += sum[i][l] * sum[l][j];
                sq[i][j] = acc;
            }
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) sum[i][j] = sq[i][j];
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) out[i][j] = sum[i][j];
}

/* the gains k of the current estimator e+ = (I - k h) F e, h = (1 0 ... 0), n <= NV states, with its eigenvalues
   at roots: Ackermann's formula for the pair (F, h F), k = alpha(F) O^-1 e_n, O the rows h F^j, j = 1..n */
static int observer_gains(int n, const double F[NV][NV], const double *roots, double *k)
{
    double power[NV + 1][NV][NV], o[NV][NV + 1];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) power[0][i][j] = (double)(i == j);
    for (int p = 1; p <= n; p++)
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double acc = 0.0;
                for (int l = 0; l < n; l++) acc += power[p - 1][i][l] * F[l][j];
                power[p][i][j] = acc;
            }
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) o[i][j] = power[i + 1][0][j];
        o[i][n] = (double)(i == n - 1);
    }
    for (int col = 0; col < n; col++) { /* Gauss-Jordan elimination with partial pivoting: O y = e_n */
        int pivot = col;
        for (int i = col + 1; i < n; i++)
            if (fabs(o[i][col]) > fabs(o[pivot][col])) pivot = i;
        if (!(fabs(o[pivot][col]) > 0.0)) return HS_ERROR;
        for (int j = 0; j <= n; j++) {
            const double t = o[col][j];
            o[col][j] = o[pivot][j];
            o[pivot][j] = t;
        }
        for (int i = 0; i < n; i++)
            if (i != col) {
                const double f = o[i][col] / o[col][col];
                for (int j = col; j <= n; j++) o[i][j] -= f * o[col][j];
            }
    }
    double y[NV], c[NV + 1];
    for (int i = 0; i < n; i++) y[i] = o[i][n] / o[i][i];
    /* alpha(z) = prod (z - roots[i]): c[j] multiplies F^j */
    for (int j = 0; j <= n; j++) c[j] = (double)(j == 0);
    for (int i = 0; i < n; i++) {
        for (int j = i + 1; j > 0; j--) c[j] = c[j - 1] - roots[i] * c[j];
        c[0] *= -roots[i];
    }
    for (int i = 0; i < n; i++) {
        double acc = 0.0;
        for (int j = 0; j < n; j++) {
            double a = 0.0;
            for (int p = 0; p <= n; p++) a += c[p] * power[p][i][j];
            acc += a * y[j];
        }
        k[i] = acc;
        if (!isfinite(k[i])) return HS_ERROR;
    }
    return HS_OK;
}

/* the adaptation gains Gamma1..Gamma6 are consecutive Reals (the declaration's order): the diagonal of Gamma */
typedef char hs_bs2of_gammas_consecutive[(HS_BS2OF_Gamma6 - HS_BS2OF_Gamma1 == 5) ? 1 : -1];

static void publish(double *r, const bs2of_state *q)
{
    hs_bs2of_law_publish(&q->bs, r);
    r[HS_BS2OF_v_hat] = q->obs[1];
    r[HS_BS2OF_x_v_hat] = q->valve[1] / q->scale;
    r[HS_BS2OF_v_v_hat] = q->valve[2] / q->scale;
    r[HS_BS2OF_delta_p_hat] = q->valve[3];
    r[HS_BS2OF_delta_hat] = q->obs[2];
}

/* the law's gains: the model's parameters, M/A of its design model and the branch's width */
static void gains(const double *r, double m_over_a, double width, double *g)
{
    hs_bs2of_law_gains(r, g);
    g[HS_BS2OF_LAW_G_M_over_A] = m_over_a;
    g[HS_BS2OF_LAW_G_width] = width;
}

static double clamp(double x, double a, double b)
{
    const double lo = fmin(a, b), hi = fmax(a, b);
    return fmin(fmax(x, lo), hi);
}

static int bs2of_initialize(hs_instance *c)
{
    double *r = hs_real(c);
    bs2of_state *q = (bs2of_state *)hs_model_state(c);
    hs_bs_state *p = &q->bs;
    const hs_design_model model = DESIGN_MODEL(r);
    hs_design_model table1;
    double b, g[HS_BS2OF_LAW_N_GAINS];
    memset(q, 0, sizeof *q);
    p->n_theta = 6;
    p->n_z = 5;
    hs_design_parameters(&model, 1, p->theta_hat, &b);
    q->scale = r[HS_BS2OF_spool_scale];
    p->lambda_hat = 1.0 / b * q->scale;
    p->b_hat = 1.0 / p->lambda_hat;
    p->lambda_min = p->b_min = 0.0;
    p->m_over_a = r[HS_BS2OF_M] / r[HS_BS2OF_A];
    p->p_s = r[HS_BS2OF_p_s];
    p->p_min = r[HS_BS2OF_f_guard] * r[HS_BS2OF_p_s];
    hs_table1_design_model(&table1);
    hs_design_parameters(&table1, 1, p->theta_true, &p->b_true);
    p->b_true /= q->scale;
    const double box = r[HS_BS2OF_projection];
    for (int j = 0; j < 6; j++) {
        q->theta_lo[j] = p->theta_hat[j] * (1.0 - box);
        q->theta_hi[j] = p->theta_hat[j] * (1.0 + box);
    }
    q->b_lo = p->b_hat * (1.0 - box);
    q->b_hi = p->b_hat * (1.0 + box);
    q->lambda_lo = p->lambda_hat * (1.0 - box);
    q->lambda_hi = p->lambda_hat * (1.0 + box);
    q->current_per_u = 1.0 / (q->scale * (r[HS_BS2OF_omega_v] * r[HS_BS2OF_omega_v]) * r[HS_BS2OF_K_v]);
    q->width = q->scale * r[HS_BS2OF_x_w] * sqrt(r[HS_BS2OF_p_s]);
    /* the mechanics over one sample, w held: x1' = x2, x2' = theta1 x1 + theta2 x2 + delta + w, delta' = 0, and its
       current estimator's gains: the error e+ = (I - k h) Fm e has its three eigenvalues at exp(-omega_o T) */
    const double T = r[HS_BS2OF_T_s], z0 = exp(-r[HS_BS2OF_omega_o] * T);
    q->valve[0] = r[HS_BS2OF_p_L_m] / p->m_over_a;
    q->theta12[0] = p->theta_hat[0];
    q->theta12[1] = p->theta_hat[1];
    {
        double am[NX][NX] = {{0.0}}, em[NX][NX];
        am[0][1] = T;
        am[1][0] = q->theta12[0] * T;
        am[1][1] = q->theta12[1] * T;
        am[1][2] = T;
        am[1][3] = T;
        expm(4, am, em);
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) q->Fm[i][j] = em[i][j];
            q->Gm[i] = em[i][3];
        }
        const double roots[3] = {z0, z0, z0};
        if (observer_gains(3, q->Fm, roots, q->k_obs) != HS_OK)
            return hs_error(c, "the observer of the mechanics cannot be placed at this sample period");
    }
    /* the valve and the pressure over one sample, the inputs held (design coordinates, the flow gain at zero
       load): x3' = c0 x4 + theta4 x3 + delta_p + w3, x4' = x5, x5' = theta5 x4 + theta6 x5 + w5, delta_p' = 0,
       w3 = theta3 x2 + (what c0 and theta4 leave out), w5 = u + (what theta5, theta6 leave out).  No disturbance
       of x5': with delta_p and a free spool offset it would not be observable from the pressure */
    for (int j = 0; j < 4; j++) q->theta0[j] = p->theta_hat[2 + j];
    q->c0 = p->b_hat * sqrt(p->p_s);
    double a[NX][NX] = {{0.0}}, e[NX][NX];
    a[0][0] = q->theta0[1] * T;
    a[0][1] = q->c0 * T;
    a[0][3] = T;
    a[0][NV + 1] = T;
    a[1][2] = T;
    a[2][1] = q->theta0[2] * T;
    a[2][2] = q->theta0[3] * T;
    a[2][NV] = T;
    expm(NX, a, e);
    for (int i = 0; i < NV; i++) {
        for (int j = 0; j < NV; j++) q->F[i][j] = e[i][j];
        q->G[i][0] = e[i][NV];
        q->G[i][1] = e[i][NV + 1];
    }
    {
        const double zp = exp(-r[HS_BS2OF_omega_p] * T), zs = exp(-r[HS_BS2OF_omega_s] * T);
        const double roots[NV] = {zp, zp, zs, zs};
        if (observer_gains(NV, q->F, roots, q->k_valve) != HS_OK)
            return hs_error(c, "the valve observer cannot be placed: the design model's valve and pressure are not "
                               "observable from the pressure at this sample period");
    }
    gains(r, p->m_over_a, q->width, g);
    hs_bs2of_law_constants(g, p->constants);
    publish(r, q);
    return HS_OK;
}

/* the sample up to the law: 1. and 2. the estimates, 3. the law's inputs on them */
static int bs2of_before(hs_instance *c, double *in, const double **constants)
{
    const double *r = hs_real(c);
    bs2of_state *q = (bs2of_state *)hs_model_state(c);
    hs_bs_state *p = &q->bs;
    const double y = r[HS_BS2OF_y_m], x3_m = r[HS_BS2OF_p_L_m] / p->m_over_a;
    /* 1. the estimates over the last sample period, then 2. the corrections: by the measured position (velocity,
       disturbance acceleration) and by the measured pressure (the spool, the flow the model does not explain) */
    if (!q->started) {
        q->obs[0] = y;
        q->valve[0] = x3_m;
        q->started = 1;
    } else {
        const double *v = q->valve, *th = p->theta_hat;
        const double f = sqrt(fmax(p->p_s - q->branch * p->m_over_a * v[0], p->p_min));
        const double w3 = th[2] * q->obs[1] + (th[3] - q->theta0[1]) * v[0] + (p->b_hat * f - q->c0) * v[1];
        const double w5 = q->command / q->current_per_u + (th[4] - q->theta0[2]) * v[1] + (th[5] - q->theta0[3]) * v[2];
        double pred[NV];
        for (int i = 0; i < NV; i++) {
            pred[i] = q->G[i][0] * w5 + q->G[i][1] * w3;
            for (int j = 0; j < NV; j++) pred[i] += q->F[i][j] * v[j];
        }
        const double innovation = x3_m - pred[0];
        for (int i = 0; i < NV; i++) q->valve[i] = pred[i] + q->k_valve[i] * innovation;
        double m[3];
        for (int i = 0; i < 3; i++)
            m[i] = q->Fm[i][0] * q->obs[0] + q->Fm[i][1] * q->obs[1] + q->Fm[i][2] * q->obs[2] + q->Gm[i] * q->accel;
        const double residual = y - m[0];
        for (int i = 0; i < 3; i++) q->obs[i] = m[i] + q->k_obs[i] * residual;
    }
    const double x3 = q->valve[0], p_l = x3 * p->m_over_a;
    /* 3. the law on the estimates */
    double branch[HS_BS2OF_LAW_BRANCH_N_OUTPUTS];
    in[HS_BS2OF_LAW_IN_x1] = q->obs[0];
    in[HS_BS2OF_LAW_IN_x2] = q->obs[1];
    in[HS_BS2OF_LAW_IN_x3] = x3;
    in[HS_BS2OF_LAW_IN_x4] = q->valve[1];
    in[HS_BS2OF_LAW_IN_x5] = q->valve[2];
    for (int j = 0; j < 6; j++) in[HS_BS2OF_LAW_IN_theta_hat1 + j] = p->theta_hat[j];
    in[HS_BS2OF_LAW_IN_b_hat] = p->b_hat;
    in[HS_BS2OF_LAW_IN_lambda_hat] = p->lambda_hat;
    in[HS_BS2OF_LAW_IN_yr0] = r[HS_BS2OF_y_r];
    in[HS_BS2OF_LAW_IN_yr1] = r[HS_BS2OF_y_r_d1];
    in[HS_BS2OF_LAW_IN_yr2] = r[HS_BS2OF_y_r_d2];
    in[HS_BS2OF_LAW_IN_yr3] = r[HS_BS2OF_y_r_d3];
    in[HS_BS2OF_LAW_IN_yr4] = r[HS_BS2OF_y_r_d4];
    in[HS_BS2OF_LAW_IN_yr5] = r[HS_BS2OF_y_r_d5];
    in[HS_BS2OF_LAW_IN_delta] = q->obs[2];
    in[HS_BS2OF_LAW_IN_delta_p] = q->valve[3];
    in[HS_BS2OF_LAW_IN_f] = 0.0;
    in[HS_BS2OF_LAW_IN_S] = 0.0;
    hs_bs2of_law_branch(in, p->constants, branch);
    const double smooth = tanh(p->lambda_hat * branch[HS_BS2OF_LAW_BRANCH_OUT_v] / q->width);
    in[HS_BS2OF_LAW_IN_S] = smooth;
    q->branch = smooth;
    in[HS_BS2OF_LAW_IN_f] = sqrt(fmax(p->p_s - smooth * p_l, p->p_min));
    *constants = p->constants;
    return HS_OK;
}

/* the sample after the law: 4. the adaptation, 5. the command */
static int bs2of_after(hs_instance *c, const double *in, const double *out)
{
    (void)in;
    double *r = hs_real(c);
    bs2of_state *q = (bs2of_state *)hs_model_state(c);
    hs_bs_state *p = &q->bs;
    const double T = r[HS_BS2OF_T_s];
    const double x3_m = r[HS_BS2OF_p_L_m] / p->m_over_a;
    for (int j = 0; j < 5; j++) p->z[j] = out[HS_BS2OF_LAW_OUT_z1 + j];
    /* V: the error part z'z/2 only, the part the law governs; the realistic plant has no true theta for the rest */
    double v = 0.0;
    for (int j = 0; j < 5; j++) v += 0.5 * p->z[j] * p->z[j];
    p->V = fmin(v, 1e300);
    /* 4. adaptation: a continuous dead zone in |z1|, then the projection onto the box */
    const double e0 = r[HS_BS2OF_e_0], e = fabs(p->z[0]);
    const double active = e > e0 ? 1.0 - e0 / e : 0.0;
    const double step = T * active;
    for (int j = 0; j < 6; j++)
        p->theta_hat[j] = clamp(p->theta_hat[j] + step * out[HS_BS2OF_LAW_OUT_theta_hat_dot1 + j], q->theta_lo[j],
                                q->theta_hi[j]);
    p->b_hat = clamp(p->b_hat + step * out[HS_BS2OF_LAW_OUT_b_hat_dot], q->b_lo, q->b_hi);
    p->lambda_hat = clamp(p->lambda_hat + step * out[HS_BS2OF_LAW_OUT_lambda_hat_dot], q->lambda_lo, q->lambda_hi);
    /* 5. the command, and what the estimates know of it */
    const double u = out[HS_BS2OF_LAW_OUT_u] * q->current_per_u;
    if (!isfinite(u) || !isfinite(q->obs[1]) || !isfinite(q->obs[2]) || !isfinite(q->valve[1]) || !isfinite(q->valve[3]))
        return hs_error(c, "the control law diverged: the command is %g with the velocity estimate %g m/s (the "
                           "observer bandwidth omega_o or the gains L are too high for the sample period, or the "
                           "plant is far from the design model)", u, q->obs[1]);
    p->u = fmin(fmax(u, -r[HS_BS2OF_i_max]), r[HS_BS2OF_i_max]);
    q->command = p->u;
    q->accel = x3_m + (p->theta_hat[0] - q->theta12[0]) * q->obs[0] + (p->theta_hat[1] - q->theta12[1]) * q->obs[1];
    publish(r, q);
    return HS_OK;
}

static const hs_sampled_law bs2of_law = {.law = &hs_law_bs2of_law, .before = bs2of_before, .after = bs2of_after};

static int bs2of_sample(hs_instance *c) { return hs_sample_law(c, &bs2of_law); }

static int bs2of_check_state(hs_instance *c, hs_instance *fresh)
{
    const bs2of_state *q = (const bs2of_state *)hs_model_state(c), *f = (const bs2of_state *)hs_model_state(fresh);
    const double i_max = hs_real(c)[HS_BS2OF_i_max];
#define DERIVED(field) hs_check_derived(c, fresh, #field, &q->field, sizeof q->field)
    if (DERIVED(scale) || DERIVED(current_per_u) || DERIVED(width) || DERIVED(k_obs) || DERIVED(Fm) || DERIVED(Gm) ||
        DERIVED(theta12) || DERIVED(F) || DERIVED(G) ||
        DERIVED(k_valve) || DERIVED(theta0) || DERIVED(c0) ||
        DERIVED(theta_lo) || DERIVED(theta_hi) || DERIVED(b_lo) || DERIVED(b_hi) || DERIVED(lambda_lo) ||
        DERIVED(lambda_hi) || DERIVED(pad))
        return HS_ERROR;
#undef DERIVED
    if (hs_check_doubles(c, "obs", q->obs, 3, -1e30, 1e30) || hs_check_doubles(c, "accel", &q->accel, 1, -1e30, 1e30) ||
        hs_check_doubles(c, "valve", q->valve, NV, -1e30, 1e30) || hs_check_doubles(c, "branch", &q->branch, 1, -1.0, 1.0) ||
        hs_check_doubles(c, "command", &q->command, 1, -i_max, i_max) ||
        hs_check_int(c, "started", q->started, 0, 1) || hs_bs_check_state(c, fresh, &q->bs, &f->bs, i_max))
        return HS_ERROR;
    /* the projection keeps every estimate in its box */
    for (int j = 0; j < 6; j++)
        if (hs_check_doubles(c, "theta_hat (within its projection)", &q->bs.theta_hat[j], 1,
                             fmin(q->theta_lo[j], q->theta_hi[j]), fmax(q->theta_lo[j], q->theta_hi[j])))
            return HS_ERROR;
    if (hs_check_doubles(c, "b_hat (within its projection)", &q->bs.b_hat, 1, fmin(q->b_lo, q->b_hi),
                         fmax(q->b_lo, q->b_hi)) ||
        hs_check_doubles(c, "lambda_hat (within its projection)", &q->bs.lambda_hat, 1, fmin(q->lambda_lo, q->lambda_hi),
                         fmax(q->lambda_lo, q->lambda_hi)))
        return HS_ERROR;
    return HS_OK;
}

const hs_model hs_model_bs2of = {
    .name = "BS2OF", .n_variables = HS_BS2OF_N_VARIABLES, .variables = hs_bs2of_variables,
    .n_real = HS_BS2OF_N_REAL, .n_integer = HS_BS2OF_N_INTEGER, .n_string = HS_BS2OF_N_STRING,
    .state_size = sizeof(bs2of_state), .initialize = bs2of_initialize, .step = hs_sampled_step,
    .sample = bs2of_sample, .check_state = bs2of_check_state, .step_lanes = hs_sampled_step_lanes, .law = &bs2of_law,
};
