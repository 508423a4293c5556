/*
 * BS1: adaptive backstepping without valve dynamics (section 3 of the paper), sampled.
 * The law is generated (bs1_law.c); see hs_backstepping.h for what is not smooth.
 */
#include <math.h>
#include <string.h>

#include "bs1_law.h"
#include "bs1_vars.h"
#include "hs_backstepping.h"

#define DESIGN_MODEL(r)                                                                                          \
    {r[HS_BS1_M], r[HS_BS1_A], r[HS_BS1_k], r[HS_BS1_d], r[HS_BS1_sigma_2], r[HS_BS1_beta], r[HS_BS1_V_t],     \
     r[HS_BS1_c_L], r[HS_BS1_C_d], r[HS_BS1_w], r[HS_BS1_K_v], r[HS_BS1_rho], r[HS_BS1_p_s], 0.0, 0.0}

/* the adaptation gains Gamma1..Gamma4 are consecutive Reals (the declaration's order): the diagonal of Gamma */
typedef char hs_bs1_gammas_consecutive[(HS_BS1_Gamma4 - HS_BS1_Gamma1 == 3) ? 1 : -1];

static int bs1_initialize(hs_instance *c)
{
    double *r = hs_real(c);
    hs_bs_state *p = (hs_bs_state *)hs_model_state(c);
    const hs_design_model model = DESIGN_MODEL(r);
    hs_design_model table1;
    double b, g[HS_BS1_LAW_N_GAINS];
    memset(p, 0, sizeof *p);
    p->n_theta = 4;
    p->n_z = 3;
    hs_design_parameters(&model, 0, p->theta_hat, &b);
    p->lambda_hat = 1.0 / b;
    p->lambda_min = HS_BS_MIN_FRACTION * p->lambda_hat;
    p->m_over_a = r[HS_BS1_M] / r[HS_BS1_A];
    p->p_s = r[HS_BS1_p_s];
    p->p_min = r[HS_BS1_f_guard] * r[HS_BS1_p_s];
    hs_table1_design_model(&table1);
    hs_design_parameters(&table1, 0, p->theta_true, &p->b_true);
    hs_bs1_law_gains(r, g);
    hs_bs1_law_constants(g, p->constants);
    hs_bs1_law_publish(p, r);
    return HS_OK;
}

/* the sample up to the law: its inputs */
static int bs1_before(hs_instance *c, double *in, const double **constants)
{
    const double *r = hs_real(c);
    hs_bs_state *p = (hs_bs_state *)hs_model_state(c);
    const double p_l = r[HS_BS1_p_L_m];
    in[HS_BS1_LAW_IN_x1] = r[HS_BS1_y_m];
    in[HS_BS1_LAW_IN_x2] = r[HS_BS1_v_m];
    in[HS_BS1_LAW_IN_x3] = p_l / p->m_over_a;
    in[HS_BS1_LAW_IN_theta_hat1] = p->theta_hat[0];
    in[HS_BS1_LAW_IN_theta_hat2] = p->theta_hat[1];
    in[HS_BS1_LAW_IN_theta_hat3] = p->theta_hat[2];
    in[HS_BS1_LAW_IN_theta_hat4] = p->theta_hat[3];
    in[HS_BS1_LAW_IN_lambda_hat] = p->lambda_hat;
    in[HS_BS1_LAW_IN_yr0] = r[HS_BS1_y_r];
    in[HS_BS1_LAW_IN_yr1] = r[HS_BS1_y_r_d1];
    in[HS_BS1_LAW_IN_yr2] = r[HS_BS1_y_r_d2];
    in[HS_BS1_LAW_IN_yr3] = r[HS_BS1_y_r_d3];
    *constants = p->constants;
    return HS_OK;
}

/* the sample after the law: the branch of f, the errors, V, the estimates and the command */
static int bs1_after(hs_instance *c, const double *in, const double *out)
{
    (void)in;
    double *r = hs_real(c);
    hs_bs_state *p = (hs_bs_state *)hs_model_state(c);
    const double p_l = r[HS_BS1_p_L_m];
    const double v = out[HS_BS1_LAW_OUT_v];
    /* the branch of f: the sign of the command lambda_hat v / f */
    const double s = p->lambda_hat * v >= 0.0 ? 1.0 : -1.0;
    p->z[0] = out[HS_BS1_LAW_OUT_z1];
    p->z[1] = out[HS_BS1_LAW_OUT_z2];
    p->z[2] = out[HS_BS1_LAW_OUT_z3];
    /* V of eq. (39) with the estimates of this sample, before they move */
    /* capped: a tiny adaptation gain makes its term huge, and V is a diagnostic, never infinite */
    p->V = fmin(0.5 * (p->z[0] * p->z[0] + p->z[1] * p->z[1] + p->z[2] * p->z[2]) +
                hs_bs_estimate_terms(p, &r[HS_BS1_Gamma1], r[HS_BS1_gamma]), 1e300);
    const double rates[4] = {out[HS_BS1_LAW_OUT_theta_hat_dot1], out[HS_BS1_LAW_OUT_theta_hat_dot2],
                             out[HS_BS1_LAW_OUT_theta_hat_dot3], out[HS_BS1_LAW_OUT_theta_hat_dot4]};
    const int status = hs_bs_finish(c, p, p->lambda_hat * v / hs_bs_f(p, p_l, s), rates,
                                    out[HS_BS1_LAW_OUT_lambda_hat_dot], r[HS_BS1_T_s], r[HS_BS1_i_max]);
    if (status != HS_OK) return status;
    hs_bs1_law_publish(p, r);
    return HS_OK;
}

/* Its law is some 180 instructions: to gather four instances' inputs and constants into lanes costs more than it
   saves (callgrind, 8 plants 3 s on the step: 210.8 M one at a time, 211.7 M with the laws in lanes), so BS1's
   instances sample one by one (no step_lanes). */
static const hs_sampled_law bs1_law = {.law = &hs_law_bs1_law, .before = bs1_before, .after = bs1_after};

static int bs1_sample(hs_instance *c) { return hs_sample_law(c, &bs1_law); }

static int bs1_check_state(hs_instance *c, hs_instance *fresh)
{
    return hs_bs_check_state(c, fresh, (const hs_bs_state *)hs_model_state(c),
                             (const hs_bs_state *)hs_model_state(fresh), hs_real(c)[HS_BS1_i_max]);
}

const hs_model hs_model_bs1 = {
    .name = "BS1", .n_variables = HS_BS1_N_VARIABLES, .variables = hs_bs1_variables, .n_real = HS_BS1_N_REAL,
    .n_integer = HS_BS1_N_INTEGER, .n_string = HS_BS1_N_STRING, .state_size = sizeof(hs_bs_state),
    .initialize = bs1_initialize, .step = hs_sampled_step, .sample = bs1_sample, .check_state = bs1_check_state,
};
