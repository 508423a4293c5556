/*
 * The PI controller: e_k = y_r(t_k) - y(t_k), i_k = sat(K_p e_k + K_i I_k), I_{k+1} = I_k + T_s e_k.
 *
 * sat limits the current to +-i_max, the current that puts the spool at its 5 mm limit.
 * Anti-windup is conditional integration: while the output is saturated, the integrator
 * only takes errors that drive it back out of saturation.
 */
#include "hs_component.h"
#include "pi_vars.h"

typedef struct {
    double integral;
} pi_state;

static int pi_initialize(hs_instance *c)
{
    ((pi_state *)hs_model_state(c))->integral = 0.0;
    double *r = hs_real(c);
    r[HS_PI_i_v] = 0.0;
    r[HS_PI_e] = 0.0;
    r[HS_PI_e_int] = 0.0;
    return HS_OK;
}

static int pi_sample(hs_instance *c)
{
    double *r = hs_real(c);
    pi_state *p = (pi_state *)hs_model_state(c);
    const double e = r[HS_PI_y_r] - r[HS_PI_y_m];
    const double i_max = r[HS_PI_i_max], period = r[HS_PI_T_s];
    double u = r[HS_PI_K_p] * e + r[HS_PI_K_i] * p->integral;
    if (u > i_max) {
        u = i_max;
        if (e < 0.0) p->integral += period * e;
    } else if (u < -i_max) {
        u = -i_max;
        if (e > 0.0) p->integral += period * e;
    } else {
        p->integral += period * e;
    }
    r[HS_PI_i_v] = u;
    r[HS_PI_e] = e;
    r[HS_PI_e_int] = p->integral;
    return HS_OK;
}

/* A state set from outside: the integral finite (the error it integrates is within +-20 m, the outputs' range) */
static int pi_check_state(hs_instance *c, hs_instance *fresh)
{
    (void)fresh;
    return hs_check_doubles(c, "integral", &((const pi_state *)hs_model_state(c))->integral, 1, -1e6, 1e6);
}

const hs_model hs_model_pi = {
    .name = "PI", .n_variables = HS_PI_N_VARIABLES, .variables = hs_pi_variables, .n_real = HS_PI_N_REAL,
    .n_integer = HS_PI_N_INTEGER, .n_string = HS_PI_N_STRING, .state_size = sizeof(pi_state),
    .initialize = pi_initialize, .step = hs_sampled_step, .sample = pi_sample, .check_state = pi_check_state,
};
