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

typedef struct {
    hs_bs_state bs;
    double scale, current_per_u, width;
    double k_obs[3];          /* observer gains of position, velocity, disturbance */
    double obs[3];            /* y_hat, v_hat, delta_hat */
    double accel;             /* the model's known acceleration x3 + theta1 y + theta2 v of the last sample */
    double phi[2][2], gam[2]; /* the spool over one sample period: s+ = phi s + gam i */
    double spool[2];          /* x_v_hat, v_v_hat */
    double command;           /* the current sent at the last sample */
    double theta_lo[6], theta_hi[6], b_lo, b_hi, lambda_lo, lambda_hi;
    int32_t started;
    int32_t pad;
} bs2of_state;

#define DESIGN_MODEL(r)                                                                                                \
    {r[HS_BS2OF_M], r[HS_BS2OF_A], r[HS_BS2OF_k], r[HS_BS2OF_d], r[HS_BS2OF_sigma_2], r[HS_BS2OF_beta],              \
     r[HS_BS2OF_V_t], r[HS_BS2OF_c_L], r[HS_BS2OF_C_d], r[HS_BS2OF_w], r[HS_BS2OF_K_v], r[HS_BS2OF_rho],              \
     r[HS_BS2OF_p_s], r[HS_BS2OF_omega_v], r[HS_BS2OF_D]}

/* exp(M) of a 3x3 matrix: scaling and squaring with a Taylor series (the valve's 2x2 system and its input) */
static void expm3(const double m[3][3], double out[3][3])
{
    double norm = 0.0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) norm = fmax(norm, fabs(m[i][j]));
    int squarings = 0;
    while (norm > 0.25) {
        norm *= 0.5;
        squarings++;
    }
    const double scale = ldexp(1.0, -squarings);
    double term[3][3], sum[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) sum[i][j] = term[i][j] = (double)(i == j);
    for (int k = 1; k <= 16; k++) {
        double next[3][3];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                double acc = 0.0;
                for (int l = 0; l < 3; l++) acc += term[i][l] * m[l][j] * scale;
                next[i][j] = acc / k;
            }
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                term[i][j] = next[i][j];
                sum[i][j] += next[i][j];
            }
    }
    for (int s = 0; s < squarings; s++) {
        double sq[3][3];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                double acc = 0.0;
                for (int l = 0; l < 3; l++) acc += sum[i][l] * sum[l][j];
                sq[i][j] = acc;
            }
        memcpy(sum, sq, sizeof sum);
    }
    memcpy(out, sum, sizeof sum);
}

/* the adaptation gains Gamma1..Gamma6 are consecutive Reals (the declaration's order): the diagonal of Gamma */
typedef char hs_bs2of_gammas_consecutive[(HS_BS2OF_Gamma6 - HS_BS2OF_Gamma1 == 5) ? 1 : -1];

static void publish(double *r, const bs2of_state *q)
{
    hs_bs2of_law_publish(&q->bs, r);
    r[HS_BS2OF_v_hat] = q->obs[1];
    r[HS_BS2OF_x_v_hat] = q->spool[0];
    r[HS_BS2OF_v_v_hat] = q->spool[1];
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
    /* observer gains: the current estimator's error e+ = (I - k h) F e has its three eigenvalues at z0 */
    const double T = r[HS_BS2OF_T_s], z0 = exp(-r[HS_BS2OF_omega_o] * T), m = 1.0 - z0;
    q->k_obs[0] = 1.0 - z0 * z0 * z0;
    q->k_obs[1] = 1.5 * m * m * (1.0 + z0) / T;
    q->k_obs[2] = m * m * m / (T * T);
    /* the spool over one sample: x_v'' = omega_v^2 (K_v i - x_v) - 2 D omega_v x_v', i held */
    const double w = r[HS_BS2OF_omega_v];
    const double a[3][3] = {{0.0, T, 0.0},
                            {-w * w * T, -2.0 * r[HS_BS2OF_D] * w * T, w * w * r[HS_BS2OF_K_v] * T},
                            {0.0, 0.0, 0.0}};
    double e[3][3];
    expm3(a, e);
    q->phi[0][0] = e[0][0];
    q->phi[0][1] = e[0][1];
    q->phi[1][0] = e[1][0];
    q->phi[1][1] = e[1][1];
    q->gam[0] = e[0][2];
    q->gam[1] = e[1][2];
    gains(r, p->m_over_a, q->width, g);
    hs_bs2of_law_constants(g, p->constants);
    publish(r, q);
    return HS_OK;
}

static int bs2of_sample(hs_instance *c)
{
    double *r = hs_real(c);
    bs2of_state *q = (bs2of_state *)hs_model_state(c);
    hs_bs_state *p = &q->bs;
    const double T = r[HS_BS2OF_T_s];
    const double y = r[HS_BS2OF_y_m], p_l = r[HS_BS2OF_p_L_m], x3 = p_l / p->m_over_a;
    /* 1. the estimates over the last sample period, then 2. the correction by the measured position */
    if (!q->started) {
        q->obs[0] = y;
        q->started = 1;
    } else {
        const double a = q->accel + q->obs[2];
        const double y_pred = q->obs[0] + T * q->obs[1] + 0.5 * T * T * a;
        const double v_pred = q->obs[1] + T * a;
        const double residual = y - y_pred;
        q->obs[0] = y_pred + q->k_obs[0] * residual;
        q->obs[1] = v_pred + q->k_obs[1] * residual;
        q->obs[2] += q->k_obs[2] * residual;
        const double x_v = q->phi[0][0] * q->spool[0] + q->phi[0][1] * q->spool[1] + q->gam[0] * q->command;
        const double v_v = q->phi[1][0] * q->spool[0] + q->phi[1][1] * q->spool[1] + q->gam[1] * q->command;
        q->spool[0] = x_v;
        q->spool[1] = v_v;
    }
    /* 3. the law on the estimates */
    double in[HS_BS2OF_LAW_N_INPUTS], out[HS_BS2OF_LAW_N_OUTPUTS], branch[HS_BS2OF_LAW_BRANCH_N_OUTPUTS];
    in[HS_BS2OF_LAW_IN_x1] = q->obs[0];
    in[HS_BS2OF_LAW_IN_x2] = q->obs[1];
    in[HS_BS2OF_LAW_IN_x3] = x3;
    in[HS_BS2OF_LAW_IN_x4] = q->scale * q->spool[0];
    in[HS_BS2OF_LAW_IN_x5] = q->scale * q->spool[1];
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
    in[HS_BS2OF_LAW_IN_f] = 0.0;
    in[HS_BS2OF_LAW_IN_S] = 0.0;
    hs_bs2of_law_branch(in, p->constants, branch);
    const double smooth = tanh(p->lambda_hat * branch[HS_BS2OF_LAW_BRANCH_OUT_v] / q->width);
    in[HS_BS2OF_LAW_IN_S] = smooth;
    in[HS_BS2OF_LAW_IN_f] = sqrt(fmax(p->p_s - smooth * p_l, p->p_min));
    hs_bs2of_law(in, p->constants, out);
    for (int j = 0; j < 5; j++) p->z[j] = out[HS_BS2OF_LAW_OUT_z1 + j];
    double v = 0.0;
    for (int j = 0; j < 5; j++) v += 0.5 * p->z[j] * p->z[j];
    v += hs_bs_estimate_terms(p, &r[HS_BS2OF_Gamma1], r[HS_BS2OF_gamma]);
    if (r[HS_BS2OF_gamma_b] > 0.0) v += 0.5 * (p->b_true - p->b_hat) * (p->b_true - p->b_hat) / r[HS_BS2OF_gamma_b];
    p->V = fmin(v, 1e300);  /* a tiny adaptation gain makes its term huge: V is capped, not infinite */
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
    if (!isfinite(u) || !isfinite(q->obs[1]) || !isfinite(q->obs[2]))
        return hs_error(c, "the control law diverged: the command is %g with the velocity estimate %g m/s (the "
                           "observer bandwidth omega_o or the gains L are too high for the sample period, or the "
                           "plant is far from the design model)", u, q->obs[1]);
    p->u = fmin(fmax(u, -r[HS_BS2OF_i_max]), r[HS_BS2OF_i_max]);
    q->command = p->u;
    q->accel = x3 + p->theta_hat[0] * q->obs[0] + p->theta_hat[1] * q->obs[1];
    publish(r, q);
    return HS_OK;
}

static int bs2of_check_state(hs_instance *c, hs_instance *fresh)
{
    const bs2of_state *q = (const bs2of_state *)hs_model_state(c), *f = (const bs2of_state *)hs_model_state(fresh);
    const double i_max = hs_real(c)[HS_BS2OF_i_max];
#define DERIVED(field) hs_check_derived(c, fresh, #field, &q->field, sizeof q->field)
    if (DERIVED(scale) || DERIVED(current_per_u) || DERIVED(width) || DERIVED(k_obs) || DERIVED(phi) || DERIVED(gam) ||
        DERIVED(theta_lo) || DERIVED(theta_hi) || DERIVED(b_lo) || DERIVED(b_hi) || DERIVED(lambda_lo) ||
        DERIVED(lambda_hi) || DERIVED(pad))
        return HS_ERROR;
#undef DERIVED
    if (hs_check_doubles(c, "obs", q->obs, 3, -1e30, 1e30) || hs_check_doubles(c, "accel", &q->accel, 1, -1e30, 1e30) ||
        hs_check_doubles(c, "spool", q->spool, 2, -1e30, 1e30) ||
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
    "BS2OF", HS_BS2OF_N_VARIABLES, hs_bs2of_variables, HS_BS2OF_N_REAL, HS_BS2OF_N_INTEGER, HS_BS2OF_N_STRING,
    sizeof(bs2of_state), bs2of_initialize, hs_sampled_step, bs2of_sample, bs2of_check_state,
};
