/*
 * BS2: adaptive backstepping with valve dynamics (section 4 of the paper), sampled.
 * The law is generated (bs2_law.c); see hs_backstepping.h for what is not smooth.
 *
 * The design's spool coordinates are spool_scale times the spool position and velocity,
 * so its b is b / spool_scale (docs/derivation.md); its input u is the spool acceleration
 * the current commands, i_v = u / (spool_scale omega_v^2 K_v).
 */
#include <math.h>
#include <string.h>

#include "bs2_law.h"
#include "bs2_vars.h"
#include "hs_backstepping.h"

/* the branch of f changes only once alpha3_bar + yr3 leaves this band around zero [m/s3]: z4 and z5 hold
   df/dx3 = -s (M/A)/(2f), so the law jumps where the branch changes, and rounding-level noise at rest must
   not flip it */
#define BRANCH_BAND 1e-6

typedef struct {
    hs_bs_state bs;
    double scale, current_per_u;
} bs2_state;

#define DESIGN_MODEL(r)                                                                                          \
    {r[HS_BS2_M], r[HS_BS2_A], r[HS_BS2_k], r[HS_BS2_d], r[HS_BS2_sigma_2], r[HS_BS2_beta], r[HS_BS2_V_t],     \
     r[HS_BS2_c_L], r[HS_BS2_C_d], r[HS_BS2_w], r[HS_BS2_K_v], r[HS_BS2_rho], r[HS_BS2_p_s], r[HS_BS2_omega_v], \
     r[HS_BS2_D]}

/* the adaptation gains Gamma1..Gamma6 are consecutive Reals (the declaration's order): the diagonal of Gamma */
typedef char hs_bs2_gammas_consecutive[(HS_BS2_Gamma6 - HS_BS2_Gamma1 == 5) ? 1 : -1];

/* the law's gains: the model's parameters, and M/A of its design model */
static void gains(const double *r, double m_over_a, double *g)
{
    hs_bs2_law_gains(r, g);
    g[HS_BS2_LAW_G_M_over_A] = m_over_a;
}

static int bs2_initialize(hs_instance *c)
{
    double *r = hs_real(c);
    bs2_state *q = (bs2_state *)hs_model_state(c);
    hs_bs_state *p = &q->bs;
    const hs_design_model model = DESIGN_MODEL(r);
    hs_design_model table1;
    double b, g[HS_BS2_LAW_N_GAINS];
    memset(q, 0, sizeof *q);
    p->n_theta = 6;
    p->n_z = 5;
    hs_design_parameters(&model, 1, p->theta_hat, &b);
    q->scale = r[HS_BS2_spool_scale];
    p->lambda_hat = 1.0 / b * q->scale;
    p->lambda_min = HS_BS_MIN_FRACTION * (1.0 / b) * q->scale;
    p->m_over_a = r[HS_BS2_M] / r[HS_BS2_A];
    p->p_s = r[HS_BS2_p_s];
    p->p_min = r[HS_BS2_f_guard] * r[HS_BS2_p_s];
    hs_table1_design_model(&table1);
    hs_design_parameters(&table1, 1, p->theta_true, &p->b_true);
    p->b_true /= q->scale;
    p->b_hat = 1.0 / p->lambda_hat;
    p->b_min = HS_BS_MIN_FRACTION * p->b_hat;
    p->s = 1.0;
    q->current_per_u = 1.0 / (q->scale * (r[HS_BS2_omega_v] * r[HS_BS2_omega_v]) * r[HS_BS2_K_v]);
    gains(r, p->m_over_a, g);
    hs_bs2_law_constants(g, p->constants);
    hs_bs2_law_publish(p, r);
    return HS_OK;
}

/* the sample up to the law: its inputs, the branch of f chosen */
static int bs2_before(hs_instance *c, double *in, const double **constants)
{
    const double *r = hs_real(c);
    bs2_state *q = (bs2_state *)hs_model_state(c);
    hs_bs_state *p = &q->bs;
    double branch[HS_BS2_LAW_BRANCH_N_OUTPUTS];
    const double p_l = r[HS_BS2_p_L_m];
    in[HS_BS2_LAW_IN_x1] = r[HS_BS2_y_m];
    in[HS_BS2_LAW_IN_x2] = r[HS_BS2_v_m];
    in[HS_BS2_LAW_IN_x3] = p_l / p->m_over_a;
    in[HS_BS2_LAW_IN_x4] = q->scale * r[HS_BS2_x_v_m];
    in[HS_BS2_LAW_IN_x5] = q->scale * r[HS_BS2_v_v_m];
    for (int j = 0; j < 6; j++) in[HS_BS2_LAW_IN_theta_hat1 + j] = p->theta_hat[j];
    in[HS_BS2_LAW_IN_b_hat] = p->b_hat;
    in[HS_BS2_LAW_IN_lambda_hat] = p->lambda_hat;
    in[HS_BS2_LAW_IN_yr0] = r[HS_BS2_y_r];
    in[HS_BS2_LAW_IN_yr1] = r[HS_BS2_y_r_d1];
    in[HS_BS2_LAW_IN_yr2] = r[HS_BS2_y_r_d2];
    in[HS_BS2_LAW_IN_yr3] = r[HS_BS2_y_r_d3];
    in[HS_BS2_LAW_IN_yr4] = r[HS_BS2_y_r_d4];
    in[HS_BS2_LAW_IN_yr5] = r[HS_BS2_y_r_d5];
    in[HS_BS2_LAW_IN_f] = 0.0;
    in[HS_BS2_LAW_IN_s] = 0.0;
    hs_bs2_law_branch(in, p->constants, branch);
    const double w = branch[HS_BS2_LAW_BRANCH_OUT_v];
    if (fabs(w) > BRANCH_BAND) p->s = p->lambda_hat * w > 0.0 ? 1.0 : -1.0;
    in[HS_BS2_LAW_IN_f] = hs_bs_f(p, p_l, p->s);
    in[HS_BS2_LAW_IN_s] = p->s;
    *constants = p->constants;
    return HS_OK;
}

/* the sample after the law: the errors, V, the estimates and the command */
static int bs2_after(hs_instance *c, const double *in, const double *out)
{
    (void)in;
    double *r = hs_real(c);
    bs2_state *q = (bs2_state *)hs_model_state(c);
    hs_bs_state *p = &q->bs;
    for (int j = 0; j < 5; j++) p->z[j] = out[HS_BS2_LAW_OUT_z1 + j];
    /* V of eq. (86) with the estimates of this sample, before they move */
    double v = 0.5 * (p->z[0] * p->z[0] + p->z[1] * p->z[1] + p->z[2] * p->z[2] + p->z[3] * p->z[3] +
                      p->z[4] * p->z[4]) + hs_bs_estimate_terms(p, &r[HS_BS2_Gamma1], r[HS_BS2_gamma]);
    if (r[HS_BS2_gamma_b] > 0.0) v += 0.5 * (p->b_true - p->b_hat) * (p->b_true - p->b_hat) / r[HS_BS2_gamma_b];
    p->V = fmin(v, 1e300);  /* a tiny adaptation gain makes its term huge: V is capped, not infinite */
    p->b_hat = fmax(p->b_hat + r[HS_BS2_T_s] * out[HS_BS2_LAW_OUT_b_hat_dot], p->b_min);
    if (!isfinite(p->b_hat))
        return hs_error(c, "the adaptive law diverged: b_hat = %g (the adaptation gain gamma_b is too high for this "
                           "plant)", p->b_hat);
    double rates[6];
    for (int j = 0; j < 6; j++) rates[j] = out[HS_BS2_LAW_OUT_theta_hat_dot1 + j];
    const int status = hs_bs_finish(c, p, out[HS_BS2_LAW_OUT_u] * q->current_per_u, rates,
                                    out[HS_BS2_LAW_OUT_lambda_hat_dot], r[HS_BS2_T_s], r[HS_BS2_i_max]);
    if (status != HS_OK) return status;
    hs_bs2_law_publish(p, r);
    return HS_OK;
}

static const hs_sampled_law bs2_law = {.law = &hs_law_bs2_law, .before = bs2_before, .after = bs2_after};

static int bs2_sample(hs_instance *c) { return hs_sample_law(c, &bs2_law); }

static int bs2_check_state(hs_instance *c, hs_instance *fresh)
{
    const bs2_state *q = (const bs2_state *)hs_model_state(c), *f = (const bs2_state *)hs_model_state(fresh);
    if (hs_check_derived(c, fresh, "scale", &q->scale, sizeof q->scale) ||
        hs_check_derived(c, fresh, "current_per_u", &q->current_per_u, sizeof q->current_per_u) ||
        (q->bs.s != 1.0 && q->bs.s != -1.0 && hs_refuse_field(c, "s", "is no branch of f (1 or -1)")))
        return HS_ERROR;
    return hs_bs_check_state(c, fresh, &q->bs, &f->bs, hs_real(c)[HS_BS2_i_max]);
}

const hs_model hs_model_bs2 = {
    .name = "BS2", .n_variables = HS_BS2_N_VARIABLES, .variables = hs_bs2_variables, .n_real = HS_BS2_N_REAL,
    .n_integer = HS_BS2_N_INTEGER, .n_string = HS_BS2_N_STRING, .state_size = sizeof(bs2_state),
    .initialize = bs2_initialize, .step = hs_sampled_step, .sample = bs2_sample, .check_state = bs2_check_state,
    .step_lanes = hs_sampled_step_lanes, .law = &bs2_law,
};
