/* Run-time parts shared by BS1 and BS2 (see hs_backstepping.h). */
#include <math.h>

#include "hs_backstepping.h"
#include "table1.h"

void hs_design_parameters(const hs_design_model *m, int valve, double *theta, double *b)
{
    theta[0] = -m->k / m->M;
    theta[1] = -(m->d + m->sigma_2) / m->M;
    theta[2] = -4.0 * m->beta * m->A * m->A / (m->M * m->V_t);
    theta[3] = -4.0 * m->beta * m->c_L / m->V_t;
    *b = 4.0 * m->beta * m->A * m->C_d * m->w / (m->M * m->V_t * sqrt(m->rho));
    if (valve) {
        theta[4] = -(m->omega_v * m->omega_v);
        theta[5] = -2.0 * m->D * m->omega_v;
    } else {
        *b *= m->K_v;
    }
}

void hs_table1_design_model(hs_design_model *m)
{
    m->M = HS_TABLE1_M;
    m->A = HS_TABLE1_A;
    m->k = HS_TABLE1_k;
    m->d = HS_TABLE1_d;
    m->sigma_2 = HS_TABLE1_sigma_2;
    m->beta = HS_TABLE1_beta;
    m->V_t = HS_TABLE1_V_t;
    m->c_L = HS_TABLE1_c_L;
    m->C_d = HS_TABLE1_C_d;
    m->w = HS_TABLE1_w;
    m->K_v = HS_TABLE1_K_v;
    m->rho = HS_TABLE1_rho;
    m->p_s = HS_TABLE1_p_s;
    m->omega_v = HS_TABLE1_omega_v;
    m->D = HS_TABLE1_D;
}

double hs_bs_f(const hs_bs_state *p, double p_l, double s)
{
    return sqrt(fmax(p->p_s - s * p_l, p->p_min));
}

double hs_bs_estimate_terms(const hs_bs_state *p, const double *adapt, double gamma)
{
    double value = 0.0;
    for (int j = 0; j < p->n_theta; j++) {
        const double error = p->theta_true[j] - p->theta_hat[j];
        if (adapt[j] > 0.0) value += 0.5 * error * error / adapt[j];
    }
    if (gamma > 0.0) {
        const double error = 1.0 / p->b_true - p->lambda_hat;
        value += 0.5 * p->b_true / gamma * error * error;
    }
    return value;
}

int hs_bs_check_state(hs_instance *c, hs_instance *fresh, const hs_bs_state *p, const hs_bs_state *f, double i_max)
{
    (void)f;
#define DERIVED(field) hs_check_derived(c, fresh, #field, &p->field, sizeof p->field)
    if (DERIVED(n_theta) || DERIVED(n_z) || DERIVED(lambda_min) || DERIVED(b_min) || DERIVED(theta_true) ||
        DERIVED(b_true) || DERIVED(m_over_a) || DERIVED(p_s) || DERIVED(p_min) || DERIVED(constants))
        return HS_ERROR;
#undef DERIVED
    if (hs_check_doubles(c, "theta_hat", p->theta_hat, p->n_theta, -1e30, 1e30) ||
        hs_check_doubles(c, "lambda_hat", &p->lambda_hat, 1, p->lambda_min, 1e30) ||
        hs_check_doubles(c, "b_hat", &p->b_hat, 1, p->b_min, 1e30) ||
        (p->s != 0.0 && p->s != 1.0 && p->s != -1.0 && hs_refuse_field(c, "s", "is no branch of f (0, 1 or -1)")) ||
        hs_check_doubles(c, "z", p->z, p->n_z, -1e30, 1e30) || hs_check_doubles(c, "V", &p->V, 1, 0.0, 1e300) ||
        hs_check_doubles(c, "u", &p->u, 1, -i_max, i_max))
        return HS_ERROR;
    return HS_OK;
}

int hs_bs_finish(hs_instance *c, hs_bs_state *p, double u, const double *theta_rates, double lambda_rate,
                 double period, double i_max)
{
    for (int j = 0; j < p->n_theta; j++) p->theta_hat[j] += period * theta_rates[j];
    p->lambda_hat = fmax(p->lambda_hat + period * lambda_rate, p->lambda_min);
    for (int j = 0; j < p->n_theta; j++)
        if (!isfinite(p->theta_hat[j]))
            return hs_error(c, "the adaptive law diverged: theta_hat%d = %g (its adaptation gain Gamma%d is too high "
                               "for this plant)", j + 1, p->theta_hat[j], j + 1);
    if (!isfinite(p->lambda_hat))
        return hs_error(c, "the adaptive law diverged: lambda_hat = %g (the adaptation gain gamma is too high for "
                           "this plant)", p->lambda_hat);
    if (!isfinite(u))
        return hs_error(c, "the control law diverged: the command is %g (the gains L are too high for the sample "
                           "period, or the plant is far from the design model)", u);
    p->u = fmin(fmax(u, -i_max), i_max);
    return HS_OK;
}
