/*
 * What the sampled adaptive backstepping controllers share at run time.  The laws are
 * generated (bs1_law.c, bs2_law.c) and smooth; what is not smooth lives here and in
 * bs1.c, bs2.c:
 *
 *  - the branch of f = sqrt(p_s - s p_L): s is the sign of the valve opening the law asks
 *    for, known before f is needed, which keeps the law continuous where the opening
 *    changes sign;
 *  - the guard against f -> 0: the argument of the square root is kept at or above
 *    f_guard p_s, where the orifice can no longer deliver flow in the asked direction;
 *  - a projection that keeps the estimates of b > 0 and of 1/b at or above MIN_FRACTION of
 *    their initial values, so the control direction never flips (inactive in default runs);
 *  - the sampling: the estimates are integrated across the sample period by forward Euler;
 *  - the output limit at the current of the 5 mm spool limit.
 */
#ifndef HS_BACKSTEPPING_H
#define HS_BACKSTEPPING_H

#include "hs_component.h"

#define HS_BS_MAX_THETA 6
#define HS_BS_MAX_CONSTANTS 128
#define HS_BS_MIN_FRACTION 0.1

/* the design model's parameters, as the controller's variables name them */
typedef struct {
    double M, A, k, d, sigma_2, beta, V_t, c_L, C_d, w, K_v, rho, p_s, omega_v, D;
} hs_design_model;

typedef struct {
    int32_t n_theta;
    int32_t n_z;
    double theta_hat[HS_BS_MAX_THETA];
    double lambda_hat, lambda_min;
    double b_hat, b_min;                    /* BS2 */
    double theta_true[HS_BS_MAX_THETA];     /* Table 1's design model: the true values of the diagnostic V */
    double b_true;
    double m_over_a, p_s, p_min;
    double s;                               /* branch of f */
    double z[5];
    double V, u;
    double constants[HS_BS_MAX_CONSTANTS];
} hs_bs_state;

HS_HIDDEN_BEGIN
/* theta and b of the design model (BS1: without valve dynamics, b includes K_v; BS2: with them) */
void hs_design_parameters(const hs_design_model *m, int valve, double *theta, double *b);
/* Table 1 as a design model */
void hs_table1_design_model(hs_design_model *m);
/* sqrt(p_s - s p_L), the argument kept >= f_guard p_s */
double hs_bs_f(const hs_bs_state *p, double p_l, double s);
/* V's estimate terms: theta~' Gamma^-1 theta~/2 + |b| lambda~^2 / (2 gamma) (terms with a zero gain left out) */
double hs_bs_estimate_terms(const hs_bs_state *p, const double *adapt, double gamma);
/* a state set from outside (hs_model.check_state): what initialisation derives from the parameters as it derives
   it (fresh), the estimates and coordinates finite, the estimates of 1/b and b at or above their floors, the
   command within +-i_max */
int hs_bs_check_state(hs_instance *c, hs_instance *fresh, const hs_bs_state *p, const hs_bs_state *f, double i_max);
/* integrate the estimates over the sample, check they are finite, limit and store the output */
int hs_bs_finish(hs_instance *c, hs_bs_state *p, double u, const double *theta_rates, double lambda_rate,
                 double period, double i_max);
HS_HIDDEN_END

#endif
