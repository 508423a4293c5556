/* The PD controller: i_k = sat(K_p (y_r - y) + K_d (y_r' - v)), its velocity error from the measured v. */
#include "hs_component.h"
#include "pd_vars.h"

static int pd_initialize(hs_instance *c)
{
    hs_real(c)[HS_PD_i_v] = 0.0;
    return HS_OK;
}

static int pd_sample(hs_instance *c)
{
    double *r = hs_real(c);
    const double u = r[HS_PD_K_p] * (r[HS_PD_y_r] - r[HS_PD_y_m]) + r[HS_PD_K_d] * (r[HS_PD_y_r_d1] - r[HS_PD_v_m]);
    const double i_max = r[HS_PD_i_max];
    r[HS_PD_i_v] = u > i_max ? i_max : (u < -i_max ? -i_max : u);
    return HS_OK;
}

const hs_model hs_model_pd = {
    .name = "PD", .n_variables = HS_PD_N_VARIABLES, .variables = hs_pd_variables,
    .n_real = HS_PD_N_REAL, .n_integer = HS_PD_N_INTEGER, .n_string = HS_PD_N_STRING,
    .initialize = pd_initialize, .step = hs_sampled_step, .sample = pd_sample,
};
